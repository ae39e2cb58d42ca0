//! The cost, as terms: each term computes its value on a trajectory and adds its own convex
//! quadratic model around that trajectory to the QP. [`Problem::cost`] and the QP build are loops
//! over [`Term::ALL`], so the cost the SCP minimises and the model it steps on cannot drift apart
//! (a test checks every model against finite differences of its term).
//!
//! - risk: `w_risk sum_k R_hat_k` (first order plus the footprint's PSD curvature);
//! - effort and smoothness: exact quadratics in the inputs;
//! - tracking (steps 1 .. N-1) and terminal (step N, times `terminal_factor`): lateral offset,
//!   heading error and speed error of the footprint centre (Gauss-Newton), plus `w_steer steer^2`;
//! - soft constraints (speed, steering, corridor, risk budget, keep-out): `l v + q v^2` of the
//!   violation `v = max(0, g_1, g_2)` of their linearised rows, modelled with one slack per step.

use serde::Serialize;

use super::footprint::Curvature;
use super::layout::{Layout, SlackKind, NX};
use super::model::{Input, State};
use super::model::{STEER, V, X, Y, YAW};
use super::problem::{Problem, StepData, COLLISION_ROWS};
use super::qp::{Qp, SoftRow};
use crate::geometry::{heading, Vec2};

/// One term of the cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Term {
    Risk,
    Effort,
    Smoothness,
    Tracking,
    Terminal,
    Soft(SlackKind),
}

impl Term {
    pub const ALL: [Term; 10] = [
        Term::Risk,
        Term::Effort,
        Term::Smoothness,
        Term::Tracking,
        Term::Terminal,
        Term::Soft(SlackKind::Speed),
        Term::Soft(SlackKind::Steer),
        Term::Soft(SlackKind::Corridor),
        Term::Soft(SlackKind::RiskBudget),
        Term::Soft(SlackKind::KeepOut),
    ];

    pub fn name(self) -> &'static str {
        match self {
            Term::Risk => "risk",
            Term::Effort => "effort",
            Term::Smoothness => "smoothness",
            Term::Tracking => "tracking",
            Term::Terminal => "terminal",
            Term::Soft(k) => k.name(),
        }
    }

    /// Whether the term reads the field's part of a state's data (its footprint risk).
    pub fn reads_field(self) -> bool {
        matches!(self, Term::Risk | Term::Soft(SlackKind::RiskBudget))
    }

    /// The term's value on states `xs`, inputs `us` and the states' data `steps`: the input
    /// terms' [`Term::of_inputs`], or the sum of the state terms' [`Term::at_state`] over the
    /// states.
    pub fn value(self, p: &Problem, xs: &[State], us: &[Input], steps: &[StepData]) -> f64 {
        match self {
            Term::Effort | Term::Smoothness => self.of_inputs(p, us),
            _ => xs.iter().zip(steps).enumerate().map(|(k, (x, d))| self.at_state(p, k, x, d)).sum(),
        }
    }

    /// The value of an input term (effort, smoothness) on inputs `us`; zero for the others.
    pub fn of_inputs(self, p: &Problem, us: &[Input]) -> f64 {
        let w = p.params;
        match self {
            Term::Effort => us.iter().map(|u| w.w_accel * u[0] * u[0] + w.w_steer_rate * u[1] * u[1]).sum(),
            Term::Smoothness => {
                let mut prev = p.u_prev;
                let mut sum = 0.0;
                for u in us {
                    sum += w.w_jerk * (u[0] - prev[0]).powi(2) + w.w_steer_rate_change * (u[1] - prev[1]).powi(2);
                    prev = *u;
                }
                sum
            }
            _ => 0.0,
        }
    }

    /// A state term's part at state `k` (of 0 ..= N) with data `d`; zero for the input terms
    /// and at the states the term does not count. Every part is non-negative (the weights
    /// are, as the config check ensures), which [`Problem::evaluate_within`] relies on.
    pub fn at_state(self, p: &Problem, k: usize, x: &State, d: &StepData) -> f64 {
        let w = p.params;
        let n = p.n();
        match self {
            Term::Risk if k >= 1 => w.w_risk * d.risk.total.value,
            Term::Tracking if k >= 1 => {
                let track = if k < n { tracking(p, k, x, d).iter().map(|r| r.0 * r.1 * r.1).sum() } else { 0.0 };
                track + w.w_steer * x[STEER] * x[STEER]
            }
            Term::Terminal if k == n => {
                let track: f64 = tracking(p, n, x, d).iter().map(|r| r.0 * r.1 * r.1).sum();
                w.terminal_factor * track
            }
            Term::Soft(kind) => {
                let (l, q) = penalty(p, kind);
                let v = violation(&rows(p, kind, x, d), kind);
                l * v + q * v * v
            }
            _ => 0.0,
        }
    }

    /// Adds the term's convex model around `t` to `qp`: objective entries, and for a soft
    /// constraint its rows `g + grad . (x - x_bar) - s <= 0` and `s >= 0` (inequalities; call after
    /// the equality rows).
    #[allow(clippy::too_many_arguments)]
    pub fn model(
        self,
        p: &Problem,
        xs: &[State],
        us: &[Input],
        steps: &[StepData],
        layout: &Layout,
        curvature: Curvature,
        qp: &mut Qp,
    ) {
        let w = p.params;
        let n = p.n();
        let pose = |k: usize| [layout.x(k, X), layout.x(k, Y), layout.x(k, YAW)];
        match self {
            Term::Risk => {
                for k in 1..=n {
                    let (x, r) = (&xs[k], &steps[k].risk.total);
                    let tau = w.time_indexed_field.then_some(k as f64 * w.dt);
                    let hess = match curvature {
                        Curvature::GaussNewton => r.hess,
                        Curvature::Analytic => p.footprint.risk_curvature(
                            p.field,
                            x[X],
                            x[Y],
                            x[YAW],
                            tau,
                            Some(&p.cost_weights),
                            &steps[k].samples,
                            w.footprint_aggregation,
                            w.smooth_max_sharpness,
                        ),
                    };
                    let h = hess * w.w_risk;
                    let g = r.grad * w.w_risk;
                    qp.add_model(
                        pose(k),
                        [x[X], x[Y], x[YAW]],
                        [g[0], g[1], g[2]],
                        [
                            [h[(0, 0)], h[(0, 1)], h[(0, 2)]],
                            [h[(1, 0)], h[(1, 1)], h[(1, 2)]],
                            [h[(2, 0)], h[(2, 1)], h[(2, 2)]],
                        ],
                    );
                }
            }
            Term::Effort => {
                for (k, u) in us.iter().enumerate() {
                    for (j, wj) in [(0, w.w_accel), (1, w.w_steer_rate)] {
                        qp.add_model([layout.u(k, j)], [u[j]], [2.0 * wj * u[j]], [[2.0 * wj]]);
                    }
                }
            }
            Term::Smoothness => {
                for (k, u) in us.iter().enumerate() {
                    for (j, wj) in [(0, w.w_jerk), (1, w.w_steer_rate_change)] {
                        if k == 0 {
                            let d = u[j] - p.u_prev[j];
                            qp.add_model([layout.u(0, j)], [u[j]], [2.0 * wj * d], [[2.0 * wj]]);
                        } else {
                            let prev = us[k - 1][j];
                            let d = u[j] - prev;
                            qp.add_model(
                                [layout.u(k - 1, j), layout.u(k, j)],
                                [prev, u[j]],
                                [-2.0 * wj * d, 2.0 * wj * d],
                                [[2.0 * wj, -2.0 * wj], [-2.0 * wj, 2.0 * wj]],
                            );
                        }
                    }
                }
            }
            Term::Tracking | Term::Terminal => {
                let ks: Vec<usize> = if self == Term::Terminal { vec![n] } else { (1..n).collect() };
                let factor = if self == Term::Terminal { w.terminal_factor } else { 1.0 };
                for k in ks {
                    let x = &xs[k];
                    // Each residual r with weight c and gradient J over (x, y, yaw, v): c (r + J d)^2.
                    for (c, r, jac) in tracking(p, k, x, &steps[k]) {
                        let c = c * factor;
                        let vars = [layout.x(k, X), layout.x(k, Y), layout.x(k, YAW), layout.x(k, V)];
                        let at = [x[X], x[Y], x[YAW], x[V]];
                        let g = jac.map(|j| 2.0 * c * r * j);
                        let h = jac.map(|a| jac.map(|b| 2.0 * c * a * b));
                        qp.add_model(vars, at, g, h);
                    }
                }
                if self == Term::Tracking {
                    for (k, x) in xs.iter().enumerate().skip(1) {
                        let s = x[STEER];
                        qp.add_model([layout.x(k, STEER)], [s], [2.0 * w.w_steer * s], [[2.0 * w.w_steer]]);
                    }
                }
            }
            Term::Soft(kind) => {
                let (l, q) = penalty(p, kind);
                if is_off(p, kind) {
                    // A constraint without penalty is off. Its slack enters no row; `s^2` makes
                    // zero its unique optimum (a free slack would leave the QP without a unique
                    // solution), and [`slacks`] puts it there, so the model is zero at the
                    // linearisation point and at the solution. Two rows pinning it to zero
                    // instead gave the interior-point method a constraint set without interior.
                    for k in 0..=n {
                        qp.add_model([layout.slack(k, kind)], [0.0], [0.0], [[2.0]]);
                    }
                    return;
                }
                for k in 0..=n {
                    let x = &xs[k];
                    let s = layout.slack(k, kind);
                    qp.add_model([s], [0.0], [l], [[2.0 * q]]);
                    let rs = rows(p, kind, x, &steps[k]);
                    let vars = row_vars(kind);
                    for (slot, row) in rs[..kind_rows(kind)].iter().enumerate() {
                        // Only the state components a kind can depend on enter the pattern, so
                        // the QP stays as sparse as the constraint.
                        let mut entries = [(0, 0.0); NX + 1];
                        let mut rhs = -row.value;
                        for (e, &i) in entries.iter_mut().zip(vars) {
                            *e = (layout.x(k, i), row.grad[i]);
                            rhs += row.grad[i] * x[i];
                        }
                        entries[vars.len()] = (s, -1.0);
                        let r = qp.row(&entries[..=vars.len()], rhs);
                        let mut grad = [0.0; NX];
                        for &i in vars {
                            grad[i] = row.grad[i];
                        }
                        qp.soft.push(SoftRow { row: r, k, kind, slot, grad });
                    }
                    qp.row(&[(s, -1.0)], 0.0);
                }
            }
        }
    }
}

/// The tracking residuals of state `k`: (weight, residual, gradient over x, y, yaw, v) for the
/// lateral offset, the heading error and the speed error.
fn tracking(p: &Problem, k: usize, x: &State, d: &StepData) -> [(f64, f64, [f64; 4]); 3] {
    let w = p.params;
    let goal = p.emphasis(k);
    let (e, g) = (d.e, d.e_grad);
    let (v_ref, slope) = d.v_ref;
    let sg = d.s_grad;
    [
        (w.w_lateral * goal, e, [g[0], g[1], g[2], 0.0]),
        (w.w_heading * goal, x[YAW] - d.yaw_ref, [0.0, 0.0, 1.0, 0.0]),
        (w.w_speed, x[V] - v_ref, [-slope * sg[0], -slope * sg[1], -slope * sg[2], 1.0]),
    ]
}

/// Linear and quadratic penalty of a soft constraint.
fn penalty(p: &Problem, kind: SlackKind) -> (f64, f64) {
    let w = p.params;
    match kind {
        SlackKind::Speed | SlackKind::Steer => (w.slack_linear, w.slack_quadratic),
        SlackKind::Corridor => (w.road_slack_linear, w.road_slack_quadratic),
        SlackKind::RiskBudget => (w.risk_slack_linear, w.risk_slack_quadratic),
        SlackKind::KeepOut => (w.collision_slack_linear, w.collision_slack_quadratic),
    }
}

/// One linearised constraint row `g(x) <= 0`: its value and gradient over the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    pub value: f64,
    pub grad: [f64; NX],
}

const UNUSED: Row = Row { value: -1.0, grad: [0.0; NX] };

/// Rows each soft constraint puts in the QP per step (a fixed count keeps the QP's pattern).
fn kind_rows(kind: SlackKind) -> usize {
    match kind {
        SlackKind::RiskBudget => 1,
        SlackKind::KeepOut => COLLISION_ROWS,
        _ => 2,
    }
}

/// The state components a soft constraint's rows depend on.
fn row_vars(kind: SlackKind) -> &'static [usize] {
    match kind {
        SlackKind::Speed => &[V],
        SlackKind::Steer => &[V, STEER],
        SlackKind::Corridor | SlackKind::RiskBudget | SlackKind::KeepOut => &[X, Y, YAW],
    }
}

/// The violation of a soft constraint at a state: the largest row value, at least 0. For
/// keep-out the rows hold the closest pairs, so their largest value is the worst intrusion.
fn violation(rows: &[Row; 2], kind: SlackKind) -> f64 {
    rows[..kind_rows(kind)].iter().map(|r| r.value).fold(0.0, f64::max)
}

/// The rows of a soft constraint at state `x`.
pub fn rows(p: &Problem, kind: SlackKind, x: &State, d: &StepData) -> [Row; 2] {
    let veh = &p.vehicle;
    let mut g = [0.0; NX];
    match kind {
        SlackKind::Speed => {
            g[V] = 1.0;
            let lo = Row { value: veh.min_speed - x[V], grad: g.map(|v| -v) };
            [Row { value: x[V] - d.v_max, grad: g }, lo]
        }
        SlackKind::Steer => {
            let (b, db) = d.steer_bound;
            let (mut up, mut down) = (g, g);
            (up[STEER], up[V]) = (1.0, -db);
            (down[STEER], down[V]) = (-1.0, -db);
            [Row { value: x[STEER] - b, grad: up }, Row { value: -x[STEER] - b, grad: down }]
        }
        SlackKind::Corridor => d.corridor.map(|(value, gr)| {
            let mut grad = g;
            grad[..3].copy_from_slice(gr.as_slice());
            Row { value, grad }
        }),
        SlackKind::RiskBudget => {
            let ra = &d.risk.agents;
            (g[X], g[Y], g[YAW]) = (ra.grad[0], ra.grad[1], ra.grad[2]);
            [Row { value: ra.value - d.budget, grad: g }, UNUSED]
        }
        SlackKind::KeepOut => {
            // clearance - n'(c(x) - c_agent) <= 0, c the ego circle's centre.
            let mut out = [UNUSED; 2];
            for (slot, ko) in d.keep_out.iter().take(COLLISION_ROWS).enumerate() {
                let dc_dyaw = Vec2::new(-x[YAW].sin(), x[YAW].cos()) * ko.offset;
                let c = Vec2::new(x[X], x[Y]) + heading(x[YAW]) * ko.offset;
                let mut gr = [0.0; NX];
                (gr[X], gr[Y], gr[YAW]) = (-ko.normal.x, -ko.normal.y, -ko.normal.dot(&dc_dyaw));
                out[slot] = Row { value: ko.clearance - ko.normal.dot(&(c - ko.agent)), grad: gr };
            }
            out
        }
    }
}

/// The slack values of states (the violations; zero for a constraint without penalty, which is
/// off), per step and kind.
pub fn slacks(p: &Problem, xs: &[State], steps: &[StepData]) -> Vec<[f64; 5]> {
    let slack = |kind, x, d| if is_off(p, kind) { 0.0 } else { violation(&rows(p, kind, x, d), kind) };
    xs.iter().zip(steps).map(|(x, d)| SlackKind::ALL.map(|kind| slack(kind, x, d))).collect()
}

/// Whether a soft constraint is off: no penalty on its violation.
fn is_off(p: &Problem, kind: SlackKind) -> bool {
    penalty(p, kind) == (0.0, 0.0)
}

/// The cost of a trajectory, term by term.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CostBreakdown {
    pub risk: f64,
    pub effort: f64,
    pub smoothness: f64,
    pub tracking: f64,
    pub terminal: f64,
    /// The soft constraints' penalties, one by one, and their sum.
    pub speed_limit: f64,
    pub steer_limit: f64,
    pub corridor: f64,
    pub risk_budget: f64,
    pub keep_out: f64,
    pub slack: f64,
    pub total: f64,
}

impl CostBreakdown {
    /// Records a term's value (and keeps the sums).
    pub fn set(&mut self, term: Term, v: f64) {
        let slot = match term {
            Term::Risk => &mut self.risk,
            Term::Effort => &mut self.effort,
            Term::Smoothness => &mut self.smoothness,
            Term::Tracking => &mut self.tracking,
            Term::Terminal => &mut self.terminal,
            Term::Soft(SlackKind::Speed) => &mut self.speed_limit,
            Term::Soft(SlackKind::Steer) => &mut self.steer_limit,
            Term::Soft(SlackKind::Corridor) => &mut self.corridor,
            Term::Soft(SlackKind::RiskBudget) => &mut self.risk_budget,
            Term::Soft(SlackKind::KeepOut) => &mut self.keep_out,
        };
        *slot = v;
        self.slack = self.speed_limit + self.steer_limit + self.corridor + self.risk_budget + self.keep_out;
        self.total = self.risk + self.effort + self.smoothness + self.tracking + self.terminal + self.slack;
    }

    /// A term's value.
    pub fn get(&self, term: Term) -> f64 {
        match term {
            Term::Risk => self.risk,
            Term::Effort => self.effort,
            Term::Smoothness => self.smoothness,
            Term::Tracking => self.tracking,
            Term::Terminal => self.terminal,
            Term::Soft(SlackKind::Speed) => self.speed_limit,
            Term::Soft(SlackKind::Steer) => self.steer_limit,
            Term::Soft(SlackKind::Corridor) => self.corridor,
            Term::Soft(SlackKind::RiskBudget) => self.risk_budget,
            Term::Soft(SlackKind::KeepOut) => self.keep_out,
        }
    }
}
