//! The checked safety filter: a plan that runs into a standing truck is replaced by a checked
//! alternative that does not touch it within the safety horizon; a plan that touches nothing is
//! kept as it is; a follower closing in from behind is not the ego's to avoid; speeding up is no
//! alternative where it leaves the road.

use planner::config::Config;
use planner::geometry::v2;
use planner::plan::model::{to_state, Input, State};
use planner::plan::safety::checked;
use planner::plan::{Plan, PlanStatus};
use planner::scene::{AgentState, Track};

use crate::common::{scenario, Planning};

/// The multi-lane scenario with its truck at (`x`, ego lane) at `v` m/s (standing: one state).
fn with_truck(x: f64, v: f64) -> Planning {
    let mut sc = scenario("multi_lane");
    let truck = sc.agents.iter_mut().find(|a| a.id == "truck").unwrap();
    let s = AgentState { t: 0.0, pos: v2(x, -5.25), yaw: 0.0, v, vel: v2(v, 0.0), acc: 0.0 };
    let states = if v == 0.0 { vec![s] } else { vec![s, AgentState { t: 8.0, pos: v2(x + 8.0 * v, -5.25), ..s }] };
    truck.track = Track { states };
    Planning::of(sc, Config::default())
}

/// The ego's states of a plan.
fn states(p: &Plan) -> Vec<State> {
    p.states.iter().map(to_state).collect()
}

#[test]
fn a_plan_into_a_standing_truck_is_replaced_by_a_checked_alternative() {
    let s = with_truck(30.0, 0.0);
    let snap = s.snapshot();
    let problem = s.planner.problem(&snap);
    // Straight on at 13 m/s: the truck's rear is 24 m ahead of the ego's rear axle.
    let straight = s.planner.score(&snap, &vec![Input::zeros(); problem.n()]).plan;
    let hit = problem.first_contact(&states(&straight)).expect("straight on touches the truck");
    assert!((10..=20).contains(&hit.step), "within 1 to 2 s: {hit:?}");
    let out = checked(&problem, straight, None);
    assert_eq!(out.status, PlanStatus::SafetyFilter, "{:?}", out.notes);
    assert_eq!(problem.first_contact(&states(&out)), None, "{:?}", out.notes);
    assert!(
        out.notes.iter().any(|n| n.contains("agent truck") && n.contains("braking") && !n.contains("swerving")),
        "braking suffices here: {:?}",
        out.notes
    );
    assert!(out.inputs.iter().all(|u| u[0] <= 0.0), "the alternative brakes");
}

#[test]
fn a_plan_that_touches_nothing_is_kept_and_followers_are_not_checked() {
    for (x, v) in [(80.0, 0.0), (-9.0, 20.0)] {
        let s = with_truck(x, v);
        let snap = s.snapshot();
        let problem = s.planner.problem(&snap);
        let straight = s.planner.score(&snap, &vec![Input::zeros(); problem.n()]).plan;
        assert_eq!(problem.first_contact(&states(&straight)), None, "truck at {x}");
        assert_eq!(checked(&problem, straight.clone(), None), straight, "truck at {x}");
    }
    // The truck closing in from behind at 20 m/s reaches the ego within the horizon: it is a
    // follower, which the check leaves out.
    let s = with_truck(-9.0, 20.0);
    let snap = s.snapshot();
    let problem = s.planner.problem(&snap);
    assert!(problem.followers.iter().any(|&a| s.scenario.agents[a].id == "truck"));
    let mut off = s.planner.problem(&snap);
    off.followers.clear();
    let straight = s.planner.score(&snap, &vec![Input::zeros(); problem.n()]).plan;
    assert!(off.first_contact(&states(&straight)).is_some(), "without the follower rule it would touch");
}

#[test]
fn the_keep_out_covers_each_agents_likely_paths_at_their_own_speed_not_the_speed_alternatives() {
    // The truck driving at 8 m/s in the ego's lane: its predictor gives each path hypothesis a
    // keep / brake / accelerate speed profile (priors 0.6 / 0.2 / 0.2).
    let s = with_truck(40.0, 8.0);
    let truck = s.scenario.agents.iter().position(|a| a.id == "truck").unwrap();
    let pr = s.perception.predictions.iter().find(|p| p.agent == truck).unwrap();
    let probs: Vec<f64> = pr.modes.iter().map(|m| m.probability).collect();
    assert!(probs.iter().any(|&p| (0.15..0.3).contains(&p)), "speed alternatives: {probs:?}");
    let boxes = |cfg: &Config| {
        let p = &cfg.plan;
        let obs = planner::plan::obstacles::Obstacles::from_predictions(
            &s.scenario.agents,
            &s.perception.predictions,
            p.steps,
            p.dt,
            p.collision_min_probability,
        );
        obs.boxes[20].iter().filter(|(a, _)| *a == truck).count()
    };
    let cfg = Config::default();
    let likely = pr.modes.iter().filter(|m| m.probability >= cfg.plan.collision_min_probability).count().max(1);
    assert_eq!(boxes(&cfg), likely, "{probs:?}");
    // With the threshold at the speed alternatives' prior, their boxes are kept out of too.
    let mut all = cfg.clone();
    all.plan.collision_min_probability = 0.15;
    assert!(boxes(&all) > boxes(&cfg), "{probs:?}");
}

#[test]
fn a_standing_truck_too_near_to_stop_for_is_swerved_around_inside_the_road() {
    // The truck's rear 12 m ahead of the ego's rear axle at 13 m/s: braking at the limit still
    // touches it, and a neighbouring lane is free.
    let s = with_truck(18.0, 0.0);
    let snap = s.snapshot();
    let problem = s.planner.problem(&snap);
    let straight = s.planner.score(&snap, &vec![Input::zeros(); problem.n()]).plan;
    let hard = s.planner.score(&snap, &vec![Input::new(-6.0, 0.0); problem.n()]).plan;
    assert!(problem.first_contact(&states(&hard)).is_some(), "braking alone touches the truck");
    let out = checked(&problem, straight, None);
    assert_eq!(out.status, PlanStatus::SafetyFilter, "{:?}", out.notes);
    assert_eq!(problem.first_contact(&states(&out)), None, "{:?}", out.notes);
    assert!(out.notes.iter().any(|n| n.contains("swerving")), "{:?}", out.notes);
    assert!(out.inputs[0][0] < 0.0 && out.inputs.iter().all(|u| u[0] <= 0.0), "the swerve brakes");
    // The whole footprint stays on the road.
    let body = &s.scenario.ego.body;
    for st in &out.states {
        assert!(st.pose.corners(body).iter().all(|c| s.scenario.map.is_drivable(*c)), "off the road at {st:?}");
    }
}

#[test]
fn a_warm_start_braking_beyond_the_cap_starts_the_optimiser_at_the_cap() {
    // The previous cycle's plan came from the safety filter, braking at -6 m/s^2: the next SCP
    // starts from it braking at `max_planned_decel` at most, so harder braking stays the
    // filter's own decision, taken again each cycle.
    let s = with_truck(80.0, 0.0);
    let snap = s.snapshot();
    let problem = s.planner.problem(&snap);
    let floor = problem.planned_min_accel();
    assert_eq!(floor, -4.0);
    let warm = vec![Input::new(-6.0, 0.0); problem.n()];
    let start = planner::plan::scp::start(&problem, Some(&warm));
    assert!(start.us.iter().all(|u| u[0] >= floor - 1e-12), "{:?}", start.us.iter().map(|u| u[0]).collect::<Vec<_>>());
}

#[test]
fn an_ego_already_inside_the_margin_does_not_drive_on_into_the_car_ahead() {
    // The ego stands 0.05 m behind a standing truck, inside the 0.1 m margin: every trajectory
    // touches the grown box at the first step, so the first touch alone cannot tell driving on
    // into the truck from standing. Among equals, the later touch of the truck's own box decides.
    let mut sc = scenario("multi_lane");
    sc.ego.start.v = 0.0;
    let probe = planner::plan::Planner::new(&sc.ego, &sc.map, &Config::default());
    let (fp, x0) = (probe.footprint(), sc.ego.start);
    let (rear, yaw) = (x0.pose.rear_axle, x0.pose.yaw);
    assert!(yaw.abs() < 1e-9, "the multi-lane ego drives along +x");
    let front = fp.center(rear.x, rear.y, yaw).x + 0.5 * fp.length;
    let truck = sc.agents.iter_mut().find(|a| a.id == "truck").unwrap();
    let x = front + 0.05 + 0.5 * truck.length;
    let s = AgentState { t: 0.0, pos: v2(x, rear.y), yaw: 0.0, v: 0.0, vel: v2(0.0, 0.0), acc: 0.0 };
    truck.track = Track { states: vec![s] };
    let s = Planning::of(sc, Config::default());
    let snap = s.snapshot();
    let problem = s.planner.problem(&snap);
    let go = s.planner.score(&snap, &vec![Input::new(2.5, 0.0); problem.n()]).plan;
    assert_eq!(problem.first_contact(&states(&go)).map(|c| c.step), Some(1), "inside the margin");
    let out = checked(&problem, go, None);
    assert_eq!(out.status, PlanStatus::SafetyFilter, "{:?}", out.notes);
    assert!(out.inputs.iter().all(|u| u[0] <= 0.0), "the ego stays: {:?}", out.notes);
    let moved = out.states.iter().map(|st| (st.pose.rear_axle - rear).norm()).fold(0.0, f64::max);
    assert!(moved < 1e-9, "{moved}");
}

#[test]
fn speeding_up_is_not_taken_where_it_leaves_the_road() {
    // A pedestrian steps from the right verge towards the ego's lane, just ahead of the ego,
    // while the plan drifts to the right and off the road. Braking at any rate leaves the ego in
    // the pedestrian's path; a group waits in the left lane, where a swerve would go; speeding
    // up along the plan's path would pass before the pedestrian arrives, but off the road, and
    // the filter takes no alternative that leaves the corridor further than braking hard does.
    use planner::scene::{Agent, AgentClass};
    // The cut-in road (the ego in the right lane at y = 0, 13 m/s) without its traffic.
    let mut sc = crate::common::scenario("cut_in");
    let front = sc.ego.start.pose.centre(&sc.ego.body).x + sc.ego.body.length / 2.0;
    // 12 m ahead of the ego's front; it reaches the drifting ego's side at about 1.15 s, when at
    // 13 m/s the ego's rear is 1.2 m short of passing it and speeding up at 2.5 m/s^2 it has.
    let start = AgentState {
        t: 0.0,
        pos: v2(front + 12.0, -3.72),
        yaw: std::f64::consts::FRAC_PI_2,
        v: 1.6,
        vel: v2(0.0, 1.6),
        acc: 0.0,
    };
    let later = AgentState { t: 8.0, pos: v2(front + 12.0, -3.72 + 8.0 * 1.6), ..start };
    let walker = Agent {
        id: "walker".into(),
        class: AgentClass::Pedestrian,
        length: 0.5,
        width: 0.5,
        track: Track { states: vec![start, later] },
        sizes: Vec::new(),
        shapes: Vec::new(),
    };
    let waiting = |i: usize, y: f64| {
        let s = AgentState { pos: v2(front + 8.0 + 1.5 * i as f64, y), v: 0.0, vel: v2(0.0, 0.0), ..start };
        Agent { id: format!("waiting {i} at {y}"), track: Track { states: vec![s] }, ..walker.clone() }
    };
    sc.agents = vec![walker.clone()];
    sc.agents.extend((0..4).flat_map(|i| [waiting(i, 1.9), waiting(i, 3.5)]));
    let s = Planning::of(sc, Config::default());
    let snap = s.snapshot();
    let problem = s.planner.problem(&snap);
    let n = problem.n();
    let body = &s.scenario.ego.body;
    let horizon = (problem.params.safety_horizon / problem.params.dt).round() as usize;
    let leaves = |p: &Plan| {
        p.states
            .iter()
            .take(horizon + 1)
            .any(|st| st.pose.corners(body).iter().any(|c| !s.scenario.map.is_drivable(*c)))
    };
    let drift = s.planner.score(&snap, &vec![Input::new(0.0, -0.03); n]).plan;
    assert!(leaves(&drift) && problem.first_contact(&states(&drift)).is_some(), "the drift meets the walker");
    // Speeding up along the drift clears the walker and leaves the road.
    let faster = s.planner.score(&snap, &vec![Input::new(problem.vehicle.max_accel, -0.03); n]).plan;
    assert!(leaves(&faster) && problem.first_contact(&states(&faster)).is_none());
    let out = checked(&problem, drift, None);
    assert!(!out.notes.iter().any(|n| n.contains("speeding up")), "{:?}", out.notes);
}
