//! Sequential convex programming. Each iteration linearises the dynamics around the current
//! trajectory, convexifies the footprint risk (first order plus a PSD second-order model),
//! linearises the lateral offset from the route, and solves one sparse QP with the inputs
//! boxed by their limits and a trust region. The candidate inputs are rolled out through the
//! nonlinear model, so every iterate is dynamically exact; it is accepted when the actual cost
//! decrease is at least a tenth of the predicted one (the trust region grows when the model
//! predicts well and shrinks when it does not). Speed, steering and the drivable corridor are
//! soft constraints with penalised slack, so the QP is feasible from any start. A failed QP
//! halves the trust region; after `max_failures` the plan falls back to braking along the route.

use std::time::Instant;

use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use super::footprint::{Footprint, FootprintRisk};
use super::model::{Bicycle, Input, InputJac, State, StateJac, STEER, V, YAW};
use super::obstacles::Obstacles;
use super::profile::{RoutePoint, RouteProfile};
use super::qp::{Qp, QpSolver};
use crate::config::{PlanParams, VehicleParams};
use crate::field::Field;
use crate::geometry::{heading, wrap_angle, Vec2};

/// Speed behaviour of the route follower that seeds the SCP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedTarget {
    /// Track the desired speed (capped on curves).
    Desired,
    /// Brake to a stop at the fallback deceleration.
    Brake,
    /// Come to a stop within this distance [m].
    StopWithin(f64),
}

/// One planning problem: everything the optimiser reads.
pub struct Problem<'a> {
    /// Initial state (rear axle).
    pub x0: State,
    /// The input applied in the previous cycle (for the smoothness term).
    pub u_prev: Input,
    pub model: Bicycle,
    pub footprint: &'a Footprint,
    pub route: &'a RouteProfile,
    pub desired_speed: f64,
    pub field: &'a Field,
    /// Predicted agent occupancy per step (kept out of with a margin).
    pub obstacles: &'a Obstacles,
    /// Current position of each scenario agent (indexed like the scenario's agents; absent ones
    /// far away), to tell agents ahead from agents behind.
    pub agent_positions: &'a [Vec2],
    pub vehicle: &'a VehicleParams,
    pub params: &'a PlanParams,
}

/// Slack variables per step: speed, steering, corridor, risk budget, collision.
const SLACKS: usize = 5;

/// Collision rows per step in the QP (the most critical ego-agent circle pairs).
const COLLISION_ROWS: usize = 2;
/// Pairs farther apart than this [m] get no row.
const COLLISION_REACH: f64 = 6.0;

/// A linearised keep-out pair: ego circle `i` against an agent circle.
#[derive(Debug, Clone, Copy)]
struct KeepOut {
    /// Offset of the ego circle ahead of the rear axle [m].
    offset: f64,
    /// Unit normal from the agent circle to the ego circle.
    normal: Vec2,
    agent: Vec2,
    /// Required centre distance: radii plus margin.
    clearance: f64,
}

/// How a plan ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// The relative cost decrease fell below the tolerance.
    Converged,
    /// The iteration budget ran out (the best iterate is returned).
    MaxIterations,
    /// The time budget ran out (the best iterate is returned).
    TimeBudget,
    /// Repeated QP failures: a braking plan along the route.
    Fallback,
}

/// The cost of a trajectory, term by term.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CostBreakdown {
    pub risk: f64,
    pub effort: f64,
    pub smoothness: f64,
    pub tracking: f64,
    pub terminal: f64,
    pub slack: f64,
    pub total: f64,
}

/// A plan: the trajectory and how it was found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    pub status: PlanStatus,
    pub iterations: usize,
    pub qp_solves: usize,
    pub qp_failures: usize,
    /// Wall-clock time of the whole plan [ms].
    pub solve_ms: f64,
    pub cost: CostBreakdown,
    /// States (rear axle: x, y, yaw, v, steer), N + 1 of them.
    pub states: Vec<[f64; 5]>,
    /// Inputs (acceleration, steering rate), N of them.
    pub inputs: Vec<[f64; 2]>,
    /// The aggregated footprint risk and its largest sample, per state.
    pub footprint_risk: Vec<f64>,
    pub peak_risk: Vec<f64>,
    /// The same for the agents' part of the field alone (MAF + VRF), which the risk budget bounds.
    pub agent_risk: Vec<f64>,
    pub agent_peak_risk: Vec<f64>,
    /// What happened beyond the status: soft limits active at the start, trust-region events,
    /// the reason for a fallback.
    pub notes: Vec<String>,
}

impl Plan {
    /// The inputs shifted by one step (the last repeated): the warm start of the next cycle.
    pub fn shifted_inputs(&self) -> Vec<Input> {
        let mut u: Vec<Input> = self.inputs.iter().skip(1).map(|u| Input::new(u[0], u[1])).collect();
        u.push(u.last().copied().unwrap_or_else(Input::zeros));
        u
    }
}

/// Per-step data at the linearisation point.
struct StepData {
    risk: FootprintRisk,
    rp: RoutePoint,
    /// Lateral offset of the footprint centre and its gradient in (x, y, yaw).
    e: f64,
    e_grad: Vector3<f64>,
    /// Allowed lateral offsets of the centre.
    e_lo: f64,
    e_hi: f64,
    /// Reference heading (unwrapped to the state's yaw) and speed.
    yaw_ref: f64,
    v_ref: f64,
    /// The most critical keep-out pairs and the worst intrusion over all pairs.
    keep_out: Vec<KeepOut>,
    intrusion: f64,
}

struct Trajectory {
    xs: Vec<State>,
    us: Vec<Input>,
    steps: Vec<StepData>,
    cost: CostBreakdown,
}

impl Problem<'_> {
    fn n(&self) -> usize {
        self.params.steps
    }

    /// Data of state `x` at step `k`.
    fn step_data(&self, k: usize, x: &State, ahead: &[bool]) -> StepData {
        let p = self.params;
        let tau = p.time_indexed_field.then_some(k as f64 * p.dt);
        let risk = self.footprint.risk_selected(
            self.field,
            x[0],
            x[1],
            x[YAW],
            tau,
            Some(ahead),
            p.footprint_aggregation,
            p.smooth_max_sharpness,
        );
        let c = self.footprint.center(x[0], x[1], x[YAW]);
        let rp = self.route.project(c);
        let e = rp.normal.dot(&(c - rp.point));
        // dc/dyaw = offset * (-sin, cos).
        let dc_dyaw = Vec2::new(-x[YAW].sin(), x[YAW].cos()) * self.footprint.center_offset;
        let e_grad = Vector3::new(rp.normal.x, rp.normal.y, rp.normal.dot(&dc_dyaw));
        let (left, right) = self.route.extents(rp.s);
        let half = self.footprint.width / 2.0 + p.road_margin;
        let (mut e_lo, mut e_hi) = (right + half, left - half);
        if e_lo > e_hi {
            let mid = (e_lo + e_hi) / 2.0;
            e_lo = mid;
            e_hi = mid;
        }
        let yaw_ref = x[YAW] + wrap_angle(rp.heading - x[YAW]);
        let v_ref = self.desired_speed.min(self.route.speed_cap(rp.s)).min(self.vehicle.max_speed);
        let (keep_out, intrusion) = self.keep_out(k, x);
        StepData { risk, rp, e, e_grad, e_lo, e_hi, yaw_ref, v_ref, keep_out, intrusion }
    }

    /// Which agents the risk budget covers: those not more than one ego length behind the ego's
    /// rear at the planning instant (the field's agents in order); alongside and ahead count. Risk
    /// from traffic behind is the follower's to manage; it stays in the cost but does not push the
    /// ego. Computed once per trajectory evaluation.
    fn ahead(&self) -> Vec<bool> {
        let c = self.footprint.center(self.x0[0], self.x0[1], self.x0[YAW]);
        let h = heading(self.x0[YAW]);
        let behind = -1.5 * self.footprint.length;
        self.field
            .agents
            .iter()
            .map(|a| self.agent_positions.get(a.agent).is_none_or(|p| (p - c).dot(&h) > behind))
            .collect()
    }

    /// The keep-out pairs of state `x` at step `k`: the `COLLISION_ROWS` closest (within reach),
    /// and the largest intrusion of any pair.
    fn keep_out(&self, k: usize, x: &State) -> (Vec<KeepOut>, f64) {
        let Some(circles) = self.obstacles.steps.get(k) else { return (vec![], 0.0) };
        let (offsets, r_ego) = super::obstacles::cover(self.footprint.length, self.footprint.width);
        let h = heading(x[YAW]);
        let mut pairs: Vec<(f64, KeepOut)> = Vec::new();
        let mut intrusion: f64 = 0.0;
        for o in &offsets {
            let offset = self.footprint.center_offset + o;
            let c = Vec2::new(x[0], x[1]) + h * offset;
            for a in circles {
                let d = c - a.c;
                let dist = d.norm();
                let clearance = r_ego + a.r + self.params.collision_margin;
                intrusion = intrusion.max(clearance - dist);
                if dist - clearance < COLLISION_REACH {
                    let normal = if dist > 1e-6 { d / dist } else { -h };
                    pairs.push((dist - clearance, KeepOut { offset, normal, agent: a.c, clearance }));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        (pairs.into_iter().take(COLLISION_ROWS).map(|p| p.1).collect(), intrusion.max(0.0))
    }

    /// The steering bound at speed `v`: the vehicle's, tightened so that the lateral acceleration
    /// `v^2 tan(steer) / L` stays within `max_lat_accel`.
    fn steer_bound(&self, v: f64) -> f64 {
        self.vehicle.max_steer.min(lateral_steer_limit(self.vehicle.max_lat_accel, self.model.wheelbase, v))
    }

    /// Soft-limit violations of a state: speed, steering, corridor, risk budget, collision.
    fn violations(&self, x: &State, d: &StepData) -> [f64; SLACKS] {
        let v = self.vehicle;
        [
            (x[V] - v.max_speed).max(v.min_speed - x[V]).max(0.0),
            (x[STEER].abs() - self.steer_bound(x[V])).max(0.0),
            (d.e - d.e_hi).max(d.e_lo - d.e).max(0.0),
            (d.risk.agents.value - self.params.risk_budget).max(0.0),
            d.intrusion,
        ]
    }

    /// Linear and quadratic penalty of slack j.
    fn slack_weights(&self, j: usize) -> (f64, f64) {
        let p = self.params;
        match j {
            2 => (p.road_slack_linear, p.road_slack_quadratic),
            3 => (p.risk_slack_linear, p.risk_slack_quadratic),
            4 => (p.collision_slack_linear, p.collision_slack_quadratic),
            _ => (p.slack_linear, p.slack_quadratic),
        }
    }

    fn evaluate(&self, us: Vec<Input>) -> Trajectory {
        let xs = self.model.rollout(&self.x0, &us, self.params.dt);
        let ahead = self.ahead();
        let steps: Vec<StepData> = xs.iter().enumerate().map(|(k, x)| self.step_data(k, x, &ahead)).collect();
        let cost = self.cost(&xs, &us, &steps);
        Trajectory { xs, us, steps, cost }
    }

    fn cost(&self, xs: &[State], us: &[Input], steps: &[StepData]) -> CostBreakdown {
        let p = self.params;
        let n = self.n();
        let mut c = CostBreakdown::default();
        for k in 1..=n {
            let (x, d) = (&xs[k], &steps[k]);
            c.risk += p.w_risk * d.risk.total.value;
            let track = p.w_lateral * d.e * d.e
                + p.w_heading * (x[YAW] - d.yaw_ref).powi(2)
                + p.w_speed * (x[V] - d.v_ref).powi(2);
            if k == n {
                c.terminal += p.terminal_factor * track;
            } else {
                c.tracking += track;
            }
            c.tracking += p.w_steer * x[STEER] * x[STEER];
        }
        for k in 0..=n {
            for (j, v) in self.violations(&xs[k], &steps[k]).into_iter().enumerate() {
                let (l, q) = self.slack_weights(j);
                c.slack += l * v + q * v * v;
            }
        }
        let mut prev = self.u_prev;
        for u in us {
            c.effort += p.w_accel * u[0] * u[0] + p.w_steer_rate * u[1] * u[1];
            c.smoothness += p.w_jerk * (u[0] - prev[0]).powi(2) + p.w_steer_rate_change * (u[1] - prev[1]).powi(2);
            prev = *u;
        }
        c.total = c.risk + c.effort + c.smoothness + c.tracking + c.terminal + c.slack;
        c
    }

    /// Inputs of a simple route follower: pure pursuit on the reference and a proportional
    /// speed controller toward the target (the desired speed, braking, or a stop within a
    /// distance).
    pub fn follow_route(&self, target: SpeedTarget) -> Vec<Input> {
        let (p, v) = (self.params, self.vehicle);
        let mut x = self.x0;
        let mut travelled = 0.0;
        let mut us = Vec::with_capacity(self.n());
        let ahead = self.ahead();
        for k in 0..self.n() {
            let d = self.step_data(k, &x, &ahead);
            let look = (2.0 + 0.8 * x[V]).max(4.0);
            let goal = self.route.reference.point_at(d.rp.s + look);
            let rel = goal - Vec2::new(x[0], x[1]);
            let alpha = wrap_angle(rel.y.atan2(rel.x) - x[YAW]);
            let steer_goal = (2.0 * self.model.wheelbase * alpha.sin() / rel.norm().max(1e-3))
                .atan()
                .clamp(-v.max_steer, v.max_steer);
            let w = ((steer_goal - x[STEER]) / p.dt).clamp(-v.max_steer_rate, v.max_steer_rate);
            let brake = |v_goal: f64| ((v_goal - x[V]) / p.dt).clamp(-p.fallback_decel, 0.0);
            let a = match target {
                SpeedTarget::Desired => (d.v_ref - x[V]).clamp(v.min_accel, v.max_accel),
                SpeedTarget::Brake => brake(0.0),
                SpeedTarget::StopWithin(dist) => {
                    // v(s) = sqrt(2 b (dist - s)) reaches zero at `dist` with deceleration b.
                    let left = (dist - travelled).max(0.0);
                    let b = (x[V] * x[V] / (2.0 * (dist - travelled).max(0.5))).clamp(0.5, -v.min_accel);
                    let v_goal = (2.0 * b * left).sqrt().min(d.v_ref);
                    ((v_goal - x[V]) / p.dt).clamp(v.min_accel, v.max_accel)
                }
            };
            let u = Input::new(a, w);
            let next = self.model.step(&x, &u, p.dt);
            travelled += (next.fixed_rows::<2>(0) - x.fixed_rows::<2>(0)).norm();
            x = next;
            us.push(u);
        }
        us
    }

    /// Initial guesses: following the route at the desired speed, and, if that breaks the risk
    /// budget, stopping short of the first step that does (the yielding alternative). The SCP
    /// starts from the cheaper; a local method cannot switch between passing and yielding itself.
    fn initial_guesses(&self) -> Vec<Trajectory> {
        let go = self.evaluate(self.follow_route(SpeedTarget::Desired));
        let first_over =
            go.steps.iter().position(|d| d.risk.agents.value > self.params.risk_budget || d.intrusion > 0.0);
        let mut out = vec![];
        if let Some(k) = first_over {
            let dist: f64 =
                go.xs.windows(2).take(k).map(|w| (w[1].fixed_rows::<2>(0) - w[0].fixed_rows::<2>(0)).norm()).sum();
            let stop = self.evaluate(self.follow_route(SpeedTarget::StopWithin((dist - 1.0).max(0.0))));
            out.push(stop);
        }
        out.push(go);
        out
    }

    /// The trajectory of `inputs` from the initial state, reported like a plan (status
    /// `MaxIterations`, no SCP iterations): for comparing other controllers on the same terms.
    pub fn assess(&self, inputs: Vec<Input>) -> Plan {
        plan_from(&self.evaluate(inputs), PlanStatus::MaxIterations, (0, 0, 0), Instant::now(), vec![])
    }

    /// Builds the QP around `t` with trust-region radii `(da, dw)`; returns it with the point
    /// `z_bar` that represents `t` in its variables.
    fn build_qp(&self, t: &Trajectory, da: f64, dw: f64, qp: &mut Qp) -> Vec<f64> {
        let (p, veh) = (self.params, self.vehicle);
        let n = self.n();
        let xo = |k: usize| 5 * k;
        let uo = |k: usize| 5 * (n + 1) + 2 * k;
        let so = |k: usize, j: usize| 5 * (n + 1) + 2 * n + SLACKS * k + j;
        let nz = 5 * (n + 1) + 2 * n + SLACKS * (n + 1);
        qp.n = nz;
        qp.n_eq = 5 * (n + 1);
        qp.p.clear();
        qp.a.clear();
        qp.q.clear();
        qp.q.resize(nz, 0.0);
        qp.b.clear();
        let mut z_bar = vec![0.0; nz];
        // --- cost
        for k in 1..=n {
            let (x, d) = (&t.xs[k], &t.steps[k]);
            let wf = if k == n { p.terminal_factor } else { 1.0 };
            let xi = Vector3::new(x[0], x[1], x[YAW]);
            let wl = p.w_lateral * wf;
            let r = &d.risk.total;
            let h: Matrix3<f64> = r.hess * p.w_risk + d.e_grad * d.e_grad.transpose() * (2.0 * wl);
            let g: Vector3<f64> =
                r.grad * p.w_risk - r.hess * xi * p.w_risk + d.e_grad * (2.0 * wl * (d.e - d.e_grad.dot(&xi)));
            for i in 0..3 {
                for j in i..3 {
                    let extra = if i == 2 && j == 2 { 2.0 * p.w_heading * wf } else { 0.0 };
                    qp.p.push(xo(k) + i, xo(k) + j, h[(i, j)] + extra);
                }
                qp.q[xo(k) + i] += g[i];
            }
            qp.q[xo(k) + YAW] -= 2.0 * p.w_heading * wf * d.yaw_ref;
            qp.p.push(xo(k) + V, xo(k) + V, 2.0 * p.w_speed * wf);
            qp.q[xo(k) + V] -= 2.0 * p.w_speed * wf * d.v_ref;
            qp.p.push(xo(k) + STEER, xo(k) + STEER, 2.0 * p.w_steer);
        }
        for k in 0..n {
            qp.p.push(uo(k), uo(k), 2.0 * (p.w_accel + p.w_jerk) + if k + 1 < n { 2.0 * p.w_jerk } else { 0.0 });
            qp.p.push(
                uo(k) + 1,
                uo(k) + 1,
                2.0 * (p.w_steer_rate + p.w_steer_rate_change)
                    + if k + 1 < n { 2.0 * p.w_steer_rate_change } else { 0.0 },
            );
            if k == 0 {
                qp.q[uo(0)] -= 2.0 * p.w_jerk * self.u_prev[0];
                qp.q[uo(0) + 1] -= 2.0 * p.w_steer_rate_change * self.u_prev[1];
            } else {
                qp.p.push(uo(k - 1), uo(k), -2.0 * p.w_jerk);
                qp.p.push(uo(k - 1) + 1, uo(k) + 1, -2.0 * p.w_steer_rate_change);
            }
        }
        for k in 0..=n {
            for j in 0..SLACKS {
                let (l, q) = self.slack_weights(j);
                qp.p.push(so(k, j), so(k, j), 2.0 * q);
                qp.q[so(k, j)] += l;
            }
        }
        // --- equalities: initial state and linearised dynamics
        let mut row = 0;
        for i in 0..5 {
            qp.a.push(row, xo(0) + i, 1.0);
            qp.b.push(self.x0[i]);
            row += 1;
        }
        for k in 0..n {
            let (_, ak, bk): (State, StateJac, InputJac) = self.model.step_jac(&t.xs[k], &t.us[k], p.dt);
            // x_{k+1} = A x_k + B u_k + c, c = f(x_bar, u_bar) - A x_bar - B u_bar (f(x_bar, u_bar) = x_bar_{k+1}).
            let c = t.xs[k + 1] - ak * t.xs[k] - bk * t.us[k];
            for i in 0..5 {
                qp.a.push(row, xo(k + 1) + i, 1.0);
                for j in 0..5 {
                    qp.a.push(row, xo(k) + j, -ak[(i, j)]);
                }
                for j in 0..2 {
                    qp.a.push(row, uo(k) + j, -bk[(i, j)]);
                }
                qp.b.push(c[i]);
                row += 1;
            }
        }
        // --- inequalities (A z <= b)
        let mut le = |qp: &mut Qp, entries: &[(usize, f64)], rhs: f64| {
            for &(c, v) in entries {
                qp.a.push(row, c, v);
            }
            qp.b.push(rhs);
            row += 1;
        };
        for k in 0..n {
            let u = t.us[k];
            for (j, lo, hi, r) in
                [(0, veh.min_accel, veh.max_accel, da), (1, -veh.max_steer_rate, veh.max_steer_rate, dw)]
            {
                let (mut l, mut h) = (lo.max(u[j] - r), hi.min(u[j] + r));
                if l > h {
                    let m = u[j].clamp(lo, hi);
                    (l, h) = (m.min(l), m.max(h));
                }
                le(qp, &[(uo(k) + j, 1.0)], h);
                le(qp, &[(uo(k) + j, -1.0)], -l);
            }
        }
        for k in 0..=n {
            let (x, d) = (&t.xs[k], &t.steps[k]);
            le(qp, &[(xo(k) + V, 1.0), (so(k, 0), -1.0)], veh.max_speed);
            le(qp, &[(xo(k) + V, -1.0), (so(k, 0), -1.0)], -veh.min_speed);
            // Steering within its bound at the iterate's speed.
            let steer_max = self.steer_bound(x[V]);
            le(qp, &[(xo(k) + STEER, 1.0), (so(k, 1), -1.0)], steer_max);
            le(qp, &[(xo(k) + STEER, -1.0), (so(k, 1), -1.0)], steer_max);
            // e(xi) ~ e + g'(xi - xi_bar) within [e_lo, e_hi].
            let xi = Vector3::new(x[0], x[1], x[YAW]);
            let base = d.e - d.e_grad.dot(&xi);
            let g = d.e_grad;
            le(qp, &[(xo(k), g[0]), (xo(k) + 1, g[1]), (xo(k) + YAW, g[2]), (so(k, 2), -1.0)], d.e_hi - base);
            le(qp, &[(xo(k), -g[0]), (xo(k) + 1, -g[1]), (xo(k) + YAW, -g[2]), (so(k, 2), -1.0)], base - d.e_lo);
            // Risk budget on the agents' part: R_a + g'(xi - xi_bar) <= budget + slack.
            let ra = &d.risk.agents;
            let rg = ra.grad;
            le(
                qp,
                &[(xo(k), rg[0]), (xo(k) + 1, rg[1]), (xo(k) + YAW, rg[2]), (so(k, 3), -1.0)],
                p.risk_budget - ra.value + rg.dot(&xi),
            );
            // Keep-out: n'(c(xi) - c_agent) >= clearance - slack, c linearised in (x, y, yaw);
            // unused rows keep the layout with zero coefficients.
            for slot in 0..COLLISION_ROWS {
                match d.keep_out.get(slot) {
                    Some(ko) => {
                        let dc_dyaw = Vec2::new(-x[YAW].sin(), x[YAW].cos()) * ko.offset;
                        let g = Vector3::new(ko.normal.x, ko.normal.y, ko.normal.dot(&dc_dyaw));
                        let c = Vec2::new(x[0], x[1]) + heading(x[YAW]) * ko.offset;
                        let dist_bar = ko.normal.dot(&(c - ko.agent));
                        let rhs = -ko.clearance + dist_bar - g.dot(&xi);
                        le(qp, &[(xo(k), -g[0]), (xo(k) + 1, -g[1]), (xo(k) + YAW, -g[2]), (so(k, 4), -1.0)], rhs);
                    }
                    None => le(qp, &[(xo(k), 0.0), (xo(k) + 1, 0.0), (xo(k) + YAW, 0.0), (so(k, 4), 0.0)], 1.0),
                }
            }
            for j in 0..SLACKS {
                le(qp, &[(so(k, j), -1.0)], 0.0);
            }
            let viol = self.violations(x, d);
            for i in 0..5 {
                z_bar[xo(k) + i] = x[i];
            }
            for j in 0..SLACKS {
                z_bar[so(k, j)] = viol[j];
            }
        }
        for k in 0..n {
            z_bar[uo(k)] = t.us[k][0];
            z_bar[uo(k) + 1] = t.us[k][1];
        }
        z_bar
    }
}

fn plan_from(
    t: &Trajectory,
    status: PlanStatus,
    stats: (usize, usize, usize),
    started: Instant,
    notes: Vec<String>,
) -> Plan {
    Plan {
        status,
        iterations: stats.0,
        qp_solves: stats.1,
        qp_failures: stats.2,
        solve_ms: started.elapsed().as_secs_f64() * 1e3,
        cost: t.cost,
        states: t.xs.iter().map(|x| [x[0], x[1], x[2], x[3], x[4]]).collect(),
        inputs: t.us.iter().map(|u| [u[0], u[1]]).collect(),
        footprint_risk: t.steps.iter().map(|d| d.risk.total.value).collect(),
        peak_risk: t.steps.iter().map(|d| d.risk.total.peak).collect(),
        agent_risk: t.steps.iter().map(|d| d.risk.agents.value).collect(),
        agent_peak_risk: t.steps.iter().map(|d| d.risk.agents.peak).collect(),
        notes,
    }
}

/// Plans from `problem`, warm-started from `warm` inputs (else from a route follower).
pub fn plan(problem: &Problem<'_>, warm: Option<&[Input]>, solver: &mut QpSolver) -> Plan {
    let started = Instant::now();
    let p = problem.params;
    let n = problem.n();
    let mut notes = Vec::new();
    let veh = problem.vehicle;
    if problem.x0[V] > veh.max_speed {
        notes.push(format!(
            "start speed {:.2} m/s is above max_speed {:.2}: the limit is soft until it is met",
            problem.x0[V], veh.max_speed
        ));
    }
    if problem.x0[STEER].abs() > veh.max_steer {
        notes.push(format!(
            "start steering {:.3} rad is beyond max_steer {:.3}: the limit is soft until it is met",
            problem.x0[STEER], veh.max_steer
        ));
    }
    // A warm start that breaks no budget and touches no agent is kept as it is; otherwise the
    // route follower and the yielding guess compete with it.
    let warm_traj = warm.filter(|u| u.len() == n).map(|u| {
        let clamped = u.iter().map(|u| {
            Input::new(u[0].clamp(veh.min_accel, veh.max_accel), u[1].clamp(-veh.max_steer_rate, veh.max_steer_rate))
        });
        problem.evaluate(clamped.collect())
    });
    let clean = |t: &Trajectory| t.steps.iter().all(|d| d.intrusion <= 0.0 && d.risk.agents.value <= p.risk_budget);
    let max_iterations =
        if warm_traj.is_some() { p.max_iterations_warm.min(p.max_iterations) } else { p.max_iterations };
    let mut best = match warm_traj {
        Some(t) if clean(&t) => t,
        other => {
            let mut candidates = problem.initial_guesses();
            candidates.extend(other);
            // The cheapest start; ties keep the earlier candidate.
            candidates
                .into_iter()
                .reduce(|a, b| if b.cost.total < a.cost.total { b } else { a })
                .expect("at least one initial guess")
        }
    };
    let (mut da, mut dw) = (p.trust_accel, p.trust_steer_rate);
    let (mut iterations, mut solves, mut failures) = (0, 0, 0);
    let mut qp = Qp::default();
    let mut status = PlanStatus::MaxIterations;
    while iterations < max_iterations {
        if p.time_budget_ms > 0.0 && started.elapsed().as_secs_f64() * 1e3 > p.time_budget_ms {
            status = PlanStatus::TimeBudget;
            break;
        }
        iterations += 1;
        let z_bar = problem.build_qp(&best, da, dw, &mut qp);
        solves += 1;
        let z = match solver.solve(&qp) {
            Ok(z) => z,
            Err(e) => {
                failures += 1;
                notes.push(format!("QP {solves} failed ({}); trust region halved", e.0));
                da *= 0.5;
                dw *= 0.5;
                if failures >= p.max_failures {
                    notes.push(format!("{failures} QP failures: braking along the route"));
                    let brake = problem.evaluate(problem.follow_route(SpeedTarget::Brake));
                    return plan_from(&brake, PlanStatus::Fallback, (iterations, solves, failures), started, notes);
                }
                continue;
            }
        };
        let predicted = qp.objective(&z_bar) - qp.objective(&z);
        let uo = 5 * (n + 1);
        let us: Vec<Input> = (0..n).map(|k| Input::new(z[uo + 2 * k], z[uo + 2 * k + 1])).collect();
        let cand = problem.evaluate(us);
        let actual = best.cost.total - cand.cost.total;
        if predicted <= 1e-9 * (1.0 + best.cost.total.abs()) {
            status = PlanStatus::Converged;
            if actual > 0.0 {
                best = cand;
            }
            break;
        }
        let ratio = actual / predicted;
        if ratio > 0.1 {
            let rel = actual / best.cost.total.abs().max(1e-9);
            best = cand;
            if ratio > 0.75 {
                da = (da * 2.0).min(4.0 * p.trust_accel);
                dw = (dw * 2.0).min(4.0 * p.trust_steer_rate);
            }
            if rel < p.tolerance {
                status = PlanStatus::Converged;
                break;
            }
        } else {
            da *= 0.5;
            dw *= 0.5;
            if da < 1e-4 * p.trust_accel {
                status = PlanStatus::Converged;
                break;
            }
        }
    }
    plan_from(&best, status, (iterations, solves, failures), started, notes)
}

/// Rear-axle state of an ego whose footprint centre is at `(x, y)`.
pub fn rear_axle_state(x: f64, y: f64, yaw: f64, v: f64, steer: f64, center_offset: f64) -> State {
    let c = Vec2::new(x, y) - heading(yaw) * center_offset;
    State::new(c.x, c.y, yaw, v, steer)
}

/// The steering angle at which the lateral acceleration `v^2 tan(steer) / L` reaches `a_lat`.
pub fn lateral_steer_limit(a_lat: f64, wheelbase: f64, v: f64) -> f64 {
    (a_lat * wheelbase / (v * v).max(1e-6)).atan()
}
