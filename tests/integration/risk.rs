//! Risk identification: the metric suite reproduces the reference table of
//! `data/riskbench/README.md` from the two published prediction files, and the RiskBench
//! evaluation runs, shards and merges exactly.

use std::path::PathBuf;
use std::process::Command;

use planner::risk::metrics::score_flags;
use planner::risk::riskbench::{load_ground_truth, load_predictions};

fn data() -> PathBuf {
    crate::common::root().join("../shared/data/riskbench")
}

#[test]
fn metrics_reproduce_the_reference_table() {
    let d = data();
    let gt = load_ground_truth(
        &d.join("metadata/GT_risk_collision.json"),
        &d.join("metadata/GT_critical_point_collision.json"),
    )
    .unwrap();
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("expected.json")).unwrap()).unwrap();
    for method in ["QCNet", "RRL"] {
        let pred = load_predictions(&d.join(format!("predictions/{method}/collision.json"))).unwrap();
        let (m, skipped) = score_flags(&pred, &gt);
        assert!(skipped.is_empty());
        let e = &expected[method];
        let got = serde_json::to_value(&m).unwrap();
        for key in ["OT-F1", "OT-F1-1s", "OT-F1-2s", "OT-F1-3s", "wMOTA", "PIC"] {
            let (a, b) = (got[key].as_f64().unwrap(), e[key].as_f64().unwrap());
            // The table is rounded to two decimals: the exact value must round to it.
            assert!((a - b).abs() <= 0.005 + 1e-9, "{method} {key}: {a:.4} vs {b}");
        }
        assert_eq!(m.scenarios as u64, e["scenarios"].as_u64().unwrap());
        assert_eq!(m.triples as u64, e["triples"].as_u64().unwrap());
    }
}

fn planner() -> Command {
    Command::new(env!("CARGO_BIN_EXE_planner"))
}

fn eval(out: &PathBuf, extra: &[&str]) -> std::process::Output {
    let d = data();
    planner()
        .args(["eval", "riskbench", "--states"])
        .arg(d.join("states"))
        .arg("--gt")
        .arg(d.join("metadata/GT_risk_collision.json"))
        .arg("--critical")
        .arg(d.join("metadata/GT_critical_point_collision.json"))
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn riskbench_shards_merge_exactly() {
    let base = std::env::temp_dir().join(format!("planner-risk-{}", std::process::id()));
    let (a, b, m) = (base.join("a"), base.join("b"), base.join("m"));
    for (dir, shard) in [(&a, "1/200"), (&b, "2/200")] {
        let r = eval(dir, &["--shard", shard, "--method", "mc-risk"]);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    let d = data();
    let r = planner()
        .args(["eval", "merge", "--inputs"])
        .arg(&a)
        .arg(&b)
        .arg("--gt")
        .arg(d.join("metadata/GT_risk_collision.json"))
        .arg("--critical")
        .arg(d.join("metadata/GT_critical_point_collision.json"))
        .arg("--out")
        .arg(&m)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let read =
        |p: PathBuf| -> serde_json::Value { serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap() };
    let (sa, sb, sm) = (read(a.join("scores.json")), read(b.join("scores.json")), read(m.join("scores.json")));
    let n = |v: &serde_json::Value| v["scores"].as_object().unwrap().len();
    assert_eq!(n(&sm), n(&sa) + n(&sb));
    assert_eq!(sm["counts"]["scenarios_read"], n(&sm));
    let metrics = read(m.join("metrics.json"));
    for key in ["OT-F1", "OT-F1-1s", "wMOTA", "PIC", "threshold", "counts"] {
        assert!(metrics.get(key).is_some(), "metrics.json has {key}");
    }
    // predictions.json is RiskBench's boolean format.
    let p = read(m.join("predictions.json"));
    let (_, frames) = p.as_object().unwrap().iter().next().unwrap();
    let (_, actors) = frames.as_object().unwrap().iter().find(|(_, a)| !a.as_object().unwrap().is_empty()).unwrap();
    assert!(actors.as_object().unwrap().values().all(|v| v.is_boolean()));
}

#[test]
fn bad_eval_inputs_exit_2() {
    let out = std::env::temp_dir().join(format!("planner-risk-bad-{}", std::process::id()));
    let r = eval(&out, &["--shard", "0/3"]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("--shard"));
    let r = planner()
        .args(["eval", "score", "--predictions", "nope.json", "--gt", "x", "--critical", "y"])
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
}

#[test]
fn both_score_variants_rank_the_turning_car_first() {
    use planner::config::{Config, ScoreVariant};
    let sc = crate::common::scenario("right_turn");
    let (_, trace) = planner::sim::replay(&sc, &Config::default(), &Default::default(), "t").unwrap();
    for variant in [ScoreVariant::Footprint, ScoreVariant::Interaction] {
        let mut cfg = Config::default();
        cfg.risk.score = variant;
        let frames = planner::risk::scene::identify(&sc, &cfg, &trace);
        let peak = |id: &str| {
            frames
                .iter()
                .flat_map(|f| f.actors.iter().filter(|a| a.id == id).filter_map(|a| a.score))
                .fold(0.0, f64::max)
        };
        assert!(
            peak("turner") > 5.0 * peak("oncoming"),
            "{variant:?}: turner {} vs oncoming {}",
            peak("turner"),
            peak("oncoming")
        );
    }
}

/// Ours -> CARLA: y and yaw change sign.
fn carla(p: (f64, f64)) -> serde_json::Value {
    serde_json::json!({"x": p.0, "y": -p.1, "z": 0.0})
}

/// A CARLA actor record at our pose (x, y, yaw in degrees) with our velocity and a box.
fn record(kind: &str, p: (f64, f64), yaw_deg: Option<f64>, vel: (f64, f64), size: (f64, f64)) -> serde_json::Value {
    let yaw = yaw_deg.unwrap_or(0.0).to_radians();
    let (u, n) = ((yaw.cos(), yaw.sin()), (-yaw.sin(), yaw.cos()));
    let corner = |a: f64, b: f64| {
        let (x, y) = (p.0 + u.0 * a + n.0 * b, p.1 + u.1 * a + n.1 * b);
        serde_json::json!([x, -y, 0.0])
    };
    let (hl, hw) = (size.0 / 2.0, size.1 / 2.0);
    let mut r = serde_json::json!({
        "location": carla(p),
        "velocity": carla(vel),
        "distance": 0.0,
        "cord_bounding_box": {
            "cord_0": corner(hl, -hw), "cord_1": corner(hl, -hw),
            "cord_2": corner(hl, hw), "cord_3": corner(hl, hw),
            "cord_4": corner(-hl, -hw), "cord_5": corner(-hl, -hw),
            "cord_6": corner(-hl, hw), "cord_7": corner(-hl, hw)
        },
        "type": kind
    });
    if let Some(y) = yaw_deg {
        r["rotation"] = serde_json::json!({"pitch": 0.0, "yaw": -y, "roll": 0.0});
    }
    r
}

/// Writes a two-frame recording in RiskBench's full format under `root`, in the dataset's
/// `<basic>/variant_scenario/<variant>` layout; returns the recording folder.
fn write_recording(root: &std::path::Path) -> PathBuf {
    let dir = root.join("10_t1-1_1_c_f_f_1_0/variant_scenario/ClearNoon_low_");
    std::fs::create_dir_all(dir.join("actors_data")).unwrap();
    std::fs::create_dir_all(dir.join("ego_data")).unwrap();
    for (k, frame) in [(0.0, 1), (0.05, 2)] {
        // Ours: the ego at (100, -50) heading north at 5 m/s.
        let ego_p = (100.0, -50.0 + 5.0 * k);
        let mut ego = record("vehicle", ego_p, Some(90.0), (0.0, 5.0), (4.8, 2.1));
        ego["compass"] = serde_json::json!(0.0);
        let actors = serde_json::json!({
            // A: 20 m ahead, oncoming at 8 m/s.
            "501": record("vehicle", (100.0, -30.0 - 8.0 * k), Some(-90.0), (0.0, -8.0), (4.6, 1.9)),
            // B: 10 m to the right, driving away east.
            "502": record("vehicle", (110.0 + 6.0 * k, -50.0), Some(0.0), (6.0, 0.0), (4.4, 1.8)),
            // C: a motorcycle (class from actor_attribute.json) far behind.
            "503": record("vehicle", (100.0, -90.0 + 5.0 * k), Some(90.0), (0.0, 5.0), (2.2, 0.9)),
            // P: a pedestrian 8 m ahead, 3 m to the left, walking east across the ego's path.
            "601": record("pedestrian", (97.0 + 1.5 * k, -42.0), None, (1.5, 0.0), (0.4, 0.4)),
            "701": {"distance": 30.0, "type": "obstacle"},
            "801": {"state": 0, "location": carla((90.0, -20.0)), "distance": 31.0, "type": "traffic_light"},
            "vehicles_ids": [501, 502, 503],
            "pedestrian_ids": [601]
        });
        let name = format!("{frame:08}.json");
        std::fs::write(dir.join("ego_data").join(&name), ego.to_string()).unwrap();
        std::fs::write(dir.join("actors_data").join(&name), actors.to_string()).unwrap();
    }
    let attributes = serde_json::json!({
        "vehicle": {
            "501": {"type_id": "vehicle.lincoln.mkz_2020", "attributes": {"base_type": "car", "number_of_wheels": "4"}},
            "502": {"type_id": "vehicle.carlamotors.carlacola", "attributes": {"base_type": "truck", "number_of_wheels": "4"}},
            "503": {"type_id": "vehicle.vespa.zx125", "attributes": {"base_type": "motorcycle", "number_of_wheels": "2"}}
        },
        "pedestrian": {"601": {"type_id": "walker.pedestrian.0004"}}
    });
    std::fs::write(dir.join("actor_attribute.json"), attributes.to_string()).unwrap();
    dir
}

fn temp_root(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("recording-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn full_recording_format_is_read_into_the_ego_frame() {
    use planner::scene::AgentClass;
    let root = temp_root("read");
    let dir = write_recording(&root);
    assert_eq!(planner::risk::dataset::scenario_paths(&root).unwrap(), vec![dir.clone()]);
    let s = planner::risk::dataset::load_scenario(&dir).unwrap();
    assert_eq!(s.name, "10_t1-1_1_c_f_f_1_0_ClearNoon_low_");
    assert_eq!(s.frames.len(), 2);
    let (frame, actors) = &s.frames[0];
    assert_eq!(*frame, 1);
    let ids: Vec<&str> = actors.iter().map(|(id, _)| id.as_str()).collect();
    assert_eq!(ids, ["501", "502", "503", "601"], "obstacles, traffic lights and id lists are not actors");
    let pos = |id: &str| actors.iter().find(|a| a.0 == id).unwrap().1;
    let close = |a: planner::geometry::Vec2, b: (f64, f64)| (a.x - b.0).abs() < 1e-6 && (a.y - b.1).abs() < 1e-6;
    // Ego frame: x ahead, y to the left.
    assert!(close(pos("501"), (20.0, 0.0)), "{:?}", pos("501"));
    assert!(close(pos("502"), (0.0, -10.0)), "{:?}", pos("502"));
    assert!(close(pos("601"), (8.0, 3.0)), "{:?}", pos("601"));
    let o = |id: &str| s.observed[&(1, id.to_string())];
    // Relative velocity in the ego frame: A closes at 13 m/s, heading opposite the ego.
    assert!(close(o("501").vel, (-13.0, 0.0)) && (o("501").yaw.abs() - std::f64::consts::PI).abs() < 1e-6);
    assert!(close(o("502").vel, (-5.0, -6.0)), "{:?}", o("502").vel);
    assert!((o("501").length - 4.6).abs() < 1e-6 && (o("501").width - 1.9).abs() < 1e-6);
    let classes: Vec<AgentClass> = ["501", "502", "503", "601"].iter().map(|id| o(id).class).collect();
    assert_eq!(classes, [AgentClass::Car, AgentClass::Truck, AgentClass::Motorcycle, AgentClass::Pedestrian]);

    // Scores: the oncoming car and the pedestrian crossing ahead are risky, the truck driving
    // away to the side is not.
    let cfg = planner::Config::load(&crate::common::root().join("configs/riskbench.toml")).unwrap();
    let mc_risk = |cfg: &planner::Config| {
        planner::risk::scores::score(
            &s,
            planner::risk::method::Method::McRisk,
            planner::risk::method::Ablation::None,
            cfg,
        )
    };
    let sc = mc_risk(&cfg);
    let f2 = &sc.scores[&2];
    assert!(f2["501"] > 0.0 && f2["601"] > 0.0, "{f2:?}");
    // The truck driving away is damped to nothing by the frame's competition...
    assert!(f2["502"] < 1e-6 * f2["501"], "{f2:?}");
    // ... and without competition it still scores well below the oncoming car: its box lies
    // 7 m to the side and opens, the car's closes in head-on.
    let mut own = cfg.clone();
    own.risk.frame_share = 0.0;
    let own = mc_risk(&own);
    let f2 = &own.scores[&2];
    assert!(f2["502"] < 0.5 * f2["501"], "{f2:?}");
    assert_eq!(sc.single_observation, 0, "the recording gives velocities from the first frame");
}

#[test]
fn bad_recordings_name_the_file_and_field() {
    let root = temp_root("bad");
    let dir = write_recording(&root);
    std::fs::remove_file(dir.join("ego_data/00000002.json")).unwrap();
    let e = planner::risk::dataset::load_scenario(&dir).unwrap_err().to_string();
    assert!(e.contains("00000002.json") && e.contains("no ego_data file for frame 2"), "{e}");
    let dir = write_recording(&temp_root("bad2"));
    let path = dir.join("actors_data/00000001.json");
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    v["501"].as_object_mut().unwrap().remove("location");
    std::fs::write(&path, v.to_string()).unwrap();
    let e = planner::risk::dataset::load_scenario(&dir).unwrap_err().to_string();
    assert!(e.contains("00000001.json") && e.contains("501.location"), "{e}");
}

#[test]
fn eval_reads_recording_folders() {
    let root = temp_root("eval");
    write_recording(&root.join("states"));
    let name = "10_t1-1_1_c_f_f_1_0_ClearNoon_low_";
    std::fs::write(root.join("gt.json"), serde_json::json!({ name: ["501"] }).to_string()).unwrap();
    std::fs::write(root.join("crit.json"), serde_json::json!({ name: 2 }).to_string()).unwrap();
    let out = root.join("out");
    let st = Command::new(env!("CARGO_BIN_EXE_planner"))
        .args(["eval", "riskbench", "--states"])
        .arg(root.join("states"))
        .arg("--gt")
        .arg(root.join("gt.json"))
        .arg("--critical")
        .arg(root.join("crit.json"))
        .arg("--out")
        .arg(&out)
        .arg("--config")
        .arg(crate::common::root().join("configs/riskbench.toml"))
        .status()
        .unwrap();
    assert!(st.success());
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(m["counts"]["scenarios_read"], 1, "{m}");
    let pred: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("predictions.json")).unwrap()).unwrap();
    assert_eq!(pred[name]["2"]["501"], true, "{pred}");
}

#[test]
fn eval_with_no_readable_scenario_exits_2() {
    let root = temp_root("unreadable");
    let dir = write_recording(&root.join("states"));
    std::fs::write(dir.join("ego_data/00000001.json"), "{").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_planner"))
        .args(["eval", "riskbench", "--states"])
        .arg(root.join("states"))
        .args(["--gt", &data().join("metadata/GT_risk_collision.json").display().to_string()])
        .args(["--critical", &data().join("metadata/GT_critical_point_collision.json").display().to_string()])
        .arg("--out")
        .arg(root.join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no scenario could be read") && err.contains("00000001.json"), "{err}");
}
