//! The risk-aware MPC on the shipped scenarios: it avoids the risky agent, stays on the drivable
//! area and within its bounds; it plans from starts beyond the limits; every cost term's QP model
//! matches finite differences of the term; solver failures shrink the trust region and finally
//! fall back to braking.

use nalgebra::Vector3;
use planner::config::Config;
use planner::geometry::v2;
use planner::plan::footprint::Curvature;
use planner::plan::layout::{Layout, SlackKind};
use planner::plan::model::{to_state, Input, State};
use planner::plan::qp::{Qp, QpBackend, QpError, QpSolution, Stop};
use planner::plan::scp::build_qp;
use planner::plan::terms::{slacks, Term};
use planner::plan::trust::TrustRegion;
use planner::plan::{Plan, PlanStatus, SpeedTarget};
use planner::scene::{AgentState, Track};

use crate::common::{Planning, Rng};

/// The peak, over the plan's states, of agent `id`'s own field over the footprint, each step
/// against the field that many seconds ahead (as the planner sees it).
fn agent_peak(s: &Planning, id: &str, plan: &Plan) -> f64 {
    let a = s.perception.field.agents.iter().find(|a| a.id == id).expect("agent has a field");
    let dt = s.cfg.plan.dt;
    plan.states
        .iter()
        .enumerate()
        .map(|(k, x)| {
            s.planner
                .footprint()
                .samples
                .iter()
                .map(|b| a.value_at(x.pose.world_from_ego(*b), Some(k as f64 * dt)))
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

fn check_bounds_and_road(s: &Planning, plan: &Plan) {
    let v = s.planner.vehicle();
    for u in &plan.inputs {
        assert!(u[0] >= v.min_accel - 1e-5 && u[0] <= v.max_accel + 1e-5, "acceleration {}", u[0]);
        assert!(u[1].abs() <= v.max_steer_rate + 1e-5, "steering rate {}", u[1]);
    }
    for x in &plan.states {
        assert!(x.v >= v.min_speed - 1e-3 && x.v <= v.max_speed + 1e-3, "speed {}", x.v);
        assert!(x.steer.abs() <= v.max_steer + 1e-3, "steering {}", x.steer);
        for c in x.pose.corners(&s.scenario.ego.body) {
            assert!(s.scenario.map.is_drivable(c), "{}: corner {c:?} off the drivable area", s.scenario.name);
        }
    }
}

#[test]
fn plans_avoid_the_risky_agent_and_respect_road_and_bounds() {
    for (name, risky) in [
        ("cut_in", "cutter"),
        ("right_turn", "turner"),
        ("intersection_left_turn", "oncoming"),
        ("pedestrian_crosswalk", "pedestrian"),
    ] {
        let mut s = Planning::new(name, Config::default());
        let p = s.plan();
        assert_ne!(p.status, PlanStatus::Fallback, "{name}: {:?}", p.notes);
        assert_eq!(p.states.len(), 51);
        assert_eq!(p.inputs.len(), 50);
        let follow = s.planner.problem(&s.snapshot()).follow_route(SpeedTarget::Desired);
        let baseline = s.planner.score(&s.snapshot(), &follow).plan;
        let (planned, followed) = (agent_peak(&s, risky, &p), agent_peak(&s, risky, &baseline));
        assert!(planned < followed, "{name}: peak risk from {risky} {planned:.1} vs route follower {followed:.1}");
        check_bounds_and_road(&s, &p);
        let c = &p.cost;
        assert!(
            (c.total - (c.risk + c.effort + c.smoothness + c.tracking + c.terminal + c.slack)).abs()
                < 1e-9 * c.total.abs().max(1.0)
        );
        // The score of the plan's own inputs is the plan's cost.
        let again = s.planner.score(&s.snapshot(), &p.model_inputs());
        assert!((again.plan.cost.total - c.total).abs() <= 1e-9 * c.total.abs().max(1.0), "{name}");
    }
}

/// The shifted route followers (initial guesses that swerve) join the reference shifted by
/// their offset, to either side, and stay there.
#[test]
fn shifted_route_followers_drive_beside_the_route() {
    let s = Planning::new("multi_lane", Config::default());
    let snap = s.snapshot();
    let p = s.planner.problem(&snap);
    for d in planner::plan::guess::LATERAL_OFFSETS {
        let t = p.evaluate(p.follow_offset_route(SpeedTarget::Desired, d));
        let late: Vec<f64> = t.steps[30..].iter().map(|x| x.e).collect();
        for e in &late {
            assert!((e - d).abs() < 0.3, "offset {d}: lateral offset {e:.2} after 3 s");
        }
        assert!(t.steps[0].e.abs() < 0.3, "offset {d}: starts on the route ({:.2})", t.steps[0].e);
    }
}

/// A bounded rollout has exactly the cost of the full one when it finishes, and stops when its
/// cost exceeds the bound; the initial guesses it leaves out all cost more than the cheapest
/// guess kept.
#[test]
fn bounded_rollouts_leave_out_only_costlier_guesses() {
    let (mut stopped, mut sideways_seen) = (0, false);
    for name in ["cut_in", "multi_lane", "intersection_left_turn", "pedestrian_crosswalk"] {
        let s = Planning::new(name, Config::default());
        let snap = s.snapshot();
        let p = s.planner.problem(&snap);
        let go = p.evaluate(p.follow_route(SpeedTarget::Desired));
        // The sideways guesses join only where following the route meets an agent.
        let meets = p.first_conflict(&go).is_some();
        sideways_seen |= meets;
        let sideways: &[f64] = if meets { &planner::plan::guess::LATERAL_OFFSETS } else { &[] };
        let mut all: Vec<Vec<Input>> = planner::plan::guess::SLOWER
            .iter()
            .map(|&f| p.follow_route(SpeedTarget::Fraction(f)))
            .chain(sideways.iter().map(|&d| p.follow_offset_route(SpeedTarget::Desired, d)))
            .collect();
        all.push(go.us.clone());
        let fulls: Vec<_> = all.iter().map(|us| p.evaluate(us.clone())).collect();
        for (us, full) in all.iter().zip(&fulls) {
            let c = full.cost.total;
            let within = p.evaluate_within(us.clone(), c).expect("a bound at the cost itself is met");
            assert_eq!(within.cost, full.cost, "{name}");
            assert_eq!(within.xs, full.xs, "{name}");
            assert!(p.evaluate_within(us.clone(), 0.999 * c - 1e-6).is_none(), "{name}: cost {c} above the bound");
        }
        // A state's data split into the part without the field (checked first) and the field's
        // is the whole.
        for (k, x) in go.xs.iter().enumerate() {
            let mut d = p.step_data_without_field(k, x);
            p.add_field(k, x, &mut d);
            assert_eq!(d, go.steps[k], "{name}: state {k}");
        }
        let kept = p.initial_guesses(f64::INFINITY, false);
        let cheapest = kept.iter().map(|t| t.cost.total).fold(f64::INFINITY, f64::min);
        for t in &fulls {
            match kept.iter().find(|k| k.us == t.us) {
                Some(k) => assert_eq!(k.cost, t.cost, "{name}"),
                None => {
                    assert!(t.cost.total > cheapest, "{name}: a guess left out costs {} <= {cheapest}", t.cost.total);
                    stopped += 1;
                }
            }
        }
    }
    assert!(stopped > 0, "no guess was left out");
    assert!(sideways_seen, "no scenario meets an agent on the route");
}

#[test]
fn the_plan_leaves_the_crosswalk_to_the_pedestrian() {
    let mut s = Planning::new("pedestrian_crosswalk", Config::default());
    let p = s.plan();
    // The footprint front stays short of the crosswalk (x = 38 m) while the pedestrian is in the
    // ego lane (y from -3.5 to 0, reached at about 0.7 s and left at about 3.2 s); it does not
    // speed up to get ahead of the walker.
    let body = s.scenario.ego.body;
    let front =
        p.states[..=32].iter().map(|x| x.pose.centre(&body).x + body.length / 2.0).fold(f64::NEG_INFINITY, f64::max);
    assert!(front < 38.0, "front reaches {front}");
    let fastest = p.states[..=32].iter().map(|x| x.v).fold(0.0, f64::max);
    assert!(fastest <= s.scenario.ego.start.v + 0.1, "speeds up to {fastest} before the crosswalk");
}

#[test]
fn starts_beyond_the_limits_still_plan() {
    let mut sc = crate::common::scenario("cut_in");
    sc.ego.start.v = 25.0; // above max_speed 20 (set below)
    sc.ego.start.steer = 0.8; // beyond max_steer 0.6
    let mut cfg = Config::default();
    cfg.vehicle.max_speed = 20.0;
    let mut s = Planning::of(sc, cfg);
    let p = s.plan();
    assert_ne!(p.status, PlanStatus::Fallback, "{:?}", p.notes);
    assert!(p.notes.iter().any(|n| n.contains("above max_speed")), "{:?}", p.notes);
    assert!(p.notes.iter().any(|n| n.contains("beyond max_steer")), "{:?}", p.notes);
    // The limits are recovered: steering back within its bound within 1 s and staying there,
    // speed below the cap by the end.
    assert!(p.states[10..].iter().all(|x| x.steer.abs() <= 0.6 + 1e-3));
    assert!(p.states[50].v <= 20.0 + 1e-3, "{}", p.states[50].v);
    assert!(p.inputs.iter().all(|u| u[0] >= -6.0 - 1e-5 && u[1].abs() <= 0.6 + 1e-5), "{:?}", p.inputs);
}

#[test]
fn a_start_above_the_speed_limit_brakes_comfortably() {
    // On the empty cut-in road at 25 m/s (max_speed 20, desired 13): the speed limit and the
    // desired speed are approached at `comfort_decel` (3 m/s^2), not at the braking limit (6).
    let mut sc = crate::common::scenario("cut_in");
    sc.agents.clear();
    sc.ego.start.v = 25.0;
    let mut cfg = Config::default();
    cfg.vehicle.max_speed = 20.0;
    let mut s = Planning::of(sc, cfg.clone());
    let p = s.plan();
    let gentle = -(cfg.vehicle.comfort_decel + 0.5);
    assert!(p.inputs.iter().all(|u| u[0] >= gentle), "{:?}", p.inputs.iter().map(|u| u[0]).collect::<Vec<_>>());
    assert!(p.states[50].v <= cfg.vehicle.max_speed + 1e-3, "{}", p.states[50].v);
    assert!(p.states[50].v < 14.5, "down to about the desired 13 m/s: {}", p.states[50].v);
}

/// A backend that fails at the solves `fail` lists (1-based) and otherwise asks clarabel.
struct Failing {
    fail: Vec<usize>,
    calls: usize,
    inner: planner::plan::clarabel::Clarabel,
}

impl QpBackend for Failing {
    fn solve(&mut self, qp: &Qp, stop: Stop) -> Result<QpSolution, QpError> {
        self.calls += 1;
        if self.fail.contains(&self.calls) {
            return Err(QpError::Status("InjectedFailure".into()));
        }
        self.inner.solve(qp, stop)
    }
}

fn failing(fail: Vec<usize>) -> Box<Failing> {
    Box::new(Failing { fail, calls: 0, inner: planner::plan::clarabel::Clarabel::new(100) })
}

/// A braking plan: never accelerating, speed falling to a stop.
fn assert_braking(p: &Plan) {
    assert!(p.inputs.iter().all(|u| u[0] <= 1e-12));
    assert!(p.states.windows(2).all(|w| w[1].v <= w[0].v + 1e-12));
    assert!(p.states[50].v < 1e-6);
}

#[test]
fn solver_failures_shrink_the_trust_region_then_fall_back_to_braking() {
    let cfg = Config::default();
    // Every solve fails: after max_failures the plan brakes along the route, and says so.
    let mut s = Planning::new("cut_in", cfg.clone());
    s.planner =
        planner::plan::Planner::new(&s.scenario.ego, &s.scenario.map, &cfg).with_backend(failing((1..100).collect()));
    let p = s.plan();
    assert_eq!(p.status, PlanStatus::Fallback);
    assert_eq!(p.qp_failures, cfg.plan.max_failures);
    assert_eq!(p.notes.iter().filter(|n| n.contains("InjectedFailure")).count(), cfg.plan.max_failures);
    assert!(p.notes.last().unwrap().contains("braking along the route"));
    assert_braking(&p);
    // A failure injected at each single SCP iteration in turn: the plan goes on (no fallback)
    // and reports the failure.
    for k in 1..=cfg.plan.max_iterations {
        let mut s = Planning::new("cut_in", cfg.clone());
        s.planner = planner::plan::Planner::new(&s.scenario.ego, &s.scenario.map, &cfg).with_backend(failing(vec![k]));
        let p = s.plan();
        if p.qp_solves >= k {
            assert_eq!(p.qp_failures, 1, "failure at solve {k}");
            assert!(p.notes.iter().any(|n| n.contains("InjectedFailure")), "{:?}", p.notes);
        }
        assert_ne!(p.status, PlanStatus::Fallback);
    }
    // And failures from some iteration on: fallback once max_failures are reached.
    for first in 1..=3 {
        let mut s = Planning::new("cut_in", cfg.clone());
        s.planner = planner::plan::Planner::new(&s.scenario.ego, &s.scenario.map, &cfg)
            .with_backend(failing((first..100).collect()));
        let p = s.plan();
        if p.qp_solves >= first + cfg.plan.max_failures - 1 {
            assert_eq!(p.status, PlanStatus::Fallback, "failures from solve {first}");
            assert_braking(&p);
        }
    }
}

#[test]
fn warm_starts_are_deterministic() {
    let mut s = Planning::new("intersection_left_turn", Config::default());
    let first = s.plan();
    let u0 = Input::new(first.inputs[0][0], first.inputs[0][1]);
    let x1 = s.planner.model().step(&to_state(&s.scenario.ego.start), &u0, 0.1);
    let state = planner::plan::model::vehicle_state(&x1);
    let warm: Vec<Input> = (1..=50).map(|k| first.model_inputs()[k.min(49)]).collect();
    let snap = planner::plan::Snapshot { t: 0.1, state, u_prev: u0, perception: &s.perception };
    let second = s.planner.plan(&snap, Some(&warm));
    assert_ne!(second.status, PlanStatus::Fallback);
    let again = s.planner.plan(&snap, Some(&warm));
    assert_eq!(second.states, again.states, "the same input twice gives the same plan");
}

#[test]
fn footprint_risk_gradient_matches_finite_differences_and_curvature_is_psd() {
    let s = Planning::new("intersection_left_turn", Config::default());
    let fp = s.planner.footprint();
    let cfg = &s.cfg.plan;
    let field = &s.perception.field;
    let mut rng = Rng::new(12);
    let mut checked = 0;
    for _ in 0..400 {
        let (x, y, yaw) = (rng.uniform(-6.0, 6.0), rng.uniform(-20.0, 6.0), rng.uniform(-3.0, 3.0));
        let tau = Some(rng.uniform(0.0, 3.0));
        let r = fp.risk(field, x, y, yaw, tau, cfg.footprint_aggregation, cfg.smooth_max_sharpness);
        let eig = r.total.hess.symmetric_eigenvalues();
        assert!(eig.iter().all(|&e| e >= -1e-9 * (1.0 + r.total.hess.norm())), "{eig:?}");
        let h = 1e-6;
        let f = |dx: f64, dy: f64, dyaw: f64| {
            fp.risk(field, x + dx, y + dy, yaw + dyaw, tau, cfg.footprint_aggregation, cfg.smooth_max_sharpness)
                .total
                .value
        };
        let fd = Vector3::new(
            (f(h, 0.0, 0.0) - f(-h, 0.0, 0.0)) / (2.0 * h),
            (f(0.0, h, 0.0) - f(0.0, -h, 0.0)) / (2.0 * h),
            (f(0.0, 0.0, h) - f(0.0, 0.0, -h)) / (2.0 * h),
        );
        // Skip poses where a sample sits on a step or a kink of the field (off-road edge, path
        // start, a switch of the nearest segment): the one-sided slopes must agree.
        let smooth = [(h, 0.0, 0.0), (0.0, h, 0.0), (0.0, 0.0, h)]
            .iter()
            .all(|&(a, b, c)| (f(a, b, c) + f(-a, -b, -c) - 2.0 * r.total.value).abs() / h < 1e-3 * (1.0 + fd.norm()));
        if !smooth {
            continue;
        }
        assert!((r.total.grad - fd).norm() <= 1e-3 * (1.0 + fd.norm()), "{:?} vs {fd:?}", r.total.grad);
        checked += 1;
    }
    assert!(checked > 150, "{checked}");
}

#[test]
fn average_aggregation_is_the_mean_of_the_samples() {
    let s = Planning::new("pedestrian_crosswalk", Config::default());
    let st: State = to_state(&s.scenario.ego.start);
    let fp = s.planner.footprint();
    let field = &s.perception.field;
    let r = fp.risk(field, st[0] + 30.0, st[1], st[2], None, planner::config::FootprintAggregation::Average, 0.5);
    let (h, n) = (planner::geometry::heading(st[2]), planner::geometry::left_normal(planner::geometry::heading(st[2])));
    let mean = fp
        .samples
        .iter()
        .map(|b| field.value(planner::geometry::v2(st[0] + 30.0, st[1]) + h * b.x + n * b.y))
        .sum::<f64>()
        / fp.samples.len() as f64;
    assert!((r.total.value - mean).abs() < 1e-9 * (1.0 + mean));
    let sm = fp.risk(field, st[0] + 30.0, st[1], st[2], None, planner::config::FootprintAggregation::SmoothMax, 0.5);
    assert!(sm.total.value >= mean - 1e-9 && sm.total.value <= sm.total.peak + 1e-9);
}

#[test]
fn a_time_budget_ends_the_iterations() {
    let mut cfg = Config::default();
    cfg.plan.time_budget_ms = 1e-9;
    let mut s = Planning::new("cut_in", cfg);
    let p = s.plan();
    assert_eq!(p.status, PlanStatus::TimeBudget);
    assert_eq!(p.iterations, 0);
    assert_eq!(p.states.len(), 51, "the initial guess is returned");
}

/// The value of one term as a function of the trajectory's variables `z` (states and inputs
/// taken from `z`, no rollout).
fn term_value(s: &Planning, term: Term, z: &[f64]) -> f64 {
    let snap = s.snapshot();
    let p = s.planner.problem(&snap);
    let l = Layout::new(p.n());
    let xs: Vec<State> = (0..=p.n()).map(|k| State::from_fn(|i, _| z[l.x(k, i)])).collect();
    let us: Vec<Input> = (0..p.n()).map(|k| Input::new(z[l.u(k, 0)], z[l.u(k, 1)])).collect();
    let t = p.trajectory_of(xs, us);
    term.value(&p, &t.xs, &t.us, &t.steps)
}

/// The term's QP model at `z` (slacks at their best value given the states: the rows' violation).
fn model_value(qp: &Qp, layout: &Layout, n_eq: usize, z: &[f64]) -> f64 {
    let mut z = z.to_vec();
    // Each slack takes the largest violation of its rows (rows after the equalities are
    // `a . x - s <= b`); the QP objective at that point is the model's value.
    for k in 0..=layout.steps {
        for kind in SlackKind::ALL {
            z[layout.slack(k, kind)] = 0.0;
        }
    }
    let mut best = vec![0.0f64; z.len()];
    let mut lhs = vec![0.0; qp.b.len()];
    let mut slack_of = vec![None; qp.b.len()];
    for ((&r, &c), &v) in qp.a.rows.iter().zip(&qp.a.cols).zip(&qp.a.vals) {
        if v == -1.0 && c >= layout.slack(0, SlackKind::Speed) {
            slack_of[r] = Some(c);
        } else {
            lhs[r] += v * z[c];
        }
    }
    for r in n_eq..qp.b.len() {
        if let Some(c) = slack_of[r] {
            best[c] = best[c].max(lhs[r] - qp.b[r]);
        }
    }
    for k in 0..=layout.steps {
        for kind in SlackKind::ALL {
            let c = layout.slack(k, kind);
            z[c] = best[c];
        }
    }
    qp.objective(&z)
}

#[test]
fn every_cost_term_model_matches_finite_differences_of_the_term() {
    // On real trajectories of several scenarios (the plan, and a perturbed route follower that
    // violates the soft limits), each term's QP model has the gradient of the term itself.
    let mut cfg = Config::default();
    cfg.plan.max_iterations = 2;
    let mut rng = Rng::new(5);
    let mut checked = vec![0usize; Term::ALL.len()];
    for name in ["cut_in", "intersection_left_turn", "pedestrian_crosswalk", "right_turn"] {
        let mut s = Planning::new(name, cfg.clone());
        let plan = s.plan();
        let snap = s.snapshot();
        let p = s.planner.problem(&snap);
        let mut follow = p.follow_route(SpeedTarget::Desired);
        for u in follow.iter_mut() {
            *u += Input::new(rng.uniform(-2.0, 2.0), rng.uniform(-0.3, 0.3));
        }
        // The cold plans' analytic curvature and the warm cycles' Gauss-Newton model:
        // they differ in curvature only, never in gradient.
        let (an, gn) = (Curvature::Analytic, Curvature::GaussNewton);
        for (us, curvature) in [(plan.model_inputs(), an), (follow.clone(), an), (follow, gn)] {
            let t = p.evaluate(us);
            let layout = Layout::new(p.n());
            let z = layout.point(&t.xs, &t.us, &slacks(&p, &t.xs, &t.steps));
            for (ti, term) in Term::ALL.into_iter().enumerate() {
                let mut qp = Qp::default();
                qp.reset(&layout);
                // Equality rows first, as the SCP emits them (their content does not matter here).
                for _ in 0..layout.equalities() {
                    qp.row(&[], 0.0);
                }
                term.model(&p, &t.xs, &t.us, &t.steps, &layout, curvature, &mut qp);
                // Probe random state and input coordinates.
                for _ in 0..25 {
                    let k = 1 + (rng.next_u64() as usize) % p.n();
                    let var = if rng.uniform(0.0, 1.0) < 0.7 {
                        layout.x(k, (rng.next_u64() as usize) % 5)
                    } else {
                        layout.u(k - 1, (rng.next_u64() as usize) % 2)
                    };
                    let h = 1e-5;
                    let at = |d: f64, f: &dyn Fn(&[f64]) -> f64| {
                        let mut zz = z.clone();
                        zz[var] += d;
                        f(&zz)
                    };
                    let value = |zz: &[f64]| term_value(&s, term, zz);
                    let model = |zz: &[f64]| model_value(&qp, &layout, layout.equalities(), zz);
                    let (vp, vm, v0) = (at(h, &value), at(-h, &value), at(0.0, &value));
                    // Skip kinks and steps of the term (a sample crossing a field edge, a
                    // projection switching segments, a constraint becoming active).
                    if ((vp + vm - 2.0 * v0) / h).abs() > 1e-3 * (1.0 + v0.abs()) {
                        continue;
                    }
                    let fd_value = (vp - vm) / (2.0 * h);
                    let fd_model = (at(h, &model) - at(-h, &model)) / (2.0 * h);
                    assert!(
                        (fd_value - fd_model).abs() <= 1e-4 * (1.0 + fd_value.abs()),
                        "{name}: {} at variable {var}: d value {fd_value} vs d model {fd_model}",
                        term.name()
                    );
                    checked[ti] += 1;
                }
            }
        }
    }
    for (ti, term) in Term::ALL.into_iter().enumerate() {
        assert!(checked[ti] > 20, "{}: only {} probes", term.name(), checked[ti]);
    }
}

#[test]
fn predicted_and_actual_decrease_agree_for_small_steps() {
    // Along a random input direction, the QP's predicted decrease (its model through the
    // linearised dynamics) and the actual decrease of the cost (nonlinear rollout) agree to first
    // order: their ratio tends to 1 as the step shrinks.
    let mut rng = Rng::new(9);
    for name in ["cut_in", "intersection_left_turn", "multi_lane"] {
        let s = Planning::new(name, Config::default());
        let snap = s.snapshot();
        let p = s.planner.problem(&snap);
        let t = p.evaluate(p.follow_route(SpeedTarget::Desired));
        let mut qp = Qp::default();
        let z_bar = build_qp(&p, &t, &TrustRegion::new(&s.cfg.plan), Curvature::Analytic, &mut qp);
        let layout = Layout::new(p.n());
        let dir: Vec<Input> = (0..p.n()).map(|_| Input::new(rng.uniform(-1.0, 1.0), rng.uniform(-0.1, 0.1))).collect();
        let mut ratios = vec![];
        for eps in [1e-2, 1e-3, 1e-4] {
            let us: Vec<Input> = t.us.iter().zip(&dir).map(|(u, d)| u + d * eps).collect();
            let actual = t.cost.total - p.evaluate(us.clone()).cost.total;
            // The model point: states by the linearised dynamics, slacks at their rows' violation.
            let mut z = z_bar.clone();
            let mut dx = State::zeros();
            for k in 0..p.n() {
                let (_, a, b) = p.model.step_jac(&t.xs[k], &t.us[k], p.params.dt);
                dx = a * dx + b * (dir[k] * eps);
                for i in 0..5 {
                    z[layout.x(k + 1, i)] = t.xs[k + 1][i] + dx[i];
                }
                z[layout.u(k, 0)] = us[k][0];
                z[layout.u(k, 1)] = us[k][1];
            }
            let predicted = model_value(&qp, &layout, layout.equalities(), &z_bar)
                - model_value(&qp, &layout, layout.equalities(), &z);
            ratios.push(actual / predicted);
        }
        let last = *ratios.last().unwrap();
        assert!((last - 1.0).abs() < 0.02, "{name}: ratios {ratios:?}");
    }
}

#[test]
fn second_order_corrections_step_back_onto_curved_constraints() {
    // Along a cold plan on a turning road with the corridor on the footprint centre and a stiff
    // road penalty, a QP step whose rollout leaves the corridor further than the rows'
    // linearisation predicted is re-solved with the rows shifted by that miss: the corrected
    // rollout violates the corridor less.
    use planner::config::CorridorPoints;
    use planner::plan::clarabel::Clarabel;
    use planner::plan::scp::{second_order_rhs, start};
    let mut cfg = Config::default();
    cfg.plan.corridor_points = CorridorPoints::Centre;
    (cfg.plan.road_slack_linear, cfg.plan.road_slack_quadratic) = (1e5, 1e5);
    let mut checked = 0;
    for name in ["right_turn", "cut_in"] {
        let s = Planning::new(name, cfg.clone());
        let snap = s.snapshot();
        let p = s.planner.problem(&snap);
        let layout = Layout::new(p.n());
        let mut t = start(&p, None);
        let mut backend = Clarabel::new(100);
        for _ in 0..8 {
            let mut qp = Qp::default();
            build_qp(&p, &t, &TrustRegion::new(&s.cfg.plan), Curvature::Analytic, &mut qp);
            let z = backend.solve(&qp, Stop::gap(s.cfg.plan.qp_gap)).expect("the QP solves").z;
            let cand = p.evaluate(layout.inputs(&z));
            if let Some(b) = second_order_rhs(&p, &layout, &qp, &z, &cand) {
                let z2 = backend
                    .solve(&Qp { b, ..qp.clone() }, Stop::gap(s.cfg.plan.qp_gap))
                    .expect("the corrected QP solves")
                    .z;
                let corrected = p.evaluate(layout.inputs(&z2));
                if cand.cost.corridor > 1e-6 {
                    assert!(
                        corrected.cost.corridor < cand.cost.corridor,
                        "{name}: corridor penalty {} after the correction, {} before",
                        corrected.cost.corridor,
                        cand.cost.corridor
                    );
                    checked += 1;
                }
            }
            if cand.cost.total < t.cost.total {
                t = cand;
            }
        }
    }
    assert!(checked >= 1, "no corrected step was checked");
}

#[test]
fn a_start_above_a_lanes_speed_limit_brakes_comfortably() {
    // A lane limited to 10 m/s, the ego starting on it at 16 m/s: the limit is approached at
    // `comfort_decel`, as `max_speed` is, not at the braking limit.
    let text = r#"name = "limited"
duration = 8.0
[[map.lanes]]
id = "a"
centerline = [[0.0, 0.0], [400.0, 0.0]]
width = 3.5
speed_limit = 10.0
[ego]
x = 5.0
y = 0.0
yaw = 0.0
v = 16.0
length = 4.5
width = 1.8
wheelbase = 2.7
desired_speed = 20.0
"#;
    let sc = planner::io::scenario::parse("limited.toml", text).unwrap_or_else(|e| panic!("{e}"));
    let cfg = Config::default();
    let p = Planning::of(sc, cfg.clone()).plan();
    let gentle = -(cfg.vehicle.comfort_decel + 0.5);
    assert!(p.inputs.iter().all(|u| u[0] >= gentle), "{:?}", p.inputs.iter().map(|u| u[0]).collect::<Vec<_>>());
    assert!(p.states[50].v < 10.5, "down to the limit: {}", p.states[50].v);
}

#[test]
fn several_cold_starts_keep_the_cheapest_plan_and_find_a_cheaper_one_on_real_traffic() {
    // On the corpus' USA_US101-30_1 the second-cheapest initial guess descends to a plan 5 %
    // cheaper than the cheapest one does (USA_US101-3_3 did by 0.5 % until its speed window was
    // aimed inside its edges); on the others the cheapest guess's plan stays the best. One start
    // gives the plan a single descent would, so several are never worse.
    let mut gained = 0;
    for name in ["corpus/USA_US101-30_1_T-1", "USA_US101-3_3_T-1", "USA_Lanker-1_3_T-1", "cut_in"] {
        let load = || {
            if name.starts_with("USA") || name.starts_with("corpus/") {
                let f = crate::common::root().join(format!("../shared/data/commonroad/{name}.xml"));
                planner::io::scenario::load(&f).unwrap_or_else(|e| panic!("{e}"))
            } else {
                crate::common::scenario(name)
            }
        };
        let plan = |starts: usize| {
            let mut cfg = Config::default();
            cfg.plan.cold_starts = starts;
            cfg.plan.stall_restarts = 0;
            Planning::of(load(), cfg).plan()
        };
        let (one, two) = (plan(1), plan(2));
        assert!(
            two.cost.total <= one.cost.total + 1e-9,
            "{name}: {} with two starts, {} with one",
            two.cost.total,
            one.cost.total
        );
        assert!(two.iterations > one.iterations, "{name}: the second start was not descended from");
        gained += (two.cost.total < 0.995 * one.cost.total) as usize;
    }
    assert!(gained >= 1, "no plan got cheaper by 0.5 % with a second start");
}

#[test]
fn a_cold_start_that_stalls_descends_from_the_next_guess_too() {
    // USA_Lanker-1_3's reference problem (the IPOPT test's config): the cheapest guess's SCP
    // stalls at a step of the cost; the next guess's descent reaches a cheaper plan, which is
    // kept. A converged cold plan is not descended again.
    let f = crate::common::root().join("../shared/data/commonroad/USA_Lanker-1_3_T-1.xml");
    let matched = Config::parse("matched.toml", crate::reference::MATCHED).unwrap();
    let plan = |restarts: usize| {
        let mut cfg = matched.clone();
        cfg.plan.stall_restarts = restarts;
        Planning::of(planner::io::scenario::load(&f).unwrap(), cfg).plan()
    };
    let (once, again) = (plan(0), plan(1));
    assert_eq!(once.status, PlanStatus::Stalled);
    assert!(again.iterations > once.iterations, "{} / {}", again.iterations, once.iterations);
    assert!(again.cost.total < 0.99 * once.cost.total, "{} against {}", again.cost.total, once.cost.total);
    let cut_in = |restarts: usize| {
        let mut cfg = Config::default();
        cfg.plan.stall_restarts = restarts;
        Planning::new("cut_in", cfg).plan()
    };
    let (a, b) = (cut_in(0), cut_in(1));
    assert_eq!(a.status, PlanStatus::Converged);
    assert_eq!((a.iterations, a.cost.total), (b.iterations, b.cost.total));
}

/// A standing ego whose clean warm start puts its start off (it stands for the first 2 s and
/// accelerates only then, as a shifted plan of a stopped ego does cycle after cycle) starts the
/// SCP from a cheaper clean guess that moves now; a moving ego keeps the same kind of warm start
/// as it is.
#[test]
fn a_standing_ego_does_not_keep_putting_its_start_off() {
    for (v0, replaced) in [(0.0, true), (5.0, false)] {
        let mut sc = crate::common::scenario("multi_lane");
        sc.ego.start.v = v0;
        let s = Planning::of(sc, Config::default());
        let snap = s.snapshot();
        let p = s.planner.problem(&snap);
        let late: Vec<Input> = (0..p.n()).map(|k| Input::new(if k < 20 { 0.0 } else { 1.5 }, 0.0)).collect();
        let warm = p.evaluate(late.clone());
        assert!(p.is_clean(&warm), "v0 {v0}: the warm start is clean");
        let start = planner::plan::scp::start(&p, Some(&late));
        assert!(p.is_clean(&start), "v0 {v0}");
        if replaced {
            assert!(start.cost.total < warm.cost.total, "v0 {v0}: {} >= {}", start.cost.total, warm.cost.total);
            assert!(start.us[0][0] > 0.5, "v0 {v0}: the start moves now: {:?}", start.us[0]);
        } else {
            assert_eq!(start.us, late, "v0 {v0}: a moving ego keeps its clean warm start");
        }
    }
}

/// The field's part of step 0 is queried once per problem (every trajectory starts at `x0`) and
/// is the same as a fresh query; a state at step 0 other than `x0` is queried as it is.
#[test]
fn the_start_state_is_queried_once_and_answers_as_a_fresh_query() {
    let s = Planning::new("intersection_left_turn", Config::default());
    let snap = s.snapshot();
    let fresh = s.planner.problem(&snap);
    assert!(fresh.field_at_start.get().is_none());
    let truth = fresh.step_data(0, &fresh.x0);
    let p = s.planner.problem(&snap);
    let go = p.evaluate(p.follow_route(SpeedTarget::Desired));
    assert!(p.field_at_start.get().is_some(), "the first trajectory fills it");
    assert!(go.steps[0].risk.total.value > 0.0, "the start sees the field");
    assert_eq!(go.steps[0], truth);
    assert_eq!(p.step_data(0, &p.x0), truth);
    let mut other = p.x0;
    other[0] += 3.0;
    let beside = s.planner.problem(&snap).step_data(0, &other);
    assert_ne!(beside.risk, truth.risk);
    assert_eq!(p.step_data(0, &other), beside);
}

#[test]
fn an_excess_risk_no_plain_way_on_avoids_is_not_bought_with_braking_at_the_cap() {
    // The ego at 20 m/s with the truck beside it, 2 m behind in the next lane at the same speed
    // (as DEU_A9-1_1's ego starts beside a car): its agents' risk is far over the budget before
    // any input can act. With a fixed budget, the penalty on that excess brakes at the
    // optimiser's cap; the attainable budget holds each step only to what braking comfortably
    // or following the route leaves.
    let mut sc = crate::common::scenario("multi_lane");
    sc.agents.retain(|a| a.id == "truck");
    let (x, v) = (-2.0, 20.0);
    let s0 = AgentState { t: 0.0, pos: v2(x, -1.75), yaw: 0.0, v, vel: v2(v, 0.0), acc: 0.0 };
    let s1 = AgentState { t: 8.0, pos: v2(x + 8.0 * v, -1.75), ..s0 };
    sc.agents[0].track = Track { states: vec![s0, s1] };
    let run = |v0: f64, decel: f64| {
        let mut cfg = Config::default();
        cfg.plan.risk_budget_decel = decel;
        let mut sc = sc.clone();
        sc.ego.start.v = v0;
        let mut s = Planning::of(sc, cfg);
        let snap = s.snapshot();
        let problem = s.planner.problem(&snap);
        let budgets: Vec<f64> = (0..=problem.n()).map(|k| problem.risk_budget_at(k)).collect();
        let plan = s.plan();
        let hardest = plan.inputs.iter().map(|u| u[0]).fold(f64::INFINITY, f64::min);
        (budgets, plan, hardest)
    };
    let budget = Config::default().plan.risk_budget;
    let (fixed_budgets, fixed, fixed_hardest) = run(20.0, 0.0);
    assert!(fixed_budgets.iter().all(|&b| b == budget), "{fixed_budgets:?}");
    assert!(fixed.agent_risk[0] > 10.0 * budget, "over the budget at the start: {:?}", fixed.agent_risk);
    assert!(fixed_hardest <= -3.99, "a fixed budget brakes at the cap: {fixed_hardest}");
    let (budgets, gentle, hardest) = run(20.0, 3.0);
    assert!((budgets[0] - gentle.agent_risk[0]).abs() < 1e-9, "step 0 is what it is: {budgets:?}");
    assert!(budgets.iter().all(|&b| b >= budget), "{budgets:?}");
    assert!(budgets[40..].iter().all(|&b| b == budget), "the truck passes within the horizon: {budgets:?}");
    assert!(hardest > -3.75, "no braking at the cap: {hardest}");
    assert!(gentle.agent_risk[40..].iter().all(|&r| r < budget), "{:?}", gentle.agent_risk);
    // A standing ego keeps the fixed budget: its braking is standing, which excuses nothing.
    let (standing, plan, _) = run(0.0, 3.0);
    assert!(plan.agent_risk[0] > budget, "over the budget at the start: {:?}", plan.agent_risk);
    assert!(standing.iter().all(|&b| b == budget), "{standing:?}");
}
