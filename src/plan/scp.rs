//! Sequential convex programming. Each iteration linearises the dynamics around the current
//! trajectory, adds every cost term's convex model (see [`super::terms`]), boxes the inputs by
//! their limits and the trust region, and solves one sparse QP. The candidate inputs are rolled
//! out through the nonlinear model, so every iterate is dynamically exact; the trust region
//! judges the candidate by its actual over predicted cost decrease. Speed, steering, the drivable
//! corridor, the risk budget and the keep-out clearance are soft constraints with penalised slack,
//! so the QP is feasible from any start. A failed QP shrinks the trust region; after
//! `max_failures` the plan falls back to braking along the route.

use std::time::Instant;

use serde::Serialize;

use super::footprint::Curvature;
use super::guess::SpeedTarget;
use super::layout::Layout;
use super::model::{vehicle_state, StateJac, INPUT_JAC_PATTERN, STATE_JAC_PATTERN};
use super::model::{Input, V};
use super::problem::Problem;
use super::qp::{DecreaseStop, Qp, QpBackend, Stop};
use super::terms::{rows, slacks, CostBreakdown, Term};
use super::trajectory::Trajectory;
use super::trust::{TrustRegion, Verdict};
use crate::scene::VehicleState;

/// Steps are extended along the QP direction up to this multiple, while the model is pessimistic.
const MAX_EXTENSION: f64 = 4.0;
/// Rejected steps are backtracked down to this fraction before the trust region shrinks.
const MIN_BACKTRACK: f64 = 0.2;
/// A second-order correction is tried when some violated row's linearisation misses by more
/// than this (rows are in metres, rad, m/s or risk units).
const SOC_MIN_MISS: f64 = 1e-6;

/// How a plan ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlanStatus {
    /// First-order optimality: within a trust region at least as large as the initial one, the
    /// convex model predicts a decrease below `tolerance` times the cost (at least 1).
    Converged,
    /// The trust region collapsed: the model predicts decrease where the cost does not fall (a
    /// step or kink of the cost); the best iterate is returned.
    Stalled,
    /// The iteration budget ran out (the best iterate is returned).
    MaxIterations,
    /// The time budget ran out (the best iterate is returned).
    TimeBudget,
    /// Repeated QP failures: a braking plan along the route.
    Fallback,
    /// The plan touched a predicted agent within the safety horizon and was replaced by a checked
    /// alternative (see [`super::safety`]).
    SafetyFilter,
}

/// A plan: the trajectory and how it was found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Plan {
    pub status: PlanStatus,
    pub iterations: usize,
    pub qp_solves: usize,
    pub qp_failures: usize,
    /// Interior-point iterations over all QP solves.
    pub ipm_iterations: u32,
    /// Wall-clock time of the whole plan and of its QP solves [ms]; not serialised (outputs are
    /// deterministic; the command line writes timings to their own file).
    #[serde(skip)]
    pub solve_ms: f64,
    #[serde(skip)]
    pub qp_ms: f64,
    pub cost: CostBreakdown,
    /// States, N + 1 of them.
    pub states: Vec<VehicleState>,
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
    /// The plan of a trajectory.
    pub fn of(t: &Trajectory, status: PlanStatus, stats: (usize, usize, usize), notes: Vec<String>) -> Plan {
        Plan {
            status,
            iterations: stats.0,
            qp_solves: stats.1,
            qp_failures: stats.2,
            ipm_iterations: 0,
            solve_ms: 0.0,
            qp_ms: 0.0,
            cost: t.cost,
            states: t.xs.iter().map(vehicle_state).collect(),
            inputs: t.us.iter().map(|u| [u[0], u[1]]).collect(),
            footprint_risk: t.steps.iter().map(|d| d.risk.total.value).collect(),
            peak_risk: t.steps.iter().map(|d| d.risk.total.peak).collect(),
            agent_risk: t.steps.iter().map(|d| d.risk.agents.value).collect(),
            agent_peak_risk: t.steps.iter().map(|d| d.risk.agents.peak).collect(),
            notes,
        }
    }

    /// The inputs as model inputs.
    pub fn model_inputs(&self) -> Vec<Input> {
        self.inputs.iter().map(|u| Input::new(u[0], u[1])).collect()
    }
}

/// Builds the QP around `t` within the trust region, with the footprint risk's `curvature`
/// model; returns the point that represents `t` in its variables (states, inputs, and slacks at
/// the violations).
pub fn build_qp(problem: &Problem, t: &Trajectory, trust: &TrustRegion, curvature: Curvature, qp: &mut Qp) -> Vec<f64> {
    let (p, veh) = (problem.params, &problem.vehicle);
    let n = problem.n();
    let layout = Layout::new(n);
    qp.reset(&layout);
    // Equalities: the initial state and the linearised dynamics
    // x_{k+1} = A x_k + B u_k + c, c = f(x_bar, u_bar) - A x_bar - B u_bar.
    for i in 0..5 {
        qp.row(&[(layout.x(0, i), 1.0)], problem.x0[i]);
    }
    for k in 0..n {
        let (_, ak, bk): (_, StateJac, _) = problem.model.step_jac(&t.xs[k], &t.us[k], p.dt);
        let c = t.xs[k + 1] - ak * t.xs[k] - bk * t.us[k];
        for i in 0..5 {
            // Only the Jacobians' structural nonzeros enter the pattern (a sparser KKT system).
            let mut e = [(0, 0.0); 8];
            e[0] = (layout.x(k + 1, i), 1.0);
            let mut len = 1;
            for j in (0..5).filter(|&j| STATE_JAC_PATTERN[i][j]) {
                e[len] = (layout.x(k, j), -ak[(i, j)]);
                len += 1;
            }
            for j in (0..2).filter(|&j| INPUT_JAC_PATTERN[i][j]) {
                e[len] = (layout.u(k, j), -bk[(i, j)]);
                len += 1;
            }
            qp.row(&e[..len], c[i]);
        }
    }
    // Inequalities: inputs within their limits and the trust region, then the terms' rows.
    for (k, u) in t.us.iter().enumerate() {
        for (j, lo, hi, r) in [
            (0, problem.planned_min_accel(), veh.max_accel, trust.accel),
            (1, -veh.max_steer_rate, veh.max_steer_rate, trust.steer_rate),
        ] {
            let (mut l, mut h) = (lo.max(u[j] - r), hi.min(u[j] + r));
            if l > h {
                let m = u[j].clamp(lo, hi);
                (l, h) = (m.min(l), m.max(h));
            }
            qp.row(&[(layout.u(k, j), 1.0)], h);
            qp.row(&[(layout.u(k, j), -1.0)], -l);
        }
    }
    for term in Term::ALL {
        term.model(problem, &t.xs, &t.us, &t.steps, &layout, curvature, qp);
    }
    layout.point(&t.xs, &t.us, &slacks(problem, &t.xs, &t.steps))
}

/// Where the SCP starts: a warm start that breaks no budget and touches no agent is kept as it
/// is; otherwise the route follower and the yielding guess compete with it, and the cheapest
/// wins (ties keep the earlier candidate). The warm start brakes no harder than the optimiser
/// may (a plan of the safety filter braking harder is the filter's to choose again).
pub fn start(problem: &Problem<'_>, warm: Option<&[Input]>) -> Trajectory {
    let floor = problem.planned_min_accel();
    let warm_traj = warm.map(|u| problem.evaluate(u.iter().map(|u| Input::new(u[0].max(floor), u[1])).collect()));
    match warm_traj {
        Some(t) if problem.is_clean(&t) && t.xs[0][V] < STANDING_SPEED => {
            // A standing ego's clean warm start can put its start off step after step (each
            // shifted plan accelerates later, and one SCP step does not undo that): a cheaper
            // clean guess replaces it.
            let guesses = problem.initial_guesses(t.cost.total, false).into_iter().filter(|g| problem.is_clean(g));
            guesses.fold(t, |a, b| if b.cost.total < a.cost.total { b } else { a })
        }
        Some(t) if problem.is_clean(&t) => t,
        other => {
            let bound = other.as_ref().map_or(f64::INFINITY, |t| t.cost.total);
            let mut candidates = problem.initial_guesses(bound, false);
            candidates.extend(other);
            let mut it = candidates.into_iter();
            let first = it.next().unwrap_or_else(|| problem.evaluate(vec![Input::zeros(); problem.n()]));
            it.fold(first, |a, b| if b.cost.total < a.cost.total { b } else { a })
        }
    }
}

/// An ego slower than this [m/s] at the planning instant stands (see [`start`]).
const STANDING_SPEED: f64 = 0.1;

/// Plans from `problem`, warm-started from `warm` inputs (else from the initial guesses: from
/// each of the [`crate::config::PlanParams::cold_starts`] cheapest, keeping the cheapest plan;
/// a single cold start that stalls also descends from the next
/// [`crate::config::PlanParams::stall_restarts`]).
pub fn optimise(problem: &Problem<'_>, warm: Option<&[Input]>, backend: &mut dyn QpBackend) -> Plan {
    let started = Instant::now();
    let warm = warm.filter(|u| u.len() == problem.n());
    let starts = problem.params.cold_starts;
    let restarts = problem.params.stall_restarts;
    let single = if warm.is_some() || starts <= 1 {
        let plan = descend(problem, start(problem, warm), warm.is_some(), backend, started);
        if warm.is_some() || restarts == 0 || plan.status != PlanStatus::Stalled {
            return plan;
        }
        Some(plan)
    } else {
        None
    };
    let mut guesses = problem.initial_guesses(f64::INFINITY, true);
    // Cheapest first; ties keep the guesses' order.
    guesses.sort_by(|a, b| a.cost.total.total_cmp(&b.cost.total));
    let mut best: Option<Plan> = None;
    let (mut iterations, mut solves, mut failures, mut ipm, mut qp_ms) = (0, 0, 0, 0, 0.0);
    // A single cold start that stalled (at a step of the cost or in a collapsed trust region)
    // came from the cheapest guess: the next `stall_restarts` guesses are descended from too.
    let (skip, count) = if single.is_some() { (1, restarts) } else { (0, starts) };
    let more = guesses.into_iter().skip(skip).take(count).map(|g| descend(problem, g, false, backend, started));
    for plan in single.into_iter().chain(more) {
        (iterations, solves, failures) =
            (iterations + plan.iterations, solves + plan.qp_solves, failures + plan.qp_failures);
        (ipm, qp_ms) = (ipm + plan.ipm_iterations, qp_ms + plan.qp_ms);
        if best.as_ref().is_none_or(|b| plan.cost.total < b.cost.total) {
            best = Some(plan);
        }
    }
    let mut plan = best.expect("a cold plan has at least one initial guess");
    (plan.iterations, plan.qp_solves, plan.qp_failures) = (iterations, solves, failures);
    (plan.ipm_iterations, plan.qp_ms) = (ipm, qp_ms);
    plan.solve_ms = started.elapsed().as_secs_f64() * 1e3;
    plan
}

/// The SCP from trajectory `best` (a warm start where `is_warm`); `started` is when the plan
/// began (for its time budget and wall clock).
fn descend(
    problem: &Problem<'_>,
    mut best: Trajectory,
    is_warm: bool,
    backend: &mut dyn QpBackend,
    started: Instant,
) -> Plan {
    let p = problem.params;
    let n = problem.n();
    let mut notes = problem.start_notes();
    let max_iterations = if is_warm { p.max_iterations_warm.min(p.max_iterations) } else { p.max_iterations };
    // A cold plan iterates to convergence, where a model of the field's curvature pays; a warm
    // cycle steps once from the previous optimum and takes the free Gauss-Newton model.
    let curvature = if is_warm { Curvature::GaussNewton } else { Curvature::Analytic };
    let gap = if is_warm { p.qp_gap_warm } else { p.qp_gap };
    let mut trust = TrustRegion::new(p);
    let mut widened = false;
    // Whether any step was taken (the plan is no longer at its start).
    let mut moved = false;
    let (mut iterations, mut solves, mut failures) = (0, 0, 0);
    let mut qp = Qp::default();
    let mut status = PlanStatus::MaxIterations;
    let layout = Layout::new(n);
    let (mut ipm, mut qp_ms) = (0u32, 0.0);
    let finish = |t: &Trajectory, status, stats, notes, ipm, qp_ms| {
        let mut plan = Plan::of(t, status, stats, notes);
        plan.solve_ms = started.elapsed().as_secs_f64() * 1e3;
        (plan.ipm_iterations, plan.qp_ms) = (ipm, qp_ms);
        plan
    };
    while iterations < max_iterations {
        if p.time_budget_ms > 0.0 && started.elapsed().as_secs_f64() * 1e3 > p.time_budget_ms {
            status = PlanStatus::TimeBudget;
            break;
        }
        iterations += 1;
        let z_bar = build_qp(problem, &best, &trust, curvature, &mut qp);
        solves += 1;
        let clock = Instant::now();
        // The QP starts feasible at z_bar, so its gap can be measured against the decrease.
        let decrease = (is_warm && p.qp_gap_of_decrease > 0.0)
            .then(|| DecreaseStop { start: qp.objective(&z_bar), fraction: p.qp_gap_of_decrease });
        let solved = backend.solve(&qp, Stop { gap, decrease });
        qp_ms += clock.elapsed().as_secs_f64() * 1e3;
        let z = match solved {
            Ok(s) => {
                ipm += s.iterations;
                s.z
            }
            Err(e) => {
                failures += 1;
                notes.push(format!("QP {solves} failed ({e}); trust region shrunk"));
                trust.contract();
                if failures >= p.max_failures {
                    notes.push(format!("{failures} QP failures: braking along the route"));
                    let brake = problem.evaluate(problem.follow_route(SpeedTarget::Brake));
                    return finish(&brake, PlanStatus::Fallback, (iterations, solves, failures), notes, ipm, qp_ms);
                }
                continue;
            }
        };
        // The step direction in the QP's variables; `alpha` scales it (1 = the QP's solution).
        let at = |alpha: f64| -> Vec<f64> { z_bar.iter().zip(&z).map(|(a, b)| a + alpha * (b - a)).collect() };
        let model_bar = qp.objective(&z_bar);
        let predicted = |alpha: f64| model_bar - qp.objective(&at(alpha));
        let full = predicted(1.0);
        let tolerance = if is_warm { p.tolerance_warm } else { p.tolerance };
        if full <= tolerance * best.cost.total.abs().max(1.0) {
            // No first-order decrease within the trust region. Within one at least as large as
            // the initial region this is stationarity; a smaller region is widened once to look
            // again (it shrank on rejected steps).
            if trust.at_least_initial() || widened {
                status = if trust.at_least_initial() { PlanStatus::Converged } else { PlanStatus::Stalled };
                break;
            }
            trust.reset();
            widened = true;
            continue;
        }
        let mut cand = problem.evaluate(layout.inputs(&z));
        let mut ratio = (best.cost.total - cand.cost.total) / full;
        let mut corrected = false;
        // The ratio the step would have if the soft constraints' penalties had not risen.
        let penalty_rise = (cand.cost.slack - best.cost.slack).max(0.0);
        let ratio_without_rise = (best.cost.total - cand.cost.total + penalty_rise) / full;
        if (ratio.is_nan() || ratio <= p.trust_accept) && ratio_without_rise > p.trust_accept {
            // Refused only for a soft constraint: a curved constraint that the step runs along
            // (the Maratos effect of an exact penalty). The same QP with the rows shifted by what
            // their linearisation missed at the candidate steps back onto the constraint.
            if let Some(b) = second_order_rhs(problem, &layout, &qp, &z, &cand) {
                let shifted = Qp { b, ..qp.clone() };
                solves += 1;
                let clock = Instant::now();
                // Shifted rows need not hold at z_bar: the gap alone.
                let solved = backend.solve(&shifted, Stop::gap(gap));
                qp_ms += clock.elapsed().as_secs_f64() * 1e3;
                match solved {
                    Ok(s) => {
                        ipm += s.iterations;
                        let c = problem.evaluate(layout.inputs(&s.z));
                        let r = (best.cost.total - c.cost.total) / full;
                        if r > p.trust_accept {
                            (cand, ratio, corrected) = (c, r, true);
                        }
                    }
                    // The uncorrected step is judged as it is.
                    Err(e) => {
                        failures += 1;
                        notes.push(format!("QP {solves} (second-order correction) failed ({e})"));
                    }
                }
            }
        }
        let used = used_fraction(&best.us, &cand.us, &trust);
        match trust.judge(ratio, used) {
            Verdict::Accept | Verdict::AcceptAndGrow => {
                // The model was pessimistic: the cost may fall further along the same direction.
                let mut taken = cand;
                let mut alpha = 1.0;
                let mut last_ratio = ratio;
                // Warm-started cycles (the closed loop) take the model's step as it is, and a
                // corrected step has left the QP's direction.
                while !is_warm && !corrected && last_ratio > p.trust_expand && alpha < MAX_EXTENSION {
                    alpha *= 2.0;
                    let c = match problem.evaluate_within(layout.inputs(&at(alpha)), taken.cost.total) {
                        Some(c) if c.cost.total < taken.cost.total => c,
                        _ => break,
                    };
                    last_ratio =
                        (taken.cost.total - c.cost.total) / (predicted(alpha) - predicted(alpha / 2.0)).max(1e-12);
                    taken = c;
                }
                best = taken;
                widened = false;
                moved = true;
            }
            Verdict::Reject => {
                // Backtrack along the direction before trying a smaller region.
                let rise = cand.cost.total - best.cost.total;
                let mut alpha = 1.0;
                let mut shortest_rise = rise;
                let mut taken = false;
                while alpha > MIN_BACKTRACK {
                    alpha *= 0.5;
                    let c = problem.evaluate(layout.inputs(&at(alpha)));
                    if (best.cost.total - c.cost.total) / predicted(alpha).max(1e-300) > p.trust_accept {
                        best = c;
                        widened = false;
                        taken = true;
                        moved = true;
                        break;
                    }
                    shortest_rise = c.cost.total - best.cost.total;
                }
                // The cost rises about as much for the shortest step as for the full one, or,
                // once the SCP has moved, the shortest step loses more than the model promised
                // for the whole step: a step of the cost lies right at the iterate (the off-road
                // indicator, a lane term's edge), which no smaller region gets past for a gain
                // worth the iterations.
                let at_step = shortest_rise > 0.5 * rise || (moved && shortest_rise > full);
                if !taken && rise > 0.0 && at_step {
                    status = PlanStatus::Stalled;
                    notes.push(format!(
                        "stalled at a step of the cost (a rise of {shortest_rise:.3} for any step length)"
                    ));
                    break;
                }
                if trust.collapsed() {
                    status = PlanStatus::Stalled;
                    break;
                }
            }
        }
    }
    finish(&best, status, (iterations, solves, failures), notes, ipm, qp_ms)
}

/// The right-hand sides of `qp` for a second-order correction at the candidate `cand` (the
/// rollout of the solution `z`): each soft row is shifted by the difference between its value
/// at the candidate and its linearisation at `z`, so that a re-solve lands where the constraint
/// really is. `None` when no violated row misses by more than [`SOC_MIN_MISS`].
pub fn second_order_rhs(problem: &Problem, layout: &Layout, qp: &Qp, z: &[f64], cand: &Trajectory) -> Option<Vec<f64>> {
    let mut b = qp.b.clone();
    let mut shifted = false;
    for r in &qp.soft {
        let actual = rows(problem, r.kind, &cand.xs[r.k], &cand.steps[r.k])[r.slot].value;
        let miss = actual - r.linear_value(layout, z, &qp.b);
        // Only rows the candidate violates matter to the penalty; a row the candidate keeps
        // clear of stays as linearised.
        if actual > 0.0 && miss > 0.0 {
            b[r.row] -= miss;
            shifted |= miss > SOC_MIN_MISS;
        }
    }
    shifted.then_some(b)
}

/// How much of the trust region the step from inputs `from` to `to` used: its largest change
/// of either input over that input's radius.
fn used_fraction(from: &[Input], to: &[Input], trust: &TrustRegion) -> f64 {
    from.iter()
        .zip(to)
        .map(|(a, b)| ((b[0] - a[0]).abs() / trust.accel).max((b[1] - a[1]).abs() / trust.steer_rate))
        .fold(0.0, f64::max)
}
