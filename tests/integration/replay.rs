//! The closed loop: every shipped scenario without collision or leaving the road; yielding in the
//! cut-in and pedestrian cases; a stopped car that the route follower would hit; deterministic
//! reports; the output files.

use planner::config::Config;
use planner::contact::{overlaps, Box2};
use planner::geometry::v2;
use planner::plan::SpeedTarget;
use planner::scene::{Agent, AgentClass, AgentState, Track};
use planner::sim::{replay, ReplayOptions};

use crate::common::{files, scenario};

#[test]
fn every_shipped_scenario_closes_the_loop_safely() {
    for f in files("scenarios", "toml") {
        let sc = planner::io::scenario::load(&f).unwrap();
        let (r, trace) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
        assert!(r.collision.is_none(), "{}: {:?}", sc.name, r.collision);
        assert_eq!(r.offroad_time, 0.0, "{}: left the drivable area", sc.name);
        // (The cut-in comes closest, 0.29 m as the cutter's rear passes the ego's front corner:
        // the optimiser brakes at most `max_planned_decel` before the merge; 0.46 m uncapped.)
        assert!(r.min_distance.value > 0.25, "{}: min distance {}", sc.name, r.min_distance.value);
        assert!(r.progress > 20.0, "{}: progress {}", sc.name, r.progress);
        assert_eq!(trace.steps.len(), r.steps + 1);
        assert_eq!(r.fallbacks, 0);
    }
}

#[test]
fn the_ego_yields_to_the_cut_in() {
    let sc = scenario("cut_in");
    let (r, trace) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
    // Clear of the cutter (0.29 m as its rear passes the ego's front corner at 1.7 s, within the
    // planner's keep-out margin of 0.3 m between covering circles, which is soft).
    assert!(r.min_distance.value > 0.25, "{:?}", r.min_distance);
    // The cutter merges between 0.8 s and 2.3 s: the ego has slowed by 2 m/s from its 13 m/s
    // by then (it brakes for 0.5 s at the planned cap of 4 m/s^2, then passes the cutter in the
    // free left lane as the cutter brakes to 9 m/s), and never beyond the comfort limit.
    let v_at_merge = trace.steps.iter().filter(|s| s.t <= 2.3).map(|s| s.state.v).fold(f64::INFINITY, f64::min);
    assert!(v_at_merge <= 11.0 + 1e-6, "{v_at_merge}");
    assert!(r.hard_braking.is_empty(), "{:?}", r.hard_braking);
}

#[test]
fn the_report_lists_every_step_braking_beyond_comfort_and_what_lay_ahead() {
    let limit = planner::sim::metrics::LON_ACCEL.0;
    // The cut-in without the planned braking cap: the ego brakes hard for the predicted merge
    // while the cutter is not yet on a constant-velocity collision course (anticipation, not
    // forced).
    let mut uncapped = Config::default();
    uncapped.plan.max_planned_decel = 0.0;
    let (r, trace) = replay(&scenario("cut_in"), &uncapped, &ReplayOptions::default(), "t").unwrap();
    let hard: Vec<f64> = trace.steps.iter().take(r.steps).filter(|s| s.accel < limit).map(|s| s.t).collect();
    assert!(!hard.is_empty(), "the ego brakes hard for the cut-in");
    assert_eq!(r.hard_braking.iter().map(|h| h.t).collect::<Vec<_>>(), hard);
    assert!(r.hard_braking.iter().all(|h| h.accel < limit && h.status.is_some()), "{:?}", r.hard_braking);
    assert!(r.hard_braking.iter().filter(|h| h.t < 1.0).all(|h| !h.unavoidable), "{:?}", r.hard_braking);
    // Two cars standing side by side across both lanes 15 m ahead of the ego's front: braking at
    // the comfort limit cannot stop short of them, so the hard braking for them is forced.
    let sc = both_lanes_blocked();
    let (r, _) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
    let forced: Vec<_> = r.hard_braking.iter().filter(|h| h.unavoidable).collect();
    assert!(!forced.is_empty(), "{:?}", r.hard_braking);
    for h in &forced {
        let t = h.threat.as_ref().unwrap();
        assert!(t.agent.starts_with("stopped") && t.ttc < 5.0 && t.required_decel.is_none_or(|a| a > -limit), "{h:?}");
    }
    // A run without hard braking lists none.
    let (r, _) = replay(&scenario("multi_lane"), &Config::default(), &ReplayOptions::default(), "t").unwrap();
    assert!(r.hard_braking.is_empty(), "{:?}", r.hard_braking);
}

#[test]
fn with_a_planned_deceleration_cap_only_the_safety_filter_brakes_beyond_it() {
    let limit = planner::sim::metrics::LON_ACCEL.0;
    let cfg = Config::default();
    assert_eq!(cfg.plan.max_planned_decel, 4.0, "the default caps the optimiser's braking");
    let mut uncapped = Config::default();
    uncapped.plan.max_planned_decel = 0.0;
    // The pedestrian: braked for beyond the comfort limit without the cap, gently with it.
    let sc = scenario("pedestrian_crosswalk");
    let (r, _) = replay(&sc, &uncapped, &ReplayOptions::default(), "t").unwrap();
    assert!(!r.hard_braking.is_empty());
    let (r, _) = replay(&sc, &cfg, &ReplayOptions::default(), "t").unwrap();
    assert!(r.hard_braking.is_empty() && r.collision.is_none(), "{:?} {:?}", r.hard_braking, r.collision);
    assert!(r.min_distance.value > 1.0, "{:?}", r.min_distance);
    // Two cars standing across both lanes 15 m ahead: the filter still brakes hard for them.
    let sc = both_lanes_blocked();
    let (r, trace) = replay(&sc, &cfg, &ReplayOptions::default(), "t").unwrap();
    assert!(r.collision.is_none(), "{:?}", r.collision);
    assert!(trace.steps.iter().any(|s| s.accel < limit), "{:?}", r.hard_braking);
    assert!(
        r.hard_braking.iter().any(|h| h.status == Some(planner::plan::PlanStatus::SafetyFilter)),
        "{:?}",
        r.hard_braking
    );
    // The report says why: the filter's note on each plan it replaced, at that replan's time.
    let filtered: Vec<_> =
        r.plan_notes.iter().filter(|n| n.status == planner::plan::PlanStatus::SafetyFilter).collect();
    assert!(!filtered.is_empty(), "{:?}", r.plan_notes);
    for n in &filtered {
        assert!(n.note.starts_with("safety filter: the plan touched agent stopped"), "{n:?}");
        assert!(trace.steps.iter().any(|s| s.replanned && s.t == n.t), "{n:?}");
    }
    // A run the planner had nothing to say about lists no notes.
    let (r, _) = replay(&scenario("multi_lane"), &Config::default(), &ReplayOptions::default(), "t").unwrap();
    assert!(r.plan_notes.is_empty(), "{:?}", r.plan_notes);
}

#[test]
fn the_ego_yields_to_the_pedestrian() {
    let sc = scenario("pedestrian_crosswalk");
    let (r, trace) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
    assert!(r.min_distance.value > 1.0, "{:?}", r.min_distance);
    // Speed drops before the crosswalk (x = 38 m at the footprint front).
    let front = |k: usize| trace.centre(k).x + 2.25;
    let before: Vec<f64> =
        (0..trace.steps.len()).filter(|&k| front(k) < 38.0).map(|k| trace.steps[k].state.v).collect();
    let min_before = before.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(min_before < 6.0, "min speed before the crosswalk {min_before}");
    // It is still short of the crosswalk while the walker is in its lane (until about 3.2 s).
    assert!((0..trace.steps.len()).filter(|&k| trace.steps[k].t <= 3.2).all(|k| front(k) < 38.0));
}

/// The cut-in road with two cars standing side by side across both lanes, 15 m ahead of the
/// ego's front: braking at the comfort limit cannot stop short of them.
fn both_lanes_blocked() -> planner::scene::Scenario {
    let mut sc = stopped_car_scenario();
    let front = sc.ego.start.pose.centre(&sc.ego.body).x + sc.ego.body.length / 2.0;
    let car = sc.agents[0].clone();
    sc.agents = [0.0, 3.5]
        .iter()
        .enumerate()
        .map(|(i, &y)| {
            let s = AgentState { pos: v2(front + 15.0 + car.length / 2.0, y), ..car.track.states[0] };
            Agent { id: format!("stopped {i}"), track: Track { states: vec![s] }, ..car.clone() }
        })
        .collect();
    sc
}

/// The cut-in road with only a car standing in the ego lane 60 m ahead.
fn stopped_car_scenario() -> planner::scene::Scenario {
    let mut sc = scenario("cut_in");
    let s = AgentState { t: 0.0, pos: v2(60.0, 0.0), yaw: 0.0, v: 0.0, vel: v2(0.0, 0.0), acc: 0.0 };
    sc.agents = vec![Agent {
        id: "stopped".into(),
        class: AgentClass::Car,
        length: 4.5,
        width: 1.8,
        track: Track { states: vec![s] },
        sizes: Vec::new(),
        shapes: Vec::new(),
    }];
    sc
}

#[test]
fn a_stopped_car_that_the_route_follower_hits_is_avoided() {
    let sc = stopped_car_scenario();
    // Following the route at the desired speed runs into it.
    let s = crate::common::Planning::of(sc.clone(), Config::default());
    let follow = s.planner.problem(&s.snapshot()).follow_route(SpeedTarget::Desired);
    let follow = s.planner.score(&s.snapshot(), &follow).plan;
    let car = Box2 { c: v2(60.0, 0.0), yaw: 0.0, length: 4.5, width: 1.8 };
    let body = sc.ego.body;
    let hits = follow
        .states
        .iter()
        .any(|x| overlaps(&Box2 { c: x.pose.centre(&body), yaw: x.pose.yaw, length: 4.5, width: 1.8 }, &car));
    assert!(hits, "the route follower reaches the stopped car");
    // The closed loop either stops behind it or passes it in the free left lane (centre line
    // y = 3.5 m), clear of it.
    let (r, trace) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
    assert!(r.collision.is_none(), "{:?}", r.collision);
    assert_eq!(r.offroad_time, 0.0);
    assert!(r.min_distance.value > 0.3, "{:?}", r.min_distance);
    let (last, front) = (trace.steps.last().unwrap(), trace.centre(trace.steps.len() - 1).x + 2.25);
    if front < 60.0 - 2.25 {
        assert!(last.state.v < 2.0, "stopped behind the car: {}", last.state.v);
    } else {
        for k in (0..trace.steps.len()).filter(|&k| (trace.centre(k).x - 60.0).abs() < 4.5) {
            let y = trace.centre(k).y;
            assert!(
                y > 1.8 + 0.3,
                "beside the car at x = {:.1} the ego is in the left lane: y = {y:.2}",
                trace.centre(k).x
            );
        }
    }
}

#[test]
fn reports_are_deterministic() {
    let sc = scenario("intersection_left_turn");
    let run = || {
        let (r, _) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
        serde_json::to_string(&r).unwrap()
    };
    assert_eq!(run(), run());
}

#[test]
fn reactive_agents_and_sparse_replanning_run() {
    let sc = scenario("cut_in");
    let opts = ReplayOptions { reactive: true, ..ReplayOptions::default() };
    let (r, _) = replay(&sc, &Config::default(), &opts, "t").unwrap();
    assert!(r.collision.is_none(), "{:?}", r.collision);
    let (r2, trace) = replay(
        &scenario("intersection_left_turn"),
        &Config::default(),
        &ReplayOptions { replan_every: Some(3), ..ReplayOptions::default() },
        "t",
    )
    .unwrap();
    assert_eq!(r2.replans, trace.steps.iter().filter(|s| s.replanned).count());
    assert_eq!(r2.replans, 30);
    assert!(r2.collision.is_none());
}

#[test]
fn a_plan_step_other_than_the_scenario_step_closes_the_loop() {
    // The scenario steps at 0.1 s; the MPC at 0.2 s over the same 5 s, replanning every 0.2 s: the
    // inputs between two plans are the plan's, held over each scenario step.
    let mut cfg = Config::default();
    cfg.plan.dt = 0.2;
    cfg.plan.steps = 25;
    let (r, trace) = replay(&scenario("cut_in"), &cfg, &ReplayOptions::default(), "x.toml").unwrap();
    assert!(r.collision.is_none(), "{:?}", r.collision);
    assert_eq!(r.replans, trace.steps.len().div_ceil(2) - if trace.steps.len() % 2 == 1 { 1 } else { 0 });
    // Between replans the applied input is the plan's first input: constant over 0.2 s.
    for w in trace.steps.windows(2) {
        if w[0].replanned && !w[1].replanned {
            assert!((w[0].accel - w[1].accel).abs() < 1e-9 || w[1].state.v < 1e-3, "{:?}", (w[0].accel, w[1].accel));
        }
    }
}

/// Every file under `dir` (relative path, bytes), timing files left out.
fn outputs(dir: &std::path::Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if !p.file_name().unwrap().to_string_lossy().starts_with("timing") {
                out.insert(p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

#[test]
fn a_batch_gives_the_same_files_on_one_and_two_threads() {
    // Each shipped scenario replayed twice (once per batch), on 1 and on 2 threads: every report,
    // log, picture and summary is byte-identical; only the timing files differ.
    let base = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("determinism");
    let _ = std::fs::remove_dir_all(&base);
    let run = |threads: &str| {
        let out = base.join(format!("threads-{threads}"));
        let r = std::process::Command::new(env!("CARGO_BIN_EXE_planner"))
            .args(["replay", "--scenarios", "scenarios", "--threads", threads, "--out"])
            .arg(&out)
            .current_dir(crate::common::root())
            .output()
            .unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
        outputs(&out)
    };
    let (one, two) = (run("1"), run("2"));
    assert!(one.len() >= 5 * 4 + 2, "{:?}", one.keys().collect::<Vec<_>>());
    assert_eq!(one.keys().collect::<Vec<_>>(), two.keys().collect::<Vec<_>>());
    for (name, bytes) in &one {
        assert!(bytes == &two[name], "{name} differs between the runs");
    }
}

#[test]
fn collisions_say_who_drove_into_whom() {
    use planner::contact::Box2;
    use planner::sim::metrics::CollisionKind::{self, AgentIntoEgo, AtStart, EgoIntoAgent};
    let v2 = |x: f64, y: f64| planner::geometry::Vec2::new(x, y);
    let car = |x: f64, y: f64, yaw: f64| Box2 { c: v2(x, y), yaw, length: 4.5, width: 1.8 };
    // The ego at the origin heading along x at 5 m/s (or turned `yaw`, with its velocity).
    // (step, ego yaw, agent box, lateral offset, speed, limit)
    let cases = [
        (3, 0.0, car(-4.4, 0.0, 0.0), 0.2, 5.0, 10.0, AgentIntoEgo), // rear-ended in lane
        (3, 0.0, car(0.0, 1.7, 0.1), 0.2, 5.0, 10.0, AgentIntoEgo),  // side-swiped by a lane changer
        (3, 0.0, car(4.4, 0.0, 0.0), 0.2, 5.0, 10.0, EgoIntoAgent),  // into the car ahead
        (3, 0.0, car(-4.4, 0.0, 0.0), 3.0, 5.0, 10.0, EgoIntoAgent), // out of its lane
        (3, 0.0, car(-4.4, 0.0, 0.0), 0.2, 15.0, 10.0, EgoIntoAgent), // too fast
        (0, 0.0, car(4.4, 0.0, 0.0), 0.2, 5.0, 10.0, AtStart),
        // Merging at 0.57 rad, front corner first, into the side of a bus whose centre is abeam
        // of the ego's: the centres' direction is square to the ego's heading, the normal of
        // the contact (the bus's side) is not.
        (3, -0.57, Box2 { c: v2(-1.8, -2.7), yaw: 0.0, length: 8.0, width: 2.1 }, 0.2, 5.0, 10.0, EgoIntoAgent),
        // Into the back of a car ahead that overlaps the ego's width by 0.2 m: the boxes overlap
        // least sideways (normal square to the heading), the centres' direction says who closed.
        (3, 0.0, car(4.2, 1.6, 0.0), 0.2, 10.0, 20.0, EgoIntoAgent),
    ];
    for (k, yaw, agent, offset, speed, limit, want) in cases {
        let ego = car(0.0, 0.0, yaw);
        let v = v2(yaw.cos(), yaw.sin()) * speed;
        assert_eq!(
            CollisionKind::classify(k, &ego, v, &agent, offset, speed, limit),
            want,
            "{agent:?} {offset} {speed}"
        );
    }
}

#[test]
fn the_ego_passes_through_a_small_timed_goal_box_off_the_lane_centre() {
    // The cut-in road without traffic; the goal is a 2.4 x 1.8 m box 1.2 m left of the lane
    // centre, turned 0.05 rad, to be passed between 4.5 and 5.5 s at 8 to 16 m/s with the heading
    // in [0, 0.1] (like the NGSIM goals: the recorded vehicle's box mid-lane-change). The lane
    // centre misses it by 0.3 m more than its half-width; the bent reference and the goal
    // emphasis put the footprint centre inside it while the window is open.
    use planner::geometry::{box_corners, Polygon};
    use planner::scene::{Goal, GoalShape, GoalState};
    let mut sc = scenario("cut_in");
    sc.agents.clear();
    let place = GoalState {
        shapes: vec![GoalShape::Polygon(Polygon::new(box_corners(v2(65.0, 1.2), 0.05, 2.4, 1.8).to_vec()))],
        lanes: vec![],
        time: Some([4.5, 5.5]),
        speed: Some([8.0, 16.0]),
        yaw: Some([0.0, 0.1]),
    };
    let e = &mut sc.ego;
    e.goal_station = planner::routing::goal_station(&sc.map, &e.route, &e.reference, &place);
    e.goal_exit = planner::routing::goal_exit(&e.reference, &place);
    e.goal = Some(Goal { states: vec![place] });
    e.goal_target = 0;
    let (r, trace) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
    let reached = r.goal.as_ref().map(|g| (g.reached, g.t));
    assert!(matches!(reached, Some((true, Some(t))) if (4.5..=5.5).contains(&t)), "{reached:?}");
    // Before the approach the ego kept its lane.
    assert!(trace.steps.iter().take(10).all(|s| s.state.pose.rear_axle.y.abs() < 0.2));
}

#[test]
fn the_ego_keeps_each_lanes_speed_limit_along_its_route() {
    // Three lanes in a row: a without a limit (the ego's desired 12 m/s holds), b limited to
    // 6 m/s, c without a limit of its own (b's limit holds on: a limit holds until another is
    // set), d limited to 9 m/s.
    let text = r#"name = "limits"
duration = 45.0
[[map.lanes]]
id = "a"
centerline = [[0.0, 0.0], [100.0, 0.0]]
width = 3.5
successors = ["b"]
[[map.lanes]]
id = "b"
centerline = [[100.0, 0.0], [160.0, 0.0]]
width = 3.5
speed_limit = 6.0
successors = ["c"]
[[map.lanes]]
id = "c"
centerline = [[160.0, 0.0], [220.0, 0.0]]
width = 3.5
successors = ["d"]
[[map.lanes]]
id = "d"
centerline = [[220.0, 0.0], [500.0, 0.0]]
width = 3.5
speed_limit = 9.0
[ego]
x = 5.0
y = 0.0
yaw = 0.0
v = 12.0
length = 4.5
width = 1.8
wheelbase = 2.7
desired_speed = 12.0
"#;
    let sc = planner::io::scenario::parse("limits.toml", text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sc.ego.speed_limits.len(), 2, "{:?}", sc.ego.speed_limits);
    let (r, trace) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
    assert!(r.collision.is_none() && r.offroad_time == 0.0);
    let speeds = |lo: f64, hi: f64| -> Vec<f64> {
        (0..trace.steps.len())
            .filter(|&k| (lo..hi).contains(&trace.centre(k).x))
            .map(|k| trace.steps[k].state.v)
            .collect()
    };
    let max = |v: &[f64]| v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    // At the desired speed on a, slowed to b's limit before entering it (the footprint front
    // reaches b 2.25 m before the centre does, the limit applies to the centre), within 5 % of the limit on b and c, then d's limit.
    assert!(max(&speeds(20.0, 40.0)) > 11.5, "{:?}", speeds(20.0, 40.0));
    assert!(max(&speeds(100.5, 220.0)) <= 6.0 * 1.05, "{:?}", speeds(100.5, 220.0));
    let on_d = speeds(250.0, 330.0);
    assert!(!on_d.is_empty() && on_d.iter().all(|v| (v - 9.0).abs() < 0.3), "{on_d:?}");
}

#[test]
fn a_road_ending_past_the_goal_binds_only_once_no_goal_lies_ahead() {
    // The lane ends 25 m past a goal box that wants 10 to 14 m/s (a recording's edge, as on
    // USA_US101-24_1). A stop at the lane's end would cap the speed at the box's far side at
    // sqrt(2 x 1.5 x 25) = 8.7 m/s; the run ends at the goal, so the end binds (the speed falls
    // to a stop, the corridor closes) only once the ego is past the goal.
    use planner::plan::model::Input;
    use planner::plan::{Perception, Planner, Snapshot};
    let goal = "[ego.goal]
polygons = [[[100.0, -1.75], [110.0, -1.75], [110.0, 1.75], [100.0, 1.75]]]
time = [7.0, 10.0]
speed = [10.0, 14.0]";
    let sc = one_lane(12.0, 135.0, 5.0, 12.0, goal);
    let cfg = Config::default();
    let perception = Perception::observe(&sc, &sc.agents, 0.0, &cfg, None);
    let planner = Planner::new(&sc.ego, &sc.map, &cfg);
    assert!(planner.profile().road_ends);
    let at = |x: f64| {
        let mut state = sc.ego.start;
        state.pose.rear_axle.x = x;
        Snapshot { t: 0.0, state, u_prev: Input::zeros(), perception: &perception }
    };
    let (before, past) = (at(50.0), at(112.0));
    let (before, past) = (planner.problem(&before), planner.problem(&past));
    assert!(!before.road_closed && past.road_closed);
    // At the goal box's far side (station 110 of the reference from x = 0) the speed cap is the
    // curves' (none on a straight lane) before the goal, the stop's after it.
    let cap = |closed: bool| planner.profile().speed_cap(108.0, closed);
    assert!(cap(false).is_infinite() && cap(true) < 9.5, "{} {}", cap(false), cap(true));
}

#[test]
fn a_route_reaches_as_far_as_the_run_can_drive() {
    // The goal is on the first lane; the ego can drive 40 s x 12 m/s = 480 m, so the route goes
    // on over b and into c (the 150 m beyond the goal lane that used to end it stop within b,
    // and an ego past a missed goal ran off the end of its route).
    let text = r#"name = "reach"
duration = 40.0
[[map.lanes]]
id = "a"
centerline = [[0.0, 0.0], [100.0, 0.0]]
width = 3.5
successors = ["b"]
[[map.lanes]]
id = "b"
centerline = [[100.0, 0.0], [400.0, 0.0]]
width = 3.5
successors = ["c"]
[[map.lanes]]
id = "c"
centerline = [[400.0, 0.0], [1000.0, 0.0]]
width = 3.5
[ego]
x = 5.0
y = 0.0
yaw = 0.0
v = 12.0
length = 4.5
width = 1.8
wheelbase = 2.7
desired_speed = 12.0
[ego.goal]
polygons = [[[40.0, -1.75], [60.0, -1.75], [60.0, 1.75], [40.0, 1.75]]]
"#;
    let sc = planner::io::scenario::parse("reach.toml", text).unwrap_or_else(|e| panic!("{e}"));
    let ids: Vec<&str> = sc.ego.route.iter().map(|&i| sc.map.lanes[i].id.as_str()).collect();
    assert_eq!(ids, ["a", "b", "c"]);
    assert!(sc.ego.reference.length() >= 480.0, "{}", sc.ego.reference.length());
}

#[test]
fn a_timed_goal_out_of_comfortable_reach_is_reached_with_the_goal_acceleration() {
    // From 5 m/s the goal box 55 to 65 m ahead is open from 3 to 4 s, no speed limit is set.
    // At the comfortable 2.5 m/s^2 the ego covers 5 x 4 + 1.25 x 16 = 40 m by the window's end:
    // out of reach. The plan's acceleration bound rises to `goal_max_accel` (6 m/s^2 covers 68 m)
    // while the goal is out of reach at `max_accel` and within reach at `goal_max_accel`, and
    // falls back once it is not; the vehicle's power (`max_accel_power`) bounds it above 14 m/s.
    use planner::plan::model::Input;
    use planner::plan::{Perception, Planner, Snapshot};
    let goal = "[ego.goal]
polygons = [[[65.0, -1.75], [75.0, -1.75], [75.0, 1.75], [65.0, 1.75]]]
time = [3.0, 4.0]";
    let sc = one_lane(6.0, 300.0, 10.0, 5.0, goal);
    let cfg = Config::default();
    let perception = Perception::observe(&sc, &sc.agents, 0.0, &cfg, None);
    let planner = Planner::new(&sc.ego, &sc.map, &cfg);
    let bound = |t: f64, x: f64, v: f64| {
        let mut state = sc.ego.start;
        (state.pose.rear_axle.x, state.v) = (x, v);
        planner.problem(&Snapshot { t, state, u_prev: Input::zeros(), perception: &perception }).vehicle.max_accel
    };
    assert_eq!(bound(0.0, 8.0, 5.0), 6.0, "out of reach at 2.5 m/s^2");
    assert_eq!(bound(1.0, 30.0, 18.0), 2.5, "within reach: the comfortable bound");
    assert_eq!(bound(5.0, 30.0, 5.0), 2.5, "the window has closed");
    assert_eq!(bound(2.0, 8.0, 5.0), 2.5, "out of reach even at 6 m/s^2 (22 m in the 2 s left): not hurried");
    let reached = |cfg: &Config| {
        let (r, trace) = replay(&sc, cfg, &ReplayOptions::default(), "t").unwrap();
        let top = trace.steps.iter().map(|s| s.accel).fold(f64::NEG_INFINITY, f64::max);
        // Within the vehicle's power: the acceleration times the speed at each step's end.
        let power = cfg.vehicle.max_accel_power;
        assert!(trace.steps.iter().all(|s| s.accel * (s.state.v + s.accel * 0.1) <= power + 1e-9));
        (r.goal.is_some_and(|g| g.reached), top)
    };
    let (yes, top) = reached(&cfg);
    assert!(yes && top > 2.5 && top <= 6.0 + 1e-9, "{yes} {top}");
    let mut off = Config::default();
    off.vehicle.goal_max_accel = off.vehicle.max_accel;
    let (no, top) = reached(&off);
    assert!(!no && top <= 2.5 + 1e-9, "{no} {top}");
}

#[test]
fn a_run_ends_where_the_ego_stands_at_the_end_of_its_road() {
    // A 120 m lane that ends (a recording's edge) and no goal: the ego stops at the lane's end
    // and its run ends there, well before the scenario's 30 s.
    let sc = one_lane(30.0, 120.0, 10.0, 10.0, "");
    let (_, trace) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
    let last = trace.steps.last().unwrap();
    assert!(last.t < 20.0 && last.state.v < 0.1, "{} {}", last.t, last.state.v);
    let front = last.state.pose.centre(&sc.ego.body).x + 0.5 * sc.ego.body.length;
    assert!((114.0..=120.0).contains(&front), "{front}");
    assert!(last.plan_notes.iter().any(|n| n.contains("road ends")), "{:?}", last.plan_notes);
    // With a goal ahead (a stop in the lane's last metres, from 25 s) it waits there instead.
    let ahead =
        "[ego.goal]\npolygons = [[[110.0, -1.75], [119.0, -1.75], [119.0, 1.75], [110.0, 1.75]]]\ntime = [25.0, 30.0]";
    let sc = one_lane(30.0, 120.0, 10.0, 10.0, ahead);
    let (r, trace) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
    assert!(r.goal.is_some_and(|g| g.reached) && trace.steps.last().unwrap().t >= 25.0);
}

/// A scenario on one straight lane from x = 0 to `length`, without agents: the ego (4.5 x 1.8 m)
/// at `x` on its centre at speed `v`, which is also its desired speed, then `goal` (TOML, may
/// be empty).
fn one_lane(duration: f64, length: f64, x: f64, v: f64, goal: &str) -> planner::scene::Scenario {
    let text = format!(
        r#"name = "lane"
duration = {duration:?}
[[map.lanes]]
id = "a"
centerline = [[0.0, 0.0], [{length:?}, 0.0]]
width = 3.5
[ego]
x = {x:?}
y = 0.0
yaw = 0.0
v = {v:?}
length = 4.5
width = 1.8
wheelbase = 2.7
desired_speed = {v:?}
{goal}
"#
    );
    planner::io::scenario::parse("lane.toml", &text).unwrap_or_else(|e| panic!("{e}"))
}
