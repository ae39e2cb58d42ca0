//! One QP of the SCP, as triplets in a fixed emission order (so a backend can keep its matrix
//! pattern between iterations), and the backend interface that solves it.

use super::layout::{Layout, SlackKind, NX};

/// Triplets (row, col, value) in emission order.
#[derive(Debug, Clone, Default)]
pub struct Triplets {
    pub rows: Vec<usize>,
    pub cols: Vec<usize>,
    pub vals: Vec<f64>,
}

impl Triplets {
    pub fn clear(&mut self) {
        self.rows.clear();
        self.cols.clear();
        self.vals.clear();
    }

    #[inline]
    pub fn push(&mut self, r: usize, c: usize, v: f64) {
        self.rows.push(r);
        self.cols.push(c);
        self.vals.push(v);
    }
}

/// Minimise 1/2 z'Pz + q'z subject to the first `n_eq` rows of A z = b and the rest A z <= b.
/// P is given by its upper triangle (entries with row <= col; duplicates are summed).
#[derive(Debug, Clone, Default)]
pub struct Qp {
    pub n: usize,
    pub n_eq: usize,
    pub p: Triplets,
    pub q: Vec<f64>,
    pub a: Triplets,
    pub b: Vec<f64>,
    /// The soft-constraint rows, for a second-order correction of their right-hand sides.
    pub soft: Vec<SoftRow>,
}

/// A soft-constraint row of the QP: `grad . (x_k - x_bar) + value - s <= 0`, stored as
/// `grad . x_k - s <= b[row]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftRow {
    /// Index of the row among all rows (into `b`).
    pub row: usize,
    /// The step, the constraint kind and which of its rows (see `terms::rows`).
    pub k: usize,
    pub kind: SlackKind,
    pub slot: usize,
    /// The row's gradient over the state of step `k`.
    pub grad: [f64; NX],
}

impl SoftRow {
    /// The row's linearised value `g(x_bar) + grad . (x_k - x_bar)` at the point `z`.
    pub fn linear_value(&self, layout: &Layout, z: &[f64], b: &[f64]) -> f64 {
        (0..NX).map(|i| self.grad[i] * z[layout.x(self.k, i)]).sum::<f64>() - b[self.row]
    }
}

impl Qp {
    /// An empty QP over the variables of `layout`.
    pub fn reset(&mut self, layout: &Layout) {
        self.n = layout.len();
        self.n_eq = layout.equalities();
        self.p.clear();
        self.a.clear();
        self.q.clear();
        self.q.resize(self.n, 0.0);
        self.b.clear();
        self.soft.clear();
    }

    /// Adds `v` to P at (i, j) and (j, i) (stored once, in the upper triangle).
    pub fn add_p(&mut self, i: usize, j: usize, v: f64) {
        let (r, c) = if i <= j { (i, j) } else { (j, i) };
        self.p.push(r, c, v);
    }

    /// Adds the quadratic `1/2 d' H d + g' d` in the variables `vars`, `d = z[vars] - at`.
    pub fn add_model<const K: usize>(&mut self, vars: [usize; K], at: [f64; K], g: [f64; K], h: [[f64; K]; K]) {
        for a in 0..K {
            for b in a..K {
                self.add_p(vars[a], vars[b], h[a][b]);
            }
            // q' z = g' (z - at) - at' H z + const.
            let hz: f64 = (0..K).map(|b| h[a][b] * at[b]).sum();
            self.q[vars[a]] += g[a] - hz;
        }
    }

    /// Appends a row `entries . z (= or <=) rhs`; returns its index.
    pub fn row(&mut self, entries: &[(usize, f64)], rhs: f64) -> usize {
        let r = self.b.len();
        for &(c, v) in entries {
            self.a.push(r, c, v);
        }
        self.b.push(rhs);
        r
    }

    /// 1/2 z'Pz + q'z.
    pub fn objective(&self, z: &[f64]) -> f64 {
        let mut v: f64 = self.q.iter().zip(z).map(|(a, b)| a * b).sum();
        for ((&r, &c), &p) in self.p.rows.iter().zip(&self.p.cols).zip(&self.p.vals) {
            v += if r == c { 0.5 * p * z[r] * z[c] } else { p * z[r] * z[c] };
        }
        v
    }
}

/// Why a backend returned no usable solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QpError {
    /// The solver could not be set up on this data.
    #[error("solver setup failed: {0}")]
    Setup(String),
    /// The solver rejected new data for its existing layout.
    #[error("data update rejected: {0}")]
    Update(String),
    /// The solver ended without a solution, with this status (the solver's own name for it).
    #[error("solver status {0}")]
    Status(String),
    /// The solver reported a solution with non-finite entries.
    #[error("non-finite solution")]
    NonFinite,
}

/// A solution: the variables and the interior-point iterations it took.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    pub z: Vec<f64>,
    pub iterations: u32,
}

/// When a QP is solved well enough.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    /// The duality gap, absolute and relative: solved once it is below this.
    pub gap: f64,
    /// Also solved once the gap is below a fraction of the decrease the iterate predicts: the
    /// objective at the point the QP was built at (a feasible point of it) and the fraction. The
    /// gap bounds how far the iterate's objective is above the optimum, so the decrease that the
    /// SCP judges a step by is then known to that fraction.
    pub decrease: Option<DecreaseStop>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecreaseStop {
    /// The QP's objective at its feasible starting point.
    pub start: f64,
    /// The gap allowed, as a fraction of `start` minus the iterate's objective.
    pub fraction: f64,
}

impl Stop {
    /// Solved to the duality gap `gap` alone.
    pub fn gap(gap: f64) -> Stop {
        Stop { gap, decrease: None }
    }
}

/// Something that solves the SCP's QPs. Implementations may keep state (a factorisation
/// pattern) between calls; the SCP emits QPs of one layout in one order.
pub trait QpBackend: Send {
    /// Solves `qp` until `stop` holds (feasibility to the backend's own tolerance).
    fn solve(&mut self, qp: &Qp, stop: Stop) -> Result<QpSolution, QpError>;
}
