//! The closed loop: every shipped scenario without collision or leaving the road; yielding in the
//! cut-in and pedestrian cases; a stopped car that the route follower would hit; deterministic
//! reports; the output files.

use planner::config::Config;
use planner::geometry::v2;
use planner::plan::setup::Setup;
use planner::plan::SpeedTarget;
use planner::scene::{Agent, AgentClass, AgentState, Track};
use planner::sim::contact::{overlaps, Box2};
use planner::sim::{replay, ReplayOptions};

use crate::common::{files, scenario};

#[test]
fn every_shipped_scenario_closes_the_loop_safely() {
    for f in files("scenarios", "toml") {
        let sc = planner::io::scenario::load(&f).unwrap();
        let (r, trace) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
        assert!(r.collision.is_none(), "{}: {:?}", sc.name, r.collision);
        assert_eq!(r.offroad_time, 0.0, "{}: left the drivable area", sc.name);
        assert!(r.min_distance.value > 0.3, "{}: min distance {}", sc.name, r.min_distance.value);
        assert!(r.progress > 20.0, "{}: progress {}", sc.name, r.progress);
        assert_eq!(trace.steps.len(), r.steps + 1);
        assert_eq!(r.fallbacks, 0);
    }
}

#[test]
fn the_ego_yields_to_the_cut_in() {
    let sc = scenario("cut_in");
    let (r, trace) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
    assert!(r.min_distance.value > 1.0, "{:?}", r.min_distance);
    // The cutter merges between 0.8 s and 2.3 s: the ego has slowed well below its 13 m/s by then.
    let v_at_merge = trace.steps.iter().filter(|s| s.t <= 2.3).map(|s| s.v).fold(f64::INFINITY, f64::min);
    assert!(v_at_merge < 10.0, "{v_at_merge}");
}

#[test]
fn the_ego_yields_to_the_pedestrian() {
    let sc = scenario("pedestrian_crosswalk");
    let (r, trace) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
    assert!(r.min_distance.value > 1.0, "{:?}", r.min_distance);
    // Speed drops before the crosswalk (x = 38 m at the footprint front).
    let before: Vec<f64> = trace.steps.iter().filter(|s| s.x + 2.25 < 38.0).map(|s| s.v).collect();
    let min_before = before.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(min_before < 6.0, "min speed before the crosswalk {min_before}");
    // It is still short of the crosswalk while the walker is in its lane (until about 3.2 s).
    assert!(trace.steps.iter().filter(|s| s.t <= 3.2).all(|s| s.x + 2.25 < 38.0));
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
    }];
    sc
}

#[test]
fn a_stopped_car_that_the_route_follower_hits_is_avoided() {
    let sc = stopped_car_scenario();
    // Following the route at the desired speed runs into it.
    let setup = Setup::new(sc.clone(), Config::default());
    let problem = setup.problem();
    let follow = problem.assess(problem.follow_route(SpeedTarget::Desired));
    let car = Box2 { c: v2(60.0, 0.0), yaw: 0.0, length: 4.5, width: 1.8 };
    let hits = follow.states.iter().any(|x| {
        overlaps(&Box2 { c: setup.footprint.center(x[0], x[1], x[2]), yaw: x[2], length: 4.5, width: 1.8 }, &car)
    });
    assert!(hits, "the route follower reaches the stopped car");
    // The closed loop stops behind it.
    let (r, trace) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
    assert!(r.collision.is_none(), "{:?}", r.collision);
    assert!(r.min_distance.value > 0.3, "{:?}", r.min_distance);
    let last = trace.steps.last().unwrap();
    assert!(last.x + 2.25 < 60.0 - 2.25, "the ego stays behind the car: front at {}", last.x + 2.25);
    assert!(last.v < 2.0, "and has all but stopped: {}", last.v);
}

#[test]
fn reports_are_deterministic_apart_from_wall_clock() {
    let sc = scenario("intersection_left_turn");
    let run = || {
        let (r, _) = replay(&sc, &Config::default(), &ReplayOptions::default(), "t").unwrap();
        let mut v = serde_json::to_value(&r).unwrap();
        v.as_object_mut().unwrap().remove("wall_clock");
        serde_json::to_string(&v).unwrap()
    };
    assert_eq!(run(), run());
}

#[test]
fn reactive_agents_and_sparse_replanning_run() {
    let sc = scenario("cut_in");
    let (r, _) = replay(&sc, &Config::default(), &ReplayOptions { replan_every: 1, reactive: true }, "t").unwrap();
    assert!(r.collision.is_none(), "{:?}", r.collision);
    let (r2, trace) = replay(
        &scenario("intersection_left_turn"),
        &Config::default(),
        &ReplayOptions { replan_every: 3, reactive: false },
        "t",
    )
    .unwrap();
    assert_eq!(r2.replans, trace.steps.iter().filter(|s| s.replanned).count());
    assert_eq!(r2.replans, 30);
    assert!(r2.collision.is_none());
}

#[test]
fn mismatched_time_steps_are_rejected() {
    let mut cfg = Config::default();
    cfg.plan.dt = 0.2;
    let e = replay(&scenario("cut_in"), &cfg, &ReplayOptions::default(), "x.toml").unwrap_err();
    assert!(e.to_string().contains("plan.dt"), "{e}");
}
