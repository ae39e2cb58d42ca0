//! The clarabel backend. The first QP fixes the CSC patterns of P and A and a map from triplet to
//! nonzero; later QPs of the same emission order only refill the values and hand them to the
//! persistent solver through its update functions (presolve off, structural zeros kept).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::qp::{Qp, QpBackend, QpError, QpSolution, Triplets};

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

/// Settings for SCP subproblems: data updates allowed (no presolve, structural zeros kept), and
/// accuracy matched to a subproblem whose solution is only a step of an outer loop (gap and
/// feasibility 1e-5; iterative refinement off, which changed no closed-loop result and saves a quarter
/// of the time).
fn settings(max_iter: u32) -> Result<DefaultSettings<f64>, QpError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(max_iter)
        .tol_gap_abs(1e-5)
        .tol_gap_rel(1e-5)
        .tol_feas(1e-5)
        .iterative_refinement_enable(false)
        .build()
        .map_err(|e| QpError::Setup(format!("settings: {e}")))
}

/// A persistent clarabel solver for QPs of one layout.
pub struct Clarabel {
    max_iter: u32,
    p_pattern: Option<Pattern>,
    a_pattern: Option<Pattern>,
    solver: Option<DefaultSolver<f64>>,
}

impl Clarabel {
    /// A solver allowing `max_iter` interior-point iterations per QP.
    pub fn new(max_iter: u32) -> Self {
        Clarabel { max_iter, p_pattern: None, a_pattern: None, solver: None }
    }

    fn update(&mut self, qp: &Qp, m: usize) -> Result<bool, QpError> {
        let (Some(pp), Some(ap), Some(s)) = (&self.p_pattern, &self.a_pattern, &mut self.solver) else {
            return Ok(false);
        };
        if !pp.matches(qp.n, qp.n, &qp.p) || !ap.matches(m, qp.n, &qp.a) {
            return Ok(false);
        }
        s.update_P(&pp.values(&qp.p))
            .and_then(|_| s.update_A(&ap.values(&qp.a)))
            .and_then(|_| s.update_q(&qp.q))
            .and_then(|_| s.update_b(&qp.b))
            .map_err(|e| QpError::Update(e.to_string()))?;
        Ok(true)
    }
}

impl QpBackend for Clarabel {
    fn solve(&mut self, qp: &Qp) -> Result<QpSolution, QpError> {
        let m = qp.b.len();
        if !self.update(qp, m)? {
            let pp = Pattern::new(qp.n, qp.n, &qp.p);
            let ap = Pattern::new(m, qp.n, &qp.a);
            let (pm, am) = (pp.matrix(pp.values(&qp.p)), ap.matrix(ap.values(&qp.a)));
            let cones = [SupportedConeT::ZeroConeT(qp.n_eq), SupportedConeT::NonnegativeConeT(m - qp.n_eq)];
            let solver = DefaultSolver::new(&pm, &qp.q, &am, &qp.b, &cones, settings(self.max_iter)?)
                .map_err(|e| QpError::Setup(e.to_string()))?;
            self.solver = Some(solver);
            self.p_pattern = Some(pp);
            self.a_pattern = Some(ap);
        }
        let Some(s) = self.solver.as_mut() else { return Err(QpError::Setup("no solver".into())) };
        s.solve();
        match s.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                if s.solution.x.iter().all(|v| v.is_finite()) {
                    Ok(QpSolution { z: s.solution.x.clone(), iterations: s.solution.iterations })
                } else {
                    Err(QpError::NonFinite)
                }
            }
            other => Err(QpError::Status(format!("{other:?}"))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// min (z0 - 1)^2 + (z1 - 2)^2 s.t. z0 + z1 = 2, z1 <= 0.5: z = (1.5, 0.5).
    fn small() -> Qp {
        let mut qp = Qp { n: 2, n_eq: 1, ..Qp::default() };
        qp.p.push(0, 0, 2.0);
        qp.p.push(1, 1, 2.0);
        qp.q = vec![-2.0, -4.0];
        qp.a.push(0, 0, 1.0);
        qp.a.push(0, 1, 1.0);
        qp.a.push(1, 1, 1.0);
        qp.b = vec![2.0, 0.5];
        qp
    }

    #[test]
    fn solves_and_reuses_the_layout() {
        let mut s = Clarabel::new(100);
        let z = s.solve(&small()).unwrap().z;
        assert!((z[0] - 1.5).abs() < 1e-4 && (z[1] - 0.5).abs() < 1e-4, "{z:?}");
        // Same layout, new data: the solver is updated, not rebuilt.
        let mut qp = small();
        qp.b = vec![2.0, 5.0];
        let z = s.solve(&qp).unwrap().z;
        assert!((z[0] - 0.5).abs() < 1e-4 && (z[1] - 1.5).abs() < 1e-4, "{z:?}");
        assert!((qp.objective(&z) - (0.25 + 0.25 - 5.0)).abs() < 1e-4);
    }

    #[test]
    fn infeasible_qp_is_reported_with_the_solver_status() {
        let mut qp = small();
        // z0 + z1 = 2 and z0 + z1 <= -1 cannot both hold.
        qp.a = Triplets::default();
        qp.a.push(0, 0, 1.0);
        qp.a.push(0, 1, 1.0);
        qp.a.push(1, 0, 1.0);
        qp.a.push(1, 1, 1.0);
        qp.b = vec![2.0, -1.0];
        match Clarabel::new(100).solve(&qp) {
            Err(QpError::Status(s)) => assert!(s.contains("Infeasible"), "{s}"),
            other => panic!("{other:?}"),
        }
    }
}
