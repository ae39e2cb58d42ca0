//! CommonRoad import, closed loop on the shipped NGSIM scenarios, and solution export checked by
//! the CommonRoad reference tools.

use std::path::{Path, PathBuf};
use std::process::Command;

use planner::config::{CommonRoadParams, Config};
use planner::io::scenario;
use planner::scene::AgentClass;
use planner::sim::{replay, ReplayOptions};

use crate::common::path_str;

/// The shipped CommonRoad scenarios, sorted.
fn shipped() -> Vec<PathBuf> {
    let dir = crate::common::root().join("../shared/data/commonroad");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "xml"))
        .collect();
    v.sort();
    assert_eq!(v.len(), 8, "expected the eight shipped scenarios");
    v
}

fn shipped_one(name: &str) -> PathBuf {
    shipped().into_iter().find(|p| p.file_stem().unwrap() == name).unwrap()
}

/// A corpus file and its scenario, loaded with the default CommonRoad settings (with the notes).
fn corpus(name: &str) -> (PathBuf, planner::scene::Scenario, Vec<String>) {
    let f = crate::common::root().join(format!("../shared/data/commonroad/corpus/{name}.xml"));
    let (s, notes) = scenario::load_with(&f, &CommonRoadParams::default()).unwrap_or_else(|e| panic!("{e}"));
    (f, s, notes)
}

fn temp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("commonroad-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Counts elements `<tag` (followed by a space or `>`) in XML text.
fn count(text: &str, tag: &str) -> usize {
    text.matches(&format!("<{tag} ")).count() + text.matches(&format!("<{tag}>")).count()
}

#[test]
fn all_shipped_scenarios_import_in_both_layouts() {
    let mut versions = std::collections::BTreeSet::new();
    for f in shipped() {
        let text = std::fs::read_to_string(&f).unwrap();
        let s = scenario::load(&f).unwrap_or_else(|e| panic!("{e}"));
        let info = s.commonroad.as_ref().expect("CommonRoad identity");
        versions.insert(info.version.clone());
        assert_eq!(info.benchmark_id, f.file_stem().unwrap().to_string_lossy());
        // Every lanelet a lane (lanelet refs inside goals and intersections are not lanelets).
        let lanelets = text.matches("<lanelet id=").count();
        assert_eq!(s.map.lanes.len(), lanelets, "{}", f.display());
        let obstacles = count(&text, "obstacle") + count(&text, "dynamicObstacle") + count(&text, "staticObstacle");
        assert_eq!(s.agents.len() + s.logged_ego.is_some() as usize, obstacles, "{}", f.display());
        assert!(s.agents.iter().all(|a| a.class == AgentClass::Car), "the NGSIM scenarios carry cars only");
        // The ego is the configured vehicle type 2 (BMW 320i) with its rear axle b behind the centre.
        let e = &s.ego;
        assert_eq!((e.body.length, e.body.width), (4.508, 1.61));
        assert!((e.body.rear_offset - 1.4227170936).abs() < 1e-12 && (e.body.wheelbase - 2.5789128).abs() < 1e-9);
        assert_eq!(e.max_steer_rate, Some(0.4));
        // Its KS model's power: above v_switch = 7.319 m/s it accelerates at most 11.5 x 7.319 / v.
        assert!(e.max_accel_power.is_some_and(|p| (p - 11.5 * 7.319).abs() < 1e-9));
        let goal = e.target().expect("every shipped problem has a goal");
        assert!(goal.time.is_some() && !goal.shapes.is_empty());
        assert!(!e.route.is_empty() && e.desired_speed > 0.0);
        // The route reaches a lane the goal lies on.
        let lanes = planner::routing::goal_lanes(&s.map, goal);
        assert!(
            e.route.iter().any(|l| lanes.contains(l)),
            "{}: route {:?} misses the goal lanes {lanes:?}",
            f.display(),
            e.route
        );
        // Lane links and neighbours as declared: the first lanelet with a successor keeps it.
        let l = &s.map.lanes[0];
        assert!(l.polygon.area() > 1.0 && l.width > 2.0 && l.width < 6.0);
    }
    assert_eq!(versions.into_iter().collect::<Vec<_>>(), ["2018b", "2020a"]);
}

#[test]
fn lanelet_links_neighbours_and_obstacle_states_are_read() {
    let s = scenario::load(&shipped_one("USA_US101-3_3_T-1")).unwrap();
    let idx = |id: &str| s.map.lane_index(id).unwrap();
    // <lanelet id="31">: successor 29, adjacentRight 33 (same direction).
    let l31 = &s.map.lanes[idx("31")];
    assert_eq!(l31.successors, vec![idx("29")]);
    let right = l31.right.unwrap();
    assert_eq!((right.lane, right.same_direction), (idx("33"), true));
    assert_eq!(s.map.lanes[idx("33")].left.map(|n| n.lane), Some(idx("31")));
    // The centreline runs in the bounds' point order (south-east here).
    let c = &l31.centerline;
    assert!(c.last().x > c.first().x && c.last().y < c.first().y);
    // <obstacle id="363">: rectangle 4.1148 x 2.4079, initial state at step 0, then step 1.
    let a = s.agents.iter().find(|a| a.id == "363").unwrap();
    assert_eq!((a.length, a.width), (4.1148, 2.4079));
    let s0 = a.track.states[0];
    assert_eq!((s0.t, s0.pos.x, s0.pos.y, s0.yaw, s0.v), (0.0, 20.3796, -18.5216, -0.7727, 10.6621));
    let s1 = a.track.states[1];
    assert!((s1.t - 0.1).abs() < 1e-12 && s1.pos.x == 21.1431);
    assert_eq!(s.dt, 0.1);
    assert!((s.duration - 3.1).abs() < 1e-9, "the recording ends at step 31");
    // The goal: lanelet 31 between steps 30 and 31, speed up to 8.6007.
    let g = s.ego.target().unwrap();
    assert_eq!(s.ego.goal.as_ref().unwrap().states.len(), 1);
    assert_eq!(g.lanes, vec![idx("31")]);
    assert_eq!(g.time, Some([3.0, 3.1]));
    assert_eq!(g.speed, Some([0.0, 8.6007]));
}

#[test]
fn imported_toml_loads_to_the_same_scenario() {
    for name in ["USA_US101-3_1_T-1", "USA_Lanker-1_3_T-1"] {
        let f = shipped_one(name);
        let (text, _) = scenario::commonroad_to_toml(&f, &CommonRoadParams::default()).unwrap();
        let from_toml = scenario::parse("imported.toml", &text).unwrap_or_else(|e| panic!("{e}"));
        let from_xml = scenario::load(&f).unwrap();
        assert_eq!(from_toml, from_xml, "{name}");
    }
}

#[test]
fn speed_limit_signs_hold_on_the_lanelets_that_carry_them() {
    // DEU_Flensburg-25_1: the ego starts on lanelet 231 (10 km/h sign), the route goes on through
    // 1350 (no sign) to 691 (50 km/h sign) and lanelets without signs.
    let f = crate::common::root().join("../shared/data/commonroad/corpus/DEU_Flensburg-25_1_T-1.xml");
    let s = scenario::load(&f).unwrap();
    let limits = &s.ego.speed_limits;
    assert_eq!(limits.len(), 2, "{limits:?}");
    assert!((limits[0].1 - 10.0 / 3.6).abs() < 1e-9 && limits[0].0 == 0.0, "{limits:?}");
    assert!((limits[1].1 - 50.0 / 3.6).abs() < 1e-9 && limits[1].0 > 10.0, "{limits:?}");
    let lane_691 = s.map.lanes.iter().find(|l| l.id == "691").unwrap();
    let entry = s.ego.reference.project(lane_691.centerline.first()).s;
    assert!((limits[1].0 - entry).abs() < 1.0, "{limits:?} {entry}");
    // Between the two signs the first holds, after the second the second.
    assert_eq!(s.ego.speed_limit_at(limits[1].0 - 1.0), Some(limits[0].1));
    assert_eq!(s.ego.cruise_at(limits[1].0 + 1.0), limits[1].1);
    // The limits survive the TOML export.
    let (text, _) = scenario::commonroad_to_toml(&f, &CommonRoadParams::default()).unwrap();
    assert_eq!(scenario::parse("imported.toml", &text).unwrap().ego.speed_limits, *limits);
}

#[test]
fn an_unusable_speed_limit_is_dropped_with_a_note() {
    let f = edited("USA_Lanker-1_1_T-1", "<speedLimit>13.4112</speedLimit>", "<speedLimit>-5</speedLimit>", "limit");
    let (s, notes) = scenario::load_with(&f, &CommonRoadParams::default()).unwrap_or_else(|e| panic!("{e}"));
    assert!(notes.iter().any(|n| n.contains("speed limit -5 m/s") && n.contains("ignored")), "{notes:?}");
    assert!(s.map.lanes.iter().all(|l| l.speed_limit.is_none_or(|v| v > 0.0)));
}

#[test]
fn the_route_starts_on_the_lanelet_under_the_initial_state() {
    // ZAM_Intersection-1_1: the ego starts on lanelet 16, which continues through the
    // intersection (14) into the goal lanelet 7 on the same line. Lane matching once measured the
    // offset from 7's centreline extended backwards (0.25 m) and routed from 7, 30 m ahead.
    let f = crate::common::root().join("../shared/data/commonroad/corpus/ZAM_Intersection-1_1_T-1.xml");
    let s = scenario::load(&f).unwrap();
    let ids: Vec<&str> = s.ego.route.iter().map(|&i| s.map.lanes[i].id.as_str()).collect();
    assert_eq!(ids[..3], ["16", "14", "7"], "{ids:?}");
    let start = s.ego.start.pose.centre(&s.ego.body);
    assert!(s.ego.reference.project(start).d.abs() < 0.5, "the reference passes under the start");
}

#[test]
fn vehicle_type_sets_the_ego() {
    let f = shipped_one("USA_US101-5_1_T-1");
    let (s, _) = scenario::load_with(&f, &CommonRoadParams { vehicle_type: 3, ..Default::default() }).unwrap();
    assert_eq!((s.ego.body.length, s.ego.body.width), (4.569, 1.844));
    assert!((s.ego.body.rear_offset - 1.3211363976).abs() < 1e-12);
}

/// A shipped file with the first occurrence of each `from` replaced, written to a temporary file.
fn edited_all(name: &str, edits: &[(&str, &str)], tag: &str) -> PathBuf {
    let mut text = std::fs::read_to_string(shipped_one(name)).unwrap();
    for (from, to) in edits {
        assert!(text.contains(from), "{from}");
        text = text.replacen(from, to, 1);
    }
    let dir = temp(tag);
    let p = dir.join(format!("{name}.xml"));
    std::fs::write(&p, text).unwrap();
    p
}

fn edited(name: &str, from: &str, to: &str, tag: &str) -> PathBuf {
    edited_all(name, &[(from, to)], tag)
}

const NO_LEFT_BOUND: [(&str, &str); 2] = [("<leftBound>", "<leftBoundary>"), ("</leftBound>", "</leftBoundary>")];

fn import_error(p: &Path) -> String {
    scenario::load(p).unwrap_err().to_string()
}

#[test]
fn bad_files_give_errors_that_name_the_element() {
    let name = "USA_US101-3_3_T-1";
    // Malformed XML: position of the parser error.
    let p = edited(name, "<lanelet id=\"31\">", "<lanelet id=\"31\">\n<broken", "malformed");
    let m = import_error(&p);
    assert!(m.contains("malformed XML") && m.contains(&format!("{name}.xml:")), "{m}");
    // A missing required element.
    let p = edited_all(name, &NO_LEFT_BOUND, "missing");
    let m = import_error(&p);
    assert!(m.contains("element <lanelet id=\"31\">") && m.contains("expected a <leftBound> element"), "{m}");
    // A polygon without its points.
    let p = edited_all(
        name,
        &[("<rectangle>\n        <length>4.1148", "<polygon>\n        <length>4.1148"), ("</rectangle>", "</polygon>")],
        "shape",
    );
    let m = import_error(&p);
    assert!(m.contains("<obstacle id=\"363\">/<shape>/<polygon>") && m.contains("at least 3 points"), "{m}");
    // Quirks real files carry are repaired with a note: an obstacle type CommonRoad defines but
    // we have no class for (a train moves like a bus), a reference to a missing lanelet.
    let notes_of = |p: &Path| scenario::load_with(p, &CommonRoadParams::default()).unwrap_or_else(|e| panic!("{e}")).1;
    let p = edited(name, "<type>car</type>", "<type>train</type>", "type");
    let (s, _) = scenario::load_with(&p, &CommonRoadParams::default()).unwrap();
    assert!(s.agents.iter().any(|a| a.class == AgentClass::Bus), "the train is kept");
    let p = edited(name, "<successor ref=\"29\"/>", "<successor ref=\"2900\"/>", "ref");
    assert!(notes_of(&p).iter().any(|n| n.contains("2900")), "{:?}", notes_of(&p));
    // A number that is not one.
    let p = edited(name, "<x>20.3796</x>", "<x>twenty</x>", "number");
    let m = import_error(&p);
    assert!(m.contains("<obstacle id=\"363\">/<initialState>/<position>/<point>/<x>") && m.contains("`twenty`"), "{m}");
}

#[test]
fn bad_file_exits_2_from_the_command_line() {
    let p = edited_all("USA_US101-3_3_T-1", &NO_LEFT_BOUND, "cli-bad");
    let out = Command::new(env!("CARGO_BIN_EXE_planner"))
        .args(["import", "commonroad", &path_str(&p), "--out", &path_str(&p.with_extension("toml"))])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("<lanelet id=\"31\">") && err.lines().count() == 1, "{err}");
}

#[test]
fn import_command_writes_toml_that_plans() {
    let dir = temp("cli-import");
    let out = dir.join("us101.toml");
    let f = shipped_one("USA_US101-3_3_T-1");
    let st = Command::new(env!("CARGO_BIN_EXE_planner"))
        .args(["import", "commonroad", &path_str(&f), "--out", &path_str(&out)])
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.starts_with("# Imported from") && text.contains("[commonroad]"));
    let st = Command::new(env!("CARGO_BIN_EXE_planner"))
        .args(["--scenario", &path_str(&out), "--out", &path_str(&dir.join("plan"))])
        .status()
        .unwrap();
    assert!(st.success());
    assert!(dir.join("plan/plan.json").exists());
}

#[test]
fn an_obstacle_at_the_ego_pose_is_the_logged_ego() {
    // Put obstacle 363 of US101-3_3 at the ego's initial pose (0, 0, -0.72).
    let name = "USA_US101-3_3_T-1";
    let from = "<x>20.3796</x>\n          <y>-18.5216</y>\n        </point>\n      </position>\n      <orientation>\n        <exact>-0.7727</exact>";
    let to = "<x>0.0</x>\n          <y>0.0</y>\n        </point>\n      </position>\n      <orientation>\n        <exact>-0.7200</exact>";
    let p = edited(name, from, to, "logged");
    let s = scenario::load(&p).unwrap();
    let logged = s.logged_ego.as_ref().expect("logged ego found");
    assert_eq!(logged.id, "363");
    assert!(s.agents.iter().all(|a| a.id != "363"), "the logged ego is not traffic");
    let (report, _) = replay(&s, &Config::default(), &ReplayOptions::default(), "logged").unwrap();
    assert!(report.collision.is_none(), "{:?}", report.collision);
    assert!(report.progress_ratio.is_some_and(|r| r > 0.0), "{:?}", report.progress_ratio);
}

#[test]
fn an_occupancy_set_gives_each_state_its_own_box() {
    // USA_US101-1_1_S-1: obstacle 484 is a 5.18 x 1.49 m car at step 0 and then a set-based
    // prediction whose occupancies grow with the time ahead. One box covering all of them made
    // the ego touch it at 0.1 s, where the occupancy of that step is still 1 m away (CommonRoad's
    // checker accepts the solution).
    let (f, s, _) = corpus("USA_US101-1_1_S-1");
    let a = s.agents.iter().find(|a| a.id == "484").unwrap();
    assert_eq!(a.sizes.len(), a.track.states.len());
    let (l0, w0) = a.size_at(0.0);
    assert!((l0 - 5.1816).abs() < 1e-9 && (w0 - 1.4935).abs() < 1e-9, "{l0} {w0}");
    let (l1, _) = a.size_at(0.1);
    assert!(l1 > l0 + 1.0 && l1 < a.length, "{l1} against the covering {}", a.length);
    let (report, _) = replay(&s, &Config::default(), &ReplayOptions::default(), &path_str(&f)).unwrap();
    assert!(report.collision.is_none(), "{:?}", report.collision);
}

#[test]
fn tracks_end_before_a_gap_no_obstacle_of_their_class_could_bridge() {
    // DEU_Ffb-1_208 (PedSim): pedestrians recorded at 1.2 m/s are given at steps 0 and 1 and then
    // at step 20, up to 190 m away; interpolated, they crossed the map at up to 155 m/s.
    let (_, s, notes) = corpus("DEU_Ffb-1_208_P--4639");
    let note: Vec<_> = notes.iter().filter(|n| n.contains("gap in the time steps")).collect();
    assert!(note.len() == 1 && note[0].contains("more"), "one note for all of them: {notes:?}");
    let walkers: Vec<_> = s.agents.iter().filter(|a| a.class == AgentClass::Pedestrian).collect();
    assert!(walkers.len() > 100, "{}", walkers.len());
    for a in &walkers {
        for w in a.track.states.windows(2) {
            let v = (w[1].pos - w[0].pos).norm() / (w[1].t - w[0].t);
            assert!(v <= 12.0, "pedestrian {} at {v:.1} m/s from {:.1} s", a.id, w[0].t);
        }
    }
    let p = walkers.iter().find(|a| a.id == "249726").expect("the pedestrian the ego met");
    assert!(p.track.state_at(0.1).is_some() && p.track.state_at(0.5).is_none(), "its track ends at step 1");
    // The scenario still runs to the end of its goal's time window, 5 s.
    assert!((s.duration - 5.0).abs() < 1e-9, "{}", s.duration);
}

#[test]
fn a_dynamic_obstacle_without_trajectory_is_present_for_one_step() {
    let s = scenario::load(&shipped_one("USA_US101-3_1_T-1")).unwrap();
    let short: Vec<_> = s.agents.iter().filter(|a| a.track.states.len() == 2).collect();
    assert_eq!(short.len(), 1);
    let a = short[0];
    assert!((a.track.end() - 0.1).abs() < 1e-12);
    assert!(a.track.state_at(0.5).is_none(), "gone after its only step");
}

/// The Python interpreter with the CommonRoad reference tools (`PLANNER_COMMONROAD_PYTHON`, else
/// `target/commonroad-venv`, made here from tests/commonroad/requirements.txt).
fn reference_python() -> PathBuf {
    crate::common::venv("commonroad", "PLANNER_COMMONROAD_PYTHON")
}

#[test]
fn closed_loop_solutions_pass_the_commonroad_reference_checks() {
    let python = reference_python();
    let dir = temp("solutions");
    let cfg = Config::default();
    let mut args = vec![crate::common::root().join("tests/commonroad/check_solutions.py").display().to_string()];
    let mut reached = Vec::new();
    for f in shipped() {
        let s = scenario::load(&f).unwrap();
        let (report, trace) = replay(&s, &cfg, &ReplayOptions::default(), &path_str(&f)).unwrap();
        assert!(report.collision.is_none(), "{}: {:?}", s.name, report.collision);
        // The run ends at the goal or at the end of the recording.
        let end = report.goal.as_ref().and_then(|g| g.t).unwrap_or(s.duration);
        assert!((report.duration - end).abs() < 1e-6, "{}: ran {} s, expected {end} s", s.name, report.duration);
        reached.push(report.goal.as_ref().is_some_and(|g| g.reached));
        let sol = dir.join(format!("{}.xml", s.name));
        std::fs::write(
            &sol,
            planner::io::solution::write(
                &s,
                &[planner::io::solution::ProblemSolution {
                    planning_problem_id: s.commonroad.as_ref().unwrap().planning_problem_id,
                    body: &s.ego.body,
                    states: trace.steps.iter().map(|l| (l.t, l.state)).collect(),
                }],
                &cfg.commonroad,
            )
            .unwrap(),
        )
        .unwrap();
        args.push(path_str(&f));
        args.push(path_str(&sol));
        if let Some(l) = &s.logged_ego {
            args.extend(["--ignore-obstacle".into(), format!("{}:{}", s.name, l.id)]);
        }
    }
    let out = Command::new(&python).args(&args).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 8, "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    let mut off_road = Vec::new();
    for (l, reached) in lines.into_iter().zip(reached) {
        // Our own reading of the line: the checks must have returned, not raised.
        assert!(l.contains("\"starts_at_correct_state\": true"), "{l}");
        assert!(l.contains("\"solution_feasible\": true"), "{l}");
        assert!(l.contains("\"obstacle_collision\": false"), "{l}");
        if !l.contains("\"boundary_collision\": false") {
            off_road.push(l.to_string());
        }
        // Our goal report agrees with the reference tools'.
        assert_eq!(l.contains("\"goal_reached\": true"), reached, "{l}");
    }
    // Every one inside the road boundary (US101-4_1 touched it, weaving into a goal box at the
    // road edge, until the corridor held the footprint's corners and outweighed the keep-out).
    assert!(off_road.is_empty(), "{off_road:?}");
}

#[test]
fn static_obstacles_and_circles_in_both_layouts() {
    // 2020a: <staticObstacle> with a circle shape.
    let p = edited_all(
        "USA_Peach-4_8_T-1",
        &[
            ("<dynamicObstacle id=\"507\">", "<staticObstacle id=\"507\">"),
            (
                "<rectangle>\n        <length>4.572</length>\n        <width>2.0422</width>\n      </rectangle>",
                "<circle>\n        <radius>1.2</radius>\n      </circle>",
            ),
            ("</dynamicObstacle>", "</staticObstacle>"),
        ],
        "static-2020a",
    );
    let s = scenario::load(&p).unwrap_or_else(|e| panic!("{e}"));
    let a = s.agents.iter().find(|a| a.id == "507").unwrap();
    assert_eq!((a.length, a.width), (2.4, 2.4));
    assert_eq!(a.track.states.len(), 1, "a static obstacle is one state");
    assert!(a.track.state_at(5.0).is_some_and(|st| st.v == 0.0), "present, standing, all the time");
    // 2018b: <role>static</role>.
    let p = edited("USA_US101-3_3_T-1", "<role>dynamic</role>", "<role>static</role>", "static-2018b");
    let s = scenario::load(&p).unwrap();
    let a = s.agents.iter().find(|a| a.id == "363").unwrap();
    assert_eq!(a.track.states.len(), 1);
}

#[test]
fn replay_command_writes_a_solution_file() {
    let dir = temp("cli-replay");
    let f = shipped_one("USA_US101-3_3_T-1");
    let st = Command::new(env!("CARGO_BIN_EXE_planner"))
        .args(["replay", "--scenario", &path_str(&f), "--out", &path_str(&dir)])
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(dir.join("solution.xml")).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "CommonRoadSolution");
    assert_eq!(root.attribute("benchmark_id"), Some("KS2:JB1:USA_US101-3_3_T-1:2018b"));
    let traj = root.children().find(|n| n.is_element()).unwrap();
    assert_eq!((traj.tag_name().name(), traj.attribute("planningProblem")), ("ksTrajectory", Some("396")));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    // One state per step up to the goal (reached at 3.0 s, step 30), times 0..=30.
    let states: Vec<_> = traj.children().filter(|n| n.has_tag_name("ksState")).collect();
    assert_eq!(report["goal"]["reached"], true, "{report}");
    let last_step = (report["goal"]["t"].as_f64().unwrap() / 0.1).round() as usize;
    assert_eq!(states.len(), last_step + 1);
    let time = |n: &roxmltree::Node| n.children().find(|c| c.has_tag_name("time")).unwrap().text().unwrap().to_string();
    assert_eq!(time(&states[0]), "0");
    assert_eq!(time(states.last().unwrap()), last_step.to_string());
}

#[test]
fn an_occupancy_set_is_the_obstacles_prediction_and_its_keep_out_boxes_grow_with_it() {
    // USA_Lanker-1_1_S-1: car 1216 is given as a set-based prediction whose occupancies widen
    // towards the ego's lane. It is predicted by the set itself (not a lane-following guess from
    // its first state), each step kept out of with that step's box, the smallest box covering
    // the occupancy: at step 2 a 12.8 m^2 polygon (the principal-axis box was 19.2 m^2).
    let (f, s, _) = corpus("USA_Lanker-1_1_S-1");
    let i = s.agents.iter().position(|a| a.id == "1216").unwrap();
    let a = &s.agents[i];
    let (l2, w2) = a.size_at(0.2);
    assert!(l2 * w2 < 1.15 * 12.83, "{l2} x {w2}");
    let cfg = Config::default();
    let seen = planner::plan::snapshot::Perception::observe(&s, &s.agents, 0.0, &cfg, None);
    let pr = seen.predictions.iter().find(|p| p.agent == i).unwrap();
    assert_eq!((pr.source.as_str(), pr.modes.len()), ("occupancy_set", 1));
    for q in &pr.modes[0].points {
        assert!((q.pos - a.track.state_at(q.t).unwrap().pos).norm() < 1e-9, "follows the set at {}", q.t);
    }
    // Each step's keep-out box covers that step's occupancy polygon (read from the file).
    let text = std::fs::read_to_string(&f).unwrap();
    let obstacle =
        text.split("<dynamicObstacle id=\"1216\">").nth(1).unwrap().split("</dynamicObstacle>").next().unwrap();
    let number = |s: &str, tag: &str| -> f64 {
        s.split(&format!("<{tag}>")).nth(1).unwrap().split(&format!("</{tag}>")).next().unwrap().trim().parse().unwrap()
    };
    for occupancy in obstacle.split("<occupancy>").skip(1) {
        let k = number(occupancy.split("<time>").nth(1).unwrap(), "exact") as usize;
        let Some((_, b)) = seen.obstacles.boxes[k].iter().find(|(j, _)| *j == i) else { continue };
        let (l, w) = a.size_at(k as f64 * cfg.plan.dt);
        assert!((b.length - l).abs() < 1e-9 && (b.width - w).abs() < 1e-9, "step {k}: {b:?} against {l} x {w}");
        let (h, n) =
            (planner::geometry::heading(b.yaw), planner::geometry::left_normal(planner::geometry::heading(b.yaw)));
        for pt in occupancy.split("<point>").skip(1) {
            let q = planner::geometry::v2(number(pt, "x"), number(pt, "y")) - b.c;
            let inside = q.dot(&h).abs() <= b.length / 2.0 + 1e-6 && q.dot(&n).abs() <= b.width / 2.0 + 1e-6;
            assert!(inside, "step {k}: vertex {q:?} (from the centre) outside {b:?}");
        }
    }
}

#[test]
fn the_collision_metric_tests_an_occupancys_own_shapes_as_the_checker_does() {
    // USA_Lanker-1_1_S-1: from step 5 on, the occupancies are two polygons each. The box
    // covering both touched the ego's footprint where neither polygon does (car 1239 at 0.6 s);
    // CommonRoad's checker accepts the solution, and the report now agrees: no collision.
    let (f, s, _) = corpus("USA_Lanker-1_1_S-1");
    let a = s.agents.iter().find(|a| a.id == "1216").unwrap();
    assert_eq!(a.shapes.len(), a.track.states.len());
    assert_eq!(a.shapes_at(0.5).map(|p| p.len()), Some(2), "two shapes at step 5");
    assert_eq!(a.shapes_at(0.55), None, "only at the occupancies' own times");
    let (report, trace) = replay(&s, &Config::default(), &ReplayOptions::default(), &path_str(&f)).unwrap();
    assert!(report.collision.is_none(), "{:?}", report.collision);
    let mut box_only = vec![];
    for (k, step) in trace.steps.iter().enumerate() {
        let eb = planner::sim::metrics::ego_box(&s.ego.body, &step.state.pose);
        for (i, a) in s.agents.iter().enumerate() {
            let Some(st) = trace.agents[k][i] else { continue };
            let (l, w) = a.size_at(st.t);
            let b = planner::contact::Box2 { c: st.pos, yaw: st.yaw, length: l, width: w };
            let shapes = a.shapes_at(step.t).unwrap_or(&[]);
            assert!(
                !shapes.iter().any(|p| planner::contact::polygon_contact(&eb, p).1),
                "touches {} at {}",
                a.id,
                step.t
            );
            if !shapes.is_empty() && planner::contact::overlaps(&eb, &b) {
                box_only.push((a.id.clone(), step.t));
            }
        }
    }
    assert!(!box_only.is_empty(), "a covering box alone touches the ego at some step");
}

#[test]
fn a_reacting_occupancy_set_agent_is_predicted_like_any_other() {
    // Against reacting traffic, car 1216 of USA_Lanker-1_1_S-1 drives its lane under IDM, not
    // its set: it is seen with its covering box and predicted from its simulated history.
    let (_, s, _) = corpus("USA_Lanker-1_1_S-1");
    let i = s.agents.iter().position(|a| a.id == "1216").unwrap();
    let mut traffic = planner::sim::idm::Traffic::new(&s.map, &s.agents);
    let _ = traffic.states(&s.agents, 0.0);
    let seen = traffic.as_agents(&s.agents);
    assert!(seen[i].sizes.is_empty() && seen[i].shapes.is_empty());
    assert_eq!((seen[i].length, seen[i].width), (s.agents[i].length, s.agents[i].width));
    let cfg = Config::default();
    let pr = planner::predict::predict_all(&s.map, &seen, 0.0, &cfg.prediction, None);
    let p = pr.iter().find(|p| p.agent == i).unwrap();
    assert_ne!(p.source, "occupancy_set");
    assert!(p.modes.iter().all(|m| m.points.len() > 10), "predicted over the horizon");
}

#[test]
fn reacting_traffic_sees_an_ego_merging_at_an_angle_by_its_box() {
    // USA_Peach-3_1: the ego merges from a side street into a dense stream. Reacting drivers that
    // looked for the ego's centre on their lane drove into its side (415 at 2.6 s); they see its
    // box as soon as its nose enters the lane and brake for it.
    let (f, s, _) = corpus("USA_Peach-3_1_T-1");
    let opts = ReplayOptions { reactive: true, ..ReplayOptions::default() };
    let runs = planner::sim::replay_all(&s, &Config::default(), &opts, &path_str(&f)).unwrap();
    for (report, _) in &runs {
        assert!(report.collision.is_none(), "{}: {:?}", report.scenario, report.collision);
    }
}

#[test]
fn an_ego_starting_in_the_oncoming_lane_is_routed_along_its_own_direction_and_keeps_to_its_goals_side() {
    // C-DEU_B471-1_5: ego 801 starts in lanelet 38811, which runs against its heading, beside
    // 38807, which runs with it; its goal box lies further along 38811, 4.1 m left of 38807's
    // centre. It is routed along 38807 (before: along 38811, against its heading, and it wove
    // between the lanes and missed its box by 1.6 m) and holds the left side it starts on.
    let (f, s, notes) = corpus("C-DEU_B471-1_5_T-1");
    let other = s.others.iter().find(|o| o.planning_problem_id == 801).unwrap();
    let lanes: Vec<&str> = other.ego.route.iter().map(|&i| s.map.lanes[i].id.as_str()).collect();
    assert_eq!(lanes, ["38807"]);
    assert!(
        notes.iter().any(|n| n.contains("801") && n.contains("routed from the nearest aligned with it, 38807")),
        "{notes:?}"
    );
    let runs = planner::sim::replay_all(&s, &Config::default(), &ReplayOptions::default(), &path_str(&f)).unwrap();
    for (report, _) in &runs {
        assert!(report.goal.as_ref().is_some_and(|g| g.reached), "{}: {:?}", report.scenario, report.goal);
        assert!(report.collision.is_none(), "{:?}", report.collision);
    }
    // Ego 801 keeps to the left lane, within the comfortable lateral acceleration.
    let (r801, t801) = &runs[1];
    assert!(r801.comfort.lateral_accel.max_abs < 2.5, "{:?}", r801.comfort.lateral_accel);
    let lane_38811 = s.map.lanes.iter().find(|l| l.id == "38811").unwrap();
    for (step, c) in t801.steps.iter().zip(t801.centres()) {
        let d = (lane_38811.centerline.project(c).foot - c).norm();
        assert!(d < lane_38811.width / 2.0, "at {} s {d:.2} m off 38811's centre", step.t);
    }
}
