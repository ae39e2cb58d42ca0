//! Scenario and config files: every shipped file parses, bad input is rejected with a message
//! naming the file, line, column and field.

use planner::config::{Config, DEFAULT_TOML};
use planner::geometry::v2;
use planner::io::scenario;

use crate::common::{files, path_str};

#[test]
fn every_shipped_scenario_parses() {
    let all = files("scenarios", "toml");
    assert!(all.len() >= 5, "expected the five documented scenarios");
    for f in all {
        let s = scenario::load(&f).unwrap_or_else(|e| panic!("{e}"));
        assert!(!s.name.is_empty());
        assert!(!s.ego.route.is_empty(), "{}: ego has a route", path_str(&f));
    }
}

#[test]
fn every_shipped_config_parses() {
    for f in files("configs", "toml") {
        Config::load(&f).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn default_config_file_equals_the_built_in_defaults() {
    assert_eq!(Config::parse("configs/default.toml", DEFAULT_TOML).unwrap(), Config::default());
}

const GOOD: &str = r#"name = "t"
duration = 5.0

[[map.lanes]]
id = "a"
centerline = [[0.0, 0.0], [100.0, 0.0]]
width = 3.5

[[agents]]
id = "car1"
class = "car"
track = [ { t = 0.0, x = 10.0, y = 0.0, yaw = 0.0, v = 5.0 }, { t = 1.0, x = 15.0, y = 0.0 } ]

[ego]
x = 0.0
y = 0.0
yaw = 0.0
v = 5.0
length = 4.5
width = 1.8
wheelbase = 2.7
desired_speed = 10.0
"#;

/// Parses `GOOD` with `from` replaced by `to` and returns the error text.
fn error_of(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "test bug: `{from}` not in the template");
    let text = GOOD.replacen(from, to, 1);
    match scenario::parse("bad.toml", &text) {
        Ok(_) => panic!("expected an error after replacing `{from}` with `{to}`"),
        Err(e) => e.to_string(),
    }
}

fn assert_names(msg: &str, line: usize, field: &str) {
    assert!(msg.starts_with(&format!("bad.toml:{line}:")), "position missing in: {msg}");
    assert!(msg.contains(field), "field `{field}` missing in: {msg}");
    assert!(!msg.contains('\n'), "one line: {msg}");
}

#[test]
fn the_template_is_valid() {
    let s = scenario::parse("good.toml", GOOD).unwrap();
    assert_eq!(s.agents.len(), 1);
    // Derived speed at the second keyframe: 5 m in 1 s.
    assert!((s.agents[0].track.states[1].v - 5.0).abs() < 1e-12);
}

#[test]
fn unknown_key_is_rejected() {
    let m = error_of("width = 3.5", "width = 3.5\ncolour = \"red\"");
    assert_names(&m, 8, "colour");
}

#[test]
fn non_finite_number_is_rejected() {
    let m = error_of("v = 5.0\nlength", "v = nan\nlength");
    assert_names(&m, 18, "ego.v");
    assert!(m.contains("finite"));
    let m = error_of("x = 10.0", "x = inf");
    assert_names(&m, 12, "agents[0].track[0].x");
}

#[test]
fn degenerate_polyline_is_rejected() {
    let m = error_of("[[0.0, 0.0], [100.0, 0.0]]", "[[1.0, 1.0], [1.0, 1.0]]");
    assert_names(&m, 6, "map.lanes[0].centerline");
    assert!(m.contains("2 distinct points"));
}

#[test]
fn duplicate_ids_are_rejected() {
    let dup = GOOD.replace(
        "[ego]",
        "[[agents]]\nid = \"car1\"\nclass = \"truck\"\ntrack = [ { t = 0.0, x = 50.0, y = 0.0, yaw = 0.0 } ]\n\n[ego]",
    );
    let m = scenario::parse("bad.toml", &dup).unwrap_err().to_string();
    assert_names(&m, 15, "agents[1].id");
    assert!(m.contains("duplicate"));
    let m = error_of("[ego]", "[[map.lanes]]\nid = \"a\"\ncenterline = [[0.0, 5.0], [9.0, 5.0]]\nwidth = 3.0\n\n[ego]");
    assert!(m.contains("duplicate lane id"), "{m}");
}

#[test]
fn non_increasing_timestamps_are_rejected() {
    let m = error_of("{ t = 1.0, x = 15.0", "{ t = 0.0, x = 15.0");
    assert_names(&m, 12, "agents[0].track[1].t");
    assert!(m.contains("increasing"));
}

#[test]
fn negative_sizes_are_rejected() {
    let m = error_of("width = 3.5", "width = -3.5");
    assert_names(&m, 7, "map.lanes[0].width");
    let m = error_of("length = 4.5", "length = -1.0");
    assert_names(&m, 19, "ego.length");
    let m = error_of("class = \"car\"", "class = \"car\"\nlength = -2.0");
    assert_names(&m, 12, "agents[0].length");
}

#[test]
fn wrong_types_and_unknown_classes_are_rejected() {
    let m = error_of("class = \"car\"", "class = \"tram\"");
    assert_names(&m, 11, "agents[0].class");
    let m = error_of("duration = 5.0", "duration = \"long\"");
    assert_names(&m, 2, "duration");
}

#[test]
fn unknown_references_are_rejected() {
    let m = error_of("width = 3.5", "width = 3.5\nsuccessors = [\"nowhere\"]");
    assert_names(&m, 8, "map.lanes[0].successors[0]");
    let m = error_of("desired_speed = 10.0", "desired_speed = 10.0\nroute = [\"zz\"]");
    assert!(m.contains("ego.route[0]") && m.contains("unknown lane id"), "{m}");
}

#[test]
fn unreachable_goal_is_rejected() {
    let m = error_of("desired_speed = 10.0", "desired_speed = 10.0\ngoal = { x = 50.0, y = 40.0, radius = 2.0 }");
    assert!(m.contains("ego.goal") && m.contains("not reachable"), "{m}");
}

#[test]
fn syntax_errors_name_the_position() {
    let m = error_of("duration = 5.0", "duration = = 5.0");
    assert!(m.starts_with("bad.toml:2:"), "{m}");
}

#[test]
fn bad_config_values_are_rejected() {
    let e = Config::parse("c.toml", "[field.maf]\nq = -1.0\n").unwrap_err().to_string();
    assert!(e.starts_with("c.toml:2:") && e.contains("field.maf.q"), "{e}");
    let e = Config::parse("c.toml", "[field.vrf.pedestrian]\ngamma_v = 0.5\ndelta_v = 0.8\n").unwrap_err().to_string();
    assert!(e.contains("gamma_v > delta_v"), "{e}");
    let e = Config::parse("c.toml", "[grid]\nresolutoin = 1.0\n").unwrap_err().to_string();
    assert!(e.starts_with("c.toml:2:") && e.contains("resolutoin"), "{e}");
    // A partial config keeps the other defaults.
    let c = Config::parse("c.toml", "[field.ablation]\nno_rpf = true\n").unwrap();
    assert!(c.field.ablation.no_rpf);
    assert_eq!(c.field.maf, Config::default().field.maf);
}

#[test]
fn goal_regions_take_polygons_lanes_and_windows() {
    let text = GOOD.replacen(
        "desired_speed = 10.0",
        "desired_speed = 10.0\ngoal = { lanes = [\"a\"], polygons = [[[90.0, -1.0], [95.0, -1.0], [95.0, 1.0]]], \
         time = [4.0, 5.0], speed = [0.0, 6.0], yaw = [-0.2, 0.2] }",
        1,
    );
    let s = scenario::parse("goal.toml", &text).unwrap_or_else(|e| panic!("{e}"));
    let g = s.ego.target().unwrap();
    assert_eq!((g.shapes.len(), g.lanes.clone()), (2, vec![0]));
    assert!(g.reached(4.5, v2(50.0, 0.0), 0.1, 5.0));
    assert!(g.reached(4.5, v2(50.0, 0.0), 0.1 + std::f64::consts::TAU, 5.0), "heading modulo 2 pi");
    assert!(!g.reached(3.9, v2(50.0, 0.0), 0.1, 5.0), "too early");
    assert!(!g.reached(4.5, v2(50.0, 0.0), 0.3, 5.0), "heading outside");
    assert!(!g.reached(4.5, v2(50.0, 0.0), 0.1, 7.0), "too fast");
    assert!(!g.reached(4.5, v2(50.0, 5.0), 0.1, 5.0), "off the goal lane");
    // The goal lane is also where the route goes; before the window opens the ego waits inside
    // the region (stopped short of its exit), once it is open it drives on at the desired speed
    // (capped into the speed window).
    let (station, exit) = (s.ego.goal_station.unwrap(), s.ego.goal_exit.unwrap());
    assert!(exit > station + 10.0, "{station} {exit}");
    let target = |t: f64, at: f64| planner::plan::speed::speed_target(&s.ego, t, at);
    assert!(target(0.0, 0.0) > 0.0 && target(0.0, 0.0) <= 10.0);
    // A goal 90 m ahead open from 4 to 5 s: at the desired 10 m/s the ego would arrive after
    // it. No speed limit is set, so the target is the speed that arrives by the window's middle;
    // under a speed limit the limit holds.
    let far =
        "desired_speed = 10.0\ngoal = { polygons = [[[90.0, -1.0], [95.0, -1.0], [95.0, 1.0]]], time = [4.0, 5.0] }";
    let far = GOOD.replacen("desired_speed = 10.0", far, 1);
    let s = scenario::parse("far.toml", &far).unwrap_or_else(|e| panic!("{e}"));
    let station = s.ego.goal_station.unwrap();
    assert!(station > 85.0, "{station}");
    let v = planner::plan::speed::speed_target(&s.ego, 0.0, 0.0);
    assert!((v - station / 4.5).abs() < 1e-9, "{v} against {}", station / 4.5);
    let v = planner::plan::speed::speed_target(&s.ego, 1.0, 40.0);
    assert!((v - (station - 40.0) / 3.5).abs() < 1e-9, "{v}");
    let limited = scenario::parse("far.toml", &far.replacen("width = 3.5", "width = 3.5\nspeed_limit = 10.0", 1))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(planner::plan::speed::speed_target(&limited.ego, 0.0, 0.0), 10.0);
    assert_eq!(target(3.0, exit - 0.5), 0.0, "waits inside the region");
    assert!(target(4.5, exit - 0.5) > 0.0, "the window is open");
    // The speed window [0, 6] is aimed at 0.3 m/s inside its upper end, not at the edge.
    assert!((target(4.5, station) - 5.7).abs() < 1e-9, "{}", target(4.5, station));
    let m = error_of("desired_speed = 10.0", "desired_speed = 10.0\ngoal = { lanes = [\"a\"], time = [5.0, 4.0] }");
    assert!(m.contains("ego.goal.time") && m.contains("min <= max"), "{m}");
    let m = error_of("desired_speed = 10.0", "desired_speed = 10.0\ngoal = { x = 1.0, radius = 2.0 }");
    assert!(m.contains("ego.goal") && m.contains("x, y and radius together"), "{m}");
}

#[test]
fn rear_axle_offset_is_checked() {
    let m = error_of("wheelbase = 2.7", "wheelbase = 2.7\nrear_axle_offset = 3.0");
    assert!(m.contains("ego.rear_axle_offset") && m.contains("[0, length/2]"), "{m}");
}

#[test]
fn a_lane_speed_limit_is_checked() {
    let m = error_of("width = 3.5", "width = 3.5\nspeed_limit = -2.0");
    assert!(m.contains("map.lanes[0].speed_limit") && m.contains("speed limit"), "{m}");
}

#[test]
fn an_occupancys_shape_needs_three_points_and_coordinates_in_the_scene() {
    let m = error_of(
        "{ t = 1.0, x = 15.0, y = 0.0 }",
        "{ t = 1.0, x = 15.0, y = 0.0, shapes = [[[14.0, 0.0], [16.0, 0.0]]] }",
    );
    assert!(m.contains("agents[0].track[1].shapes[0]") && m.contains("3 points"), "{m}");
    let m = error_of(
        "{ t = 1.0, x = 15.0, y = 0.0 }",
        "{ t = 1.0, x = 15.0, y = 0.0, shapes = [[[14.0, 0.0], [16.0, 0.0], [1e9, 1.0]]] }",
    );
    assert!(m.contains("agents[0].track[1].shapes[0][2]"), "{m}");
    // A valid one is kept with its state.
    let ok = GOOD.replacen(
        "{ t = 1.0, x = 15.0, y = 0.0 }",
        "{ t = 1.0, x = 15.0, y = 0.0, shapes = [[[14.0, -1.0], [16.0, -1.0], [15.0, 1.0]]] }",
        1,
    );
    let s = scenario::parse("good.toml", &ok).unwrap();
    assert_eq!(s.agents[0].shapes_at(1.0).map(|p| p.len()), Some(1));
    assert_eq!(s.agents[0].shapes_at(0.0).map(|p| p.len()), None);
}
