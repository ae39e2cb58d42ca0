//! Sparse QP assembly with a fixed layout, solved by clarabel. The triplets of P (upper
//! triangle) and A are emitted in the same order at every assembly; the first assembly fixes the
//! CSC pattern and a map from triplet to nonzero, later ones only refill values and hand them to
//! the persistent solver through its update functions (presolve off, structural zeros kept).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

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

/// A CSC pattern and the map from triplet index to nonzero index (duplicates are summed).
#[derive(Debug, Clone)]
struct Pattern {
    m: usize,
    n: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    map: Vec<usize>,
    rows: Vec<usize>,
    cols: Vec<usize>,
}

impl Pattern {
    fn new(m: usize, n: usize, t: &Triplets) -> Pattern {
        let mut order: Vec<usize> = (0..t.rows.len()).collect();
        order.sort_by_key(|&i| (t.cols[i], t.rows[i]));
        let mut colptr = vec![0; n + 1];
        let mut rowval = Vec::new();
        let mut map = vec![0; t.rows.len()];
        let mut last: Option<(usize, usize)> = None;
        for &i in &order {
            let key = (t.cols[i], t.rows[i]);
            if last != Some(key) {
                rowval.push(key.1);
                colptr[key.0 + 1] += 1;
                last = Some(key);
            }
            map[i] = rowval.len() - 1;
        }
        for c in 0..n {
            colptr[c + 1] += colptr[c];
        }
        Pattern { m, n, colptr, rowval, map, rows: t.rows.clone(), cols: t.cols.clone() }
    }

    fn matches(&self, m: usize, n: usize, t: &Triplets) -> bool {
        self.m == m && self.n == n && self.rows == t.rows && self.cols == t.cols
    }

    fn values(&self, t: &Triplets) -> Vec<f64> {
        let mut nz = vec![0.0; self.rowval.len()];
        for (i, v) in t.vals.iter().enumerate() {
            nz[self.map[i]] += v;
        }
        nz
    }

    fn matrix(&self, nz: Vec<f64>) -> CscMatrix<f64> {
        CscMatrix::new(self.m, self.n, self.colptr.clone(), self.rowval.clone(), nz)
    }
}

/// One QP: minimise 1/2 z'Pz + q'z subject to the first `n_eq` rows of A z = b and the rest A z <= b.
#[derive(Debug, Clone, Default)]
pub struct Qp {
    pub n: usize,
    pub n_eq: usize,
    pub p: Triplets,
    pub q: Vec<f64>,
    pub a: Triplets,
    pub b: Vec<f64>,
}

impl Qp {
    /// 1/2 z'Pz + q'z with P given by its upper triangle.
    pub fn objective(&self, z: &[f64]) -> f64 {
        let mut v: f64 = self.q.iter().zip(z).map(|(a, b)| a * b).sum();
        for ((&r, &c), &p) in self.p.rows.iter().zip(&self.p.cols).zip(&self.p.vals) {
            v += if r == c { 0.5 * p * z[r] * z[c] } else { p * z[r] * z[c] };
        }
        v
    }
}

/// Why a QP gave no usable solution.
#[derive(Debug, Clone, PartialEq)]
pub struct QpFailure(pub String);

/// A persistent clarabel solver for QPs of one layout.
pub struct QpSolver {
    max_iter: u32,
    p_pattern: Option<Pattern>,
    a_pattern: Option<Pattern>,
    solver: Option<DefaultSolver<f64>>,
    /// Total interior-point iterations, for reporting.
    pub ipm_iterations: u64,
}

/// Settings for SCP subproblems: data updates allowed (no presolve, structural zeros kept), and
/// accuracy matched to a subproblem whose solution is only a step of an outer loop (gap and
/// feasibility 1e-5, iterative refinement to 1e-10).
fn settings(max_iter: u32) -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(max_iter)
        .tol_gap_abs(1e-5)
        .tol_gap_rel(1e-5)
        .tol_feas(1e-5)
        .iterative_refinement_reltol(1e-10)
        .iterative_refinement_abstol(1e-10)
        .iterative_refinement_enable(false)
        .build()
        .expect("valid clarabel settings")
}

impl Default for QpSolver {
    fn default() -> Self {
        QpSolver::new(100)
    }
}

impl QpSolver {
    /// A solver allowing `max_iter` interior-point iterations per QP.
    pub fn new(max_iter: u32) -> Self {
        QpSolver { max_iter, p_pattern: None, a_pattern: None, solver: None, ipm_iterations: 0 }
    }

    /// Solves `qp`, reusing the solver when the layout is unchanged.
    pub fn solve(&mut self, qp: &Qp) -> Result<Vec<f64>, QpFailure> {
        let m = qp.b.len();
        let same = self.solver.is_some()
            && self.p_pattern.as_ref().is_some_and(|p| p.matches(qp.n, qp.n, &qp.p))
            && self.a_pattern.as_ref().is_some_and(|p| p.matches(m, qp.n, &qp.a));
        if same {
            let (pp, ap) = (self.p_pattern.as_ref().unwrap(), self.a_pattern.as_ref().unwrap());
            let (pv, av) = (pp.values(&qp.p), ap.values(&qp.a));
            let s = self.solver.as_mut().unwrap();
            s.update_P(&pv)
                .and_then(|_| s.update_A(&av))
                .and_then(|_| s.update_q(&qp.q))
                .and_then(|_| s.update_b(&qp.b))
                .map_err(|e| QpFailure(format!("data update rejected: {e}")))?;
        } else {
            let pp = Pattern::new(qp.n, qp.n, &qp.p);
            let ap = Pattern::new(m, qp.n, &qp.a);
            let (pm, am) = (pp.matrix(pp.values(&qp.p)), ap.matrix(ap.values(&qp.a)));
            let cones = [SupportedConeT::ZeroConeT(qp.n_eq), SupportedConeT::NonnegativeConeT(m - qp.n_eq)];
            let solver = DefaultSolver::new(&pm, &qp.q, &am, &qp.b, &cones, settings(self.max_iter))
                .map_err(|e| QpFailure(format!("setup failed: {e}")))?;
            self.solver = Some(solver);
            self.p_pattern = Some(pp);
            self.a_pattern = Some(ap);
        }
        let s = self.solver.as_mut().unwrap();
        s.solve();
        self.ipm_iterations += s.solution.iterations as u64;
        match s.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                if s.solution.x.iter().all(|v| v.is_finite()) {
                    Ok(s.solution.x.clone())
                } else {
                    Err(QpFailure("non-finite solution".into()))
                }
            }
            other => Err(QpFailure(format!("{other:?}"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min (z0 - 1)^2 + (z1 - 2)^2 s.t. z0 + z1 = 2, z1 <= 0.5: z = (1.5, 0.5).
    fn small(shift: f64) -> Qp {
        let mut qp = Qp { n: 2, n_eq: 1, ..Qp::default() };
        qp.p.push(0, 0, 2.0);
        qp.p.push(1, 1, 2.0);
        qp.q = vec![-2.0, -4.0 - 2.0 * shift];
        qp.a.push(0, 0, 1.0);
        qp.a.push(0, 1, 1.0);
        qp.a.push(1, 1, 1.0);
        qp.b = vec![2.0, 0.5];
        qp
    }

    #[test]
    fn solves_and_reuses_the_layout() {
        let mut s = QpSolver::default();
        let z = s.solve(&small(0.0)).unwrap();
        assert!((z[0] - 1.5).abs() < 1e-4 && (z[1] - 0.5).abs() < 1e-4, "{z:?}");
        // Same layout, new data: the solver is updated, not rebuilt.
        let mut qp = small(0.0);
        qp.b = vec![2.0, 5.0];
        let z = s.solve(&qp).unwrap();
        assert!((z[0] - 0.5).abs() < 1e-4 && (z[1] - 1.5).abs() < 1e-4, "{z:?}");
        assert!((qp.objective(&z) - (0.25 + 0.25 - 5.0)).abs() < 1e-4);
    }

    #[test]
    fn infeasible_qp_is_reported() {
        let mut qp = small(0.0);
        qp.a.push(1, 0, 0.0);
        qp.b = vec![2.0, 0.5];
        // z0 + z1 = 2 and z0 + z1 <= -1 cannot both hold.
        qp.a = Triplets::default();
        qp.a.push(0, 0, 1.0);
        qp.a.push(0, 1, 1.0);
        qp.a.push(1, 0, 1.0);
        qp.a.push(1, 1, 1.0);
        qp.b = vec![2.0, -1.0];
        assert!(QpSolver::default().solve(&qp).is_err());
    }
}
