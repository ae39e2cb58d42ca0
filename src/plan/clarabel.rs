//! The clarabel backend. The first QP fixes the CSC patterns of P and A and a map from triplet to
//! nonzero; later QPs of the same emission order only refill the values and hand them to the
//! persistent solver through its update functions (presolve off, structural zeros kept). Every QP
//! is equilibrated here, before it reaches the solver (see [`Scaled`]).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultInfo, DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::qp::{DecreaseStop, Qp, QpBackend, QpError, QpSolution, Stop, Triplets};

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

    /// The triplets' values in nonzero order, into `out`.
    fn values_into(&self, t: &Triplets, out: &mut Vec<f64>) {
        out.clear();
        out.resize(self.rowval.len(), 0.0);
        for (i, v) in t.vals.iter().enumerate() {
            out[self.map[i]] += v;
        }
    }

    fn matrix(&self, nz: Vec<f64>) -> CscMatrix<f64> {
        CscMatrix::new(self.m, self.n, self.colptr.clone(), self.rowval.clone(), nz)
    }
}

/// Settings for SCP subproblems: data updates allowed (no presolve, structural zeros kept), and
/// accuracy matched to a subproblem whose solution is only a step of an outer loop: duality gap
/// `gap` (the config's `qp_gap` and `qp_gap_warm`) and feasibility [`FEASIBILITY`], on the
/// equilibrated problem. Iterative refinement is off (it changed no closed-loop result and cost a
/// quarter of the time). Clarabel's own equilibration is off: see [`Scaled`].
fn settings(max_iter: u32, gap: f64) -> Result<DefaultSettings<f64>, QpError> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(max_iter)
        .tol_gap_abs(gap)
        .tol_gap_rel(gap)
        .tol_feas(FEASIBILITY)
        .iterative_refinement_enable(false)
        .equilibrate_enable(false)
        .build()
        .map_err(|e| QpError::Setup(format!("settings: {e}")))
}

/// Primal and dual feasibility every QP is solved to (relative residuals, equilibrated).
const FEASIBILITY: f64 = 1e-5;

/// The [`DecreaseStop`] of the QP being solved, on the equilibrated objective, read by the
/// solvers' termination callback after each interior-point iteration (a fraction of 0: none).
#[derive(Debug, Default)]
struct DecreaseRule {
    start: AtomicU64,
    fraction: AtomicU64,
}

impl DecreaseRule {
    fn set(&self, stop: Option<DecreaseStop>, cost_scale: f64) {
        let (start, fraction) = stop.map_or((0.0, 0.0), |d| (d.start * cost_scale, d.fraction));
        self.start.store(start.to_bits(), Ordering::Relaxed);
        self.fraction.store(fraction.to_bits(), Ordering::Relaxed);
    }

    /// Feasible to clarabel's own tolerance (and not drifting towards infeasibility, as clarabel
    /// asks of a solution) with a gap below the fraction of the decrease predicted from the start.
    fn holds(&self, info: &DefaultInfo<f64>) -> bool {
        let fraction = f64::from_bits(self.fraction.load(Ordering::Relaxed));
        let start = f64::from_bits(self.start.load(Ordering::Relaxed));
        fraction > 0.0
            && info.res_primal < FEASIBILITY
            && info.res_dual < FEASIBILITY
            && info.ktratio <= 1.0
            && info.gap_abs <= fraction * (start - info.cost_primal)
    }
}

/// Persistent clarabel solvers for QPs of one layout: one per duality gap asked for (a clarabel
/// solver's settings are fixed when it is built), all of the current pattern.
pub struct Clarabel {
    max_iter: u32,
    p_pattern: Option<Pattern>,
    a_pattern: Option<Pattern>,
    solvers: Vec<(f64, DefaultSolver<f64>)>,
    decrease: Arc<DecreaseRule>,
    data: Scaled,
}

impl Clarabel {
    /// A solver allowing `max_iter` interior-point iterations per QP.
    pub fn new(max_iter: u32) -> Self {
        Clarabel {
            max_iter,
            p_pattern: None,
            a_pattern: None,
            solvers: Vec::new(),
            decrease: Arc::default(),
            data: Scaled::default(),
        }
    }

    fn matches(&self, qp: &Qp, m: usize) -> bool {
        match (&self.p_pattern, &self.a_pattern) {
            (Some(pp), Some(ap)) => pp.matches(qp.n, qp.n, &qp.p) && ap.matches(m, qp.n, &qp.a),
            _ => false,
        }
    }
}

impl QpBackend for Clarabel {
    fn solve(&mut self, qp: &Qp, stop: Stop) -> Result<QpSolution, QpError> {
        let gap = stop.gap;
        let m = qp.b.len();
        if !self.matches(qp, m) {
            let pp = Pattern::new(qp.n, qp.n, &qp.p);
            let ap = Pattern::new(m, qp.n, &qp.a);
            self.p_pattern = Some(pp);
            self.a_pattern = Some(ap);
            self.solvers.clear();
        }
        let (Some(pp), Some(ap)) = (&self.p_pattern, &self.a_pattern) else {
            return Err(QpError::Setup("no pattern".into()));
        };
        let data = &mut self.data;
        data.fill(pp, ap, qp);
        data.equilibrate(pp, ap);
        let i = match self.solvers.iter().position(|(g, _)| *g == gap) {
            Some(i) => {
                let s = &mut self.solvers[i].1;
                s.update_P(&data.p)
                    .and_then(|_| s.update_A(&data.a))
                    .and_then(|_| s.update_q(&data.q))
                    .and_then(|_| s.update_b(&data.b))
                    .map_err(|e| QpError::Update(e.to_string()))?;
                i
            }
            None => {
                let (pm, am) = (pp.matrix(data.p.clone()), ap.matrix(data.a.clone()));
                let cones = [SupportedConeT::ZeroConeT(qp.n_eq), SupportedConeT::NonnegativeConeT(m - qp.n_eq)];
                let mut solver = DefaultSolver::new(&pm, &data.q, &am, &data.b, &cones, settings(self.max_iter, gap)?)
                    .map_err(|e| QpError::Setup(e.to_string()))?;
                let rule = Arc::clone(&self.decrease);
                solver.set_termination_callback(move |info: &DefaultInfo<f64>| rule.holds(info));
                self.solvers.push((gap, solver));
                self.solvers.len() - 1
            }
        };
        self.decrease.set(stop.decrease, data.cost);
        let s = &mut self.solvers[i].1;
        s.solve();
        match s.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved | SolverStatus::CallbackTerminated => {
                let z: Vec<f64> = s.solution.x.iter().zip(&data.d).map(|(x, d)| x * d).collect();
                if z.iter().all(|v| v.is_finite()) {
                    Ok(QpSolution { z, iterations: s.solution.iterations })
                } else {
                    Err(QpError::NonFinite)
                }
            }
            other => Err(QpError::Status(format!("{other:?}"))),
        }
    }
}

/// A QP's data in its patterns' nonzero order, equilibrated: variables `z = D z_hat`, rows scaled
/// by `E`, the cost by `c` (modified Ruiz scaling of the KKT matrix with infinity norms, as
/// clarabel's own). It is recomputed for every QP: clarabel's equilibration is computed once, at
/// setup, and reapplied to updated data, so every later QP of a persistent solver was solved with
/// the first QP's scaling (the plan bench's warm cycle: 13 interior-point iterations with the
/// stale scaling, 11 with a fresh one at the same tolerance).
/// Its buffers are kept from QP to QP (a fresh set per QP cost page faults on every solve).
#[derive(Debug, Default)]
struct Scaled {
    p: Vec<f64>,
    a: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    d: Vec<f64>,
    /// The cost's scale factor `c`.
    cost: f64,
    /// Scratch of the equilibration: cumulative row scaling, one pass's factors.
    e: Vec<f64>,
    dn: Vec<f64>,
    en: Vec<f64>,
}

/// Ruiz passes: on the plan bench's warm cycle 1 pass took 14 interior-point iterations, 3 to 40
/// passes 11 (clarabel's default is 10 passes; each costs about 1 % of a QP solve).
const EQUILIBRATION_PASSES: usize = 3;
/// Bounds on each cumulative scale factor (clarabel's defaults).
const SCALE_BOUNDS: (f64, f64) = (1e-4, 1e4);

impl Scaled {
    /// Holds `qp` unscaled.
    fn fill(&mut self, pp: &Pattern, ap: &Pattern, qp: &Qp) {
        pp.values_into(&qp.p, &mut self.p);
        ap.values_into(&qp.a, &mut self.a);
        self.q.clone_from(&qp.q);
        self.b.clone_from(&qp.b);
        self.d.clear();
        self.d.resize(qp.n, 1.0);
        self.cost = 1.0;
    }

    /// Largest magnitude in each column of the symmetric P (given by its upper triangle), into `out`.
    fn p_col_norms(&self, pp: &Pattern, out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        for c in 0..pp.n {
            for k in pp.colptr[c]..pp.colptr[c + 1] {
                let (r, v) = (pp.rowval[k], self.p[k].abs());
                out[c] = out[c].max(v);
                out[r] = out[r].max(v);
            }
        }
    }

    fn equilibrate(&mut self, pp: &Pattern, ap: &Pattern) {
        let (n, m) = (pp.n, ap.m);
        let (lo, hi) = SCALE_BOUNDS;
        // Cumulative row scaling and cost scaling (only their bounds need them: the solution is
        // unscaled by D alone).
        let (mut e, mut dn, mut en) =
            (std::mem::take(&mut self.e), std::mem::take(&mut self.dn), std::mem::take(&mut self.en));
        for (v, len, init) in [(&mut e, m, 1.0), (&mut dn, n, 0.0), (&mut en, m, 0.0)] {
            v.clear();
            v.resize(len, init);
        }
        let mut cost = 1.0;
        // One pass's factor from a norm, keeping the cumulative factor within the bounds.
        let factor = |norm: f64, total: f64| {
            let f = if norm == 0.0 { 1.0 } else { 1.0 / norm.sqrt() };
            f.clamp(lo / total, hi / total)
        };
        for _ in 0..EQUILIBRATION_PASSES {
            // KKT column norms: [P A'] for the variables, A's rows for the constraints.
            self.p_col_norms(pp, &mut dn);
            en.iter_mut().for_each(|v| *v = 0.0);
            for (c, norm) in dn.iter_mut().enumerate() {
                for k in ap.colptr[c]..ap.colptr[c + 1] {
                    let (r, v) = (ap.rowval[k], self.a[k].abs());
                    *norm = norm.max(v);
                    en[r] = en[r].max(v);
                }
            }
            dn.iter_mut().zip(&self.d).for_each(|(v, &d)| *v = factor(*v, d));
            en.iter_mut().zip(&e).for_each(|(v, &t)| *v = factor(*v, t));
            for c in 0..n {
                for k in pp.colptr[c]..pp.colptr[c + 1] {
                    self.p[k] *= dn[pp.rowval[k]] * dn[c];
                }
                for k in ap.colptr[c]..ap.colptr[c + 1] {
                    self.a[k] *= en[ap.rowval[k]] * dn[c];
                }
                self.q[c] *= dn[c];
                self.d[c] *= dn[c];
            }
            self.b.iter_mut().zip(&en).for_each(|(b, f)| *b *= f);
            e.iter_mut().zip(&en).for_each(|(t, f)| *t *= f);
            // Cost: the larger of q's largest entry and P's mean column norm becomes 1.
            self.p_col_norms(pp, &mut dn);
            let mean = dn.iter().sum::<f64>() / n.max(1) as f64;
            let q_max = self.q.iter().fold(0.0, |a: f64, v| a.max(v.abs()));
            if mean > 0.0 && q_max > 0.0 {
                let f = (1.0 / mean.max(q_max)).clamp(lo / cost, hi / cost);
                self.p.iter_mut().for_each(|v| *v *= f);
                self.q.iter_mut().for_each(|v| *v *= f);
                cost *= f;
            }
        }
        self.cost = cost;
        (self.e, self.dn, self.en) = (e, dn, en);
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
        let z = s.solve(&small(), Stop::gap(1e-8)).unwrap().z;
        assert!((z[0] - 1.5).abs() < 1e-4 && (z[1] - 0.5).abs() < 1e-4, "{z:?}");
        // Same layout, new data: the solver is updated, not rebuilt.
        let mut qp = small();
        qp.b = vec![2.0, 5.0];
        let z = s.solve(&qp, Stop::gap(1e-8)).unwrap().z;
        assert!((z[0] - 0.5).abs() < 1e-4 && (z[1] - 1.5).abs() < 1e-4, "{z:?}");
        assert!((qp.objective(&z) - (0.25 + 0.25 - 5.0)).abs() < 1e-4);
    }

    /// Each gap gets its own persistent solver; a looser gap takes no more iterations and stops
    /// within its tolerance of the solution.
    #[test]
    fn each_gap_is_solved_to_its_own_tolerance() {
        let mut s = Clarabel::new(100);
        let tight = s.solve(&small(), Stop::gap(1e-10)).unwrap();
        let loose = s.solve(&small(), Stop::gap(1e-2)).unwrap();
        assert_eq!(s.solvers.len(), 2);
        assert!(loose.iterations < tight.iterations, "{} vs {}", loose.iterations, tight.iterations);
        assert!((tight.z[0] - 1.5).abs() < 1e-8 && (loose.z[0] - 1.5).abs() < 1e-1, "{:?} {:?}", tight.z, loose.z);
        // Back to the first gap: its solver is updated, not rebuilt.
        assert_eq!(s.solve(&small(), Stop::gap(1e-10)).unwrap(), tight);
        assert_eq!(s.solvers.len(), 2);
    }

    /// From the feasible point (2, 0), objective 0, the optimum -2.5 is a decrease of 2.5: a
    /// solve that may stop at a gap of a tenth of the predicted decrease stops earlier than the
    /// gap alone allows, with its objective within that tenth of the optimum; a fraction of 0
    /// changes nothing, and the rule holds for one solve only.
    #[test]
    fn a_gap_below_a_fraction_of_the_predicted_decrease_stops_early() {
        let mut s = Clarabel::new(100);
        let start = small().objective(&[2.0, 0.0]);
        assert_eq!(start, 0.0);
        let by_gap = s.solve(&small(), Stop::gap(1e-10)).unwrap();
        let rule = |fraction| Stop { gap: 1e-10, decrease: Some(DecreaseStop { start, fraction }) };
        let early = s.solve(&small(), rule(0.1)).unwrap();
        assert!(early.iterations < by_gap.iterations, "{} vs {}", early.iterations, by_gap.iterations);
        let f = small().objective(&early.z);
        assert!(f + 2.5 >= -1e-6 && f + 2.5 <= 0.1 * (start - f), "objective {f}");
        assert_eq!(s.solve(&small(), rule(0.0)).unwrap(), by_gap);
        assert_eq!(s.solve(&small(), Stop::gap(1e-10)).unwrap(), by_gap);
    }

    /// The QP of `small` with its cost times 1e5, its variables in other units (z1 = 1e-3 w1) and
    /// its inequality row times 1e4: the same solution, through a fresh solver and an updated one.
    #[test]
    fn equilibration_leaves_the_solution_unchanged() {
        let mut qp = Qp { n: 2, n_eq: 1, ..Qp::default() };
        qp.p.push(0, 0, 2e5);
        qp.p.push(1, 1, 2e5 * 1e-6);
        qp.q = vec![-2e5, -4e5 * 1e-3];
        qp.a.push(0, 0, 1.0);
        qp.a.push(0, 1, 1e-3);
        qp.a.push(1, 1, 1e4 * 1e-3);
        qp.b = vec![2.0, 0.5 * 1e4];
        let mut s = Clarabel::new(100);
        for _ in 0..2 {
            let w = s.solve(&qp, Stop::gap(1e-8)).unwrap().z;
            assert!((w[0] - 1.5).abs() < 1e-4 && (w[1] * 1e-3 - 0.5).abs() < 1e-4, "{w:?}");
        }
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
        match Clarabel::new(100).solve(&qp, Stop::gap(1e-8)) {
            Err(QpError::Status(s)) => assert!(s.contains("Infeasible"), "{s}"),
            other => panic!("{other:?}"),
        }
    }
}
