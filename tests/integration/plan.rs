//! The risk-aware MPC on the shipped scenarios: it avoids the risky agent, stays on the
//! drivable area and within its bounds; it plans from starts beyond the limits; solver failures
//! shrink the trust region and finally fall back to braking.

use nalgebra::Vector3;
use planner::config::Config;
use planner::plan::footprint::Footprint;
use planner::plan::model::{Input, State};
use planner::plan::qp::QpSolver;
use planner::plan::setup::Setup;
use planner::plan::{plan, Plan, PlanStatus, Problem, SpeedTarget};

use crate::common::{scenario, Rng};

fn setup(name: &str, cfg: Config) -> Setup {
    Setup::new(scenario(name), cfg)
}

/// The peak, over the plan's states, of agent `id`'s own field over the footprint, each step
/// against the field that many seconds ahead (as the planner sees it).
fn agent_peak(s: &Setup, id: &str, plan: &Plan) -> f64 {
    let a = s.field.agents.iter().find(|a| a.id == id).expect("agent has a field");
    let dt = s.cfg.plan.dt;
    plan.states
        .iter()
        .enumerate()
        .map(|(k, x)| {
            let (h, n) =
                (planner::geometry::heading(x[2]), planner::geometry::left_normal(planner::geometry::heading(x[2])));
            s.footprint
                .samples
                .iter()
                .map(|b| a.value_at(planner::geometry::v2(x[0], x[1]) + h * b.x + n * b.y, Some(k as f64 * dt)))
                .fold(0.0, f64::max)
        })
        .fold(0.0, f64::max)
}

fn check_bounds_and_road(s: &Setup, plan: &Plan) {
    let v = &s.cfg.vehicle;
    for u in &plan.inputs {
        assert!(u[0] >= v.min_accel - 1e-5 && u[0] <= v.max_accel + 1e-5, "acceleration {}", u[0]);
        assert!(u[1].abs() <= v.max_steer_rate + 1e-5, "steering rate {}", u[1]);
    }
    for x in &plan.states {
        assert!(x[3] >= v.min_speed - 1e-3 && x[3] <= v.max_speed + 1e-3, "speed {}", x[3]);
        assert!(x[4].abs() <= v.max_steer + 1e-3, "steering {}", x[4]);
        for c in s.footprint.corners(x[0], x[1], x[2]) {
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
        let s = setup(name, Config::default());
        let problem = s.problem();
        let mut solver = QpSolver::default();
        let p = plan(&problem, None, &mut solver);
        assert_ne!(p.status, PlanStatus::Fallback, "{name}: {:?}", p.notes);
        assert_eq!(p.states.len(), 51);
        assert_eq!(p.inputs.len(), 50);
        let baseline = problem.assess(problem.follow_route(SpeedTarget::Desired));
        let (planned, followed) = (agent_peak(&s, risky, &p), agent_peak(&s, risky, &baseline));
        assert!(planned < followed, "{name}: peak risk from {risky} {planned:.1} vs route follower {followed:.1}");
        check_bounds_and_road(&s, &p);
        let c = &p.cost;
        assert!(
            (c.total - (c.risk + c.effort + c.smoothness + c.tracking + c.terminal + c.slack)).abs()
                < 1e-9 * c.total.abs().max(1.0)
        );
    }
}

#[test]
fn pedestrian_makes_the_ego_slow_down() {
    let s = setup("pedestrian_crosswalk", Config::default());
    let p = plan(&s.problem(), None, &mut QpSolver::default());
    let min_speed = p.states.iter().map(|x| x[3]).fold(f64::INFINITY, f64::min);
    assert!(min_speed < 6.0, "the ego yields: min speed {min_speed}");
    // The footprint front stays short of the crosswalk (x = 38 m) while the pedestrian is in the
    // ego lane (y from -3.5 to 0, reached at about 0.7 s and left at about 3.2 s).
    let front = p.states[..=32].iter().map(|x| x[0] + 2.7 / 2.0 + 4.5 / 2.0).fold(f64::NEG_INFINITY, f64::max);
    assert!(front < 38.0, "front reaches {front}");
}

#[test]
fn starts_beyond_the_limits_still_plan() {
    let mut sc = scenario("cut_in");
    sc.ego.state.v = 25.0; // above max_speed 20
    sc.ego.state.steer = 0.8; // beyond max_steer 0.6
    let s = Setup::new(sc, Config::default());
    let p = plan(&s.problem(), None, &mut QpSolver::default());
    assert_ne!(p.status, PlanStatus::Fallback, "{:?}", p.notes);
    assert!(p.notes.iter().any(|n| n.contains("above max_speed")), "{:?}", p.notes);
    assert!(p.notes.iter().any(|n| n.contains("beyond max_steer")), "{:?}", p.notes);
    // The limits are recovered: steering back within its bound within 1 s and staying there,
    // speed below the cap by the end.
    assert!(p.states[10..].iter().all(|x| x[4].abs() <= 0.6 + 1e-3));
    assert!(p.states[10][4].abs() <= 0.6 + 1e-3, "{}", p.states[10][4]);
    assert!(p.states[50][3] <= 20.0 + 1e-3, "{}", p.states[50][3]);
    assert!(p.inputs.iter().all(|u| u[0] >= -6.0 - 1e-5 && u[1].abs() <= 0.6 + 1e-5), "{:?}", p.inputs);
}

#[test]
fn solver_failures_shrink_the_trust_region_then_fall_back_to_braking() {
    // One interior-point iteration never solves a QP: every solve fails.
    let mut cfg = Config::default();
    cfg.plan.qp_max_iterations = 1;
    let s = setup("cut_in", cfg.clone());
    let mut solver = QpSolver::new(1);
    let p = plan(&s.problem(), None, &mut solver);
    assert_eq!(p.status, PlanStatus::Fallback);
    assert_eq!(p.qp_failures, cfg.plan.max_failures);
    assert_eq!(p.notes.iter().filter(|n| n.contains("trust region halved")).count(), cfg.plan.max_failures);
    assert!(p.notes.last().unwrap().contains("braking along the route"));
    // A braking plan: never accelerating, speed falling to a stop.
    assert!(p.inputs.iter().all(|u| u[0] <= 1e-12));
    assert!(p.states.windows(2).all(|w| w[1][3] <= w[0][3] + 1e-12));
    assert!(p.states[50][3] < 1e-6);
    // With more failures allowed than iterations, the plan keeps its best iterate instead.
    cfg.plan.max_failures = 10;
    cfg.plan.max_iterations = 2;
    let s = setup("cut_in", cfg);
    let p = plan(&s.problem(), None, &mut QpSolver::new(1));
    assert_eq!(p.status, PlanStatus::MaxIterations);
    assert_eq!(p.qp_failures, 2);
}

#[test]
fn warm_start_and_shifted_inputs() {
    let s = setup("intersection_left_turn", Config::default());
    let p0 = s.problem();
    let mut solver = QpSolver::default();
    let first = plan(&p0, None, &mut solver);
    let warm = first.shifted_inputs();
    assert_eq!(warm.len(), 50);
    assert_eq!(warm[0], Input::new(first.inputs[1][0], first.inputs[1][1]));
    let u0 = Input::new(first.inputs[0][0], first.inputs[0][1]);
    let p1 = Problem { x0: p0.model.step(&p0.x0, &u0, 0.1), u_prev: u0, ..s.problem() };
    let second = plan(&p1, Some(&warm), &mut solver);
    assert_ne!(second.status, PlanStatus::Fallback);
    // The same input twice gives the same plan (deterministic).
    let again = plan(&p1, Some(&warm), &mut solver);
    assert_eq!(second.states, again.states);
}

#[test]
fn footprint_risk_gradient_matches_finite_differences_and_curvature_is_psd() {
    let s = setup("intersection_left_turn", Config::default());
    let fp: &Footprint = &s.footprint;
    let cfg = &s.cfg.plan;
    let mut rng = Rng::new(12);
    let mut checked = 0;
    for _ in 0..400 {
        let (x, y, yaw) = (rng.uniform(-6.0, 6.0), rng.uniform(-20.0, 6.0), rng.uniform(-3.0, 3.0));
        let tau = Some(rng.uniform(0.0, 3.0));
        let r = fp.risk(&s.field, x, y, yaw, tau, cfg.footprint_aggregation, cfg.smooth_max_sharpness);
        let eig = r.total.hess.symmetric_eigenvalues();
        assert!(eig.iter().all(|&e| e >= -1e-9 * (1.0 + r.total.hess.norm())), "{eig:?}");
        let h = 1e-6;
        let f = |dx: f64, dy: f64, dyaw: f64| {
            fp.risk(&s.field, x + dx, y + dy, yaw + dyaw, tau, cfg.footprint_aggregation, cfg.smooth_max_sharpness)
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
    let s = setup("pedestrian_crosswalk", Config::default());
    let st: State = s.problem().x0;
    let fp = &s.footprint;
    let r = fp.risk(&s.field, st[0] + 30.0, st[1], st[2], None, planner::config::FootprintAggregation::Average, 0.5);
    let (h, n) = (planner::geometry::heading(st[2]), planner::geometry::left_normal(planner::geometry::heading(st[2])));
    let mean = fp
        .samples
        .iter()
        .map(|b| s.field.value(planner::geometry::v2(st[0] + 30.0, st[1]) + h * b.x + n * b.y))
        .sum::<f64>()
        / fp.samples.len() as f64;
    assert!((r.total.value - mean).abs() < 1e-9 * (1.0 + mean));
    let sm = fp.risk(&s.field, st[0] + 30.0, st[1], st[2], None, planner::config::FootprintAggregation::SmoothMax, 0.5);
    assert!(sm.total.value >= mean - 1e-9 && sm.total.value <= sm.total.peak + 1e-9);
}

#[test]
fn a_time_budget_ends_the_iterations() {
    let mut cfg = Config::default();
    cfg.plan.time_budget_ms = 1e-9;
    let s = setup("cut_in", cfg);
    let p = plan(&s.problem(), None, &mut QpSolver::default());
    assert_eq!(p.status, PlanStatus::TimeBudget);
    assert_eq!(p.iterations, 0);
    assert_eq!(p.states.len(), 51, "the initial guess is returned");
}
