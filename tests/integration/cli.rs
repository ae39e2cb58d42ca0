//! The `planner` binary end to end.

use std::process::Command;

use crate::common::{files, root};

fn planner() -> Command {
    Command::new(env!("CARGO_BIN_EXE_planner"))
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("planner-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn field_command_on_every_shipped_scenario() {
    for s in files("scenarios", "toml") {
        let out = temp_dir(&format!("field-{}", s.file_stem().unwrap().to_string_lossy()));
        let r = planner().args(["field", "--scenario"]).arg(&s).arg("--out").arg(&out).output().unwrap();
        assert!(r.status.success(), "{}: {}", s.display(), String::from_utf8_lossy(&r.stderr));
        let svg = std::fs::read_to_string(out.join("field.svg")).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("<rect") && svg.trim_end().ends_with("</svg>"));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("field.json")).unwrap()).unwrap();
        assert_eq!(json["grid"]["nx"], 200);
        assert_eq!(json["grid"]["resolution"], 0.5);
        for c in ["total", "maf", "vrf", "rpf"] {
            assert!(json["components"][c]["max"].as_f64().unwrap() >= json["components"][c]["min"].as_f64().unwrap());
        }
        assert!(json["components"]["maf"]["max"].as_f64().unwrap() > 0.0, "{}: some agent field", s.display());
        let timing: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).unwrap()).unwrap();
        assert!(timing["total_ms"].as_f64().unwrap() > 0.0);
        std::fs::remove_dir_all(&out).unwrap();
    }
}

#[test]
fn field_command_takes_time_config_and_predictions() {
    let out = temp_dir("field-options");
    let cfg = out.with_extension("toml");
    std::fs::write(&cfg, "[field.ablation]\nno_rpf = true\n[grid]\nsize_x = 40.0\nsize_y = 20.0\n").unwrap();
    let r = planner()
        .args([
            "field",
            "--scenario",
            "scenarios/cut_in.toml",
            "--time",
            "1.5",
            "--predictions",
            "tests/data/predictions_sample.json",
            "--config",
        ])
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("field.json")).unwrap()).unwrap();
    assert_eq!(json["grid"]["nx"], 80);
    assert_eq!(json["grid"]["ny"], 40);
    assert_eq!(json["components"]["rpf"]["max"], 0.0);
    assert_eq!(json["time"], 1.5);
}

#[test]
fn malformed_scenario_exits_2_with_a_one_line_reason() {
    let dir = temp_dir("bad-scenario");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    let text = std::fs::read_to_string(root().join("scenarios/cut_in.toml")).unwrap().replacen(
        "width = 3.5",
        "width = -3.5",
        1,
    );
    std::fs::write(&bad, text).unwrap();
    let r = planner().args(["field", "--scenario"]).arg(&bad).arg("--out").arg(dir.join("o")).output().unwrap();
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("bad.toml:") && err.contains("map.lanes[0].width"), "{err}");

    let r =
        planner().args(["field", "--scenario", "does/not/exist.toml", "--out"]).arg(dir.join("o")).output().unwrap();
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("does/not/exist.toml"));

    let r = planner()
        .args(["field", "--scenario", "scenarios/cut_in.toml", "--time", "99", "--out"])
        .arg(dir.join("o"))
        .current_dir(root())
        .output()
        .unwrap();
    assert_eq!(r.status.code(), Some(2));
}

#[test]
fn config_command_prints_the_documented_defaults() {
    let r = planner().arg("config").output().unwrap();
    assert!(r.status.success());
    let text = String::from_utf8(r.stdout).unwrap();
    assert!(text.contains("k_v = 0.05") && text.contains("# s"));
    assert_eq!(planner::Config::parse("stdout", &text).unwrap(), planner::Config::default());
}

#[test]
fn plan_command_writes_the_plan_and_its_picture() {
    let out = temp_dir("plan");
    let dump = out.with_extension("problem.json");
    let r = planner()
        .args(["--scenario", "scenarios/cut_in.toml", "--dump-problem"])
        .arg(&dump)
        .arg("--out")
        .arg(&out)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("plan.json")).unwrap()).unwrap();
    for key in
        ["status", "cost", "iterations", "qp_solves", "states", "inputs", "peak_risk", "agent_peak_risk", "notes"]
    {
        assert!(json.get(key).is_some(), "plan.json has {key}");
    }
    for term in ["risk", "effort", "smoothness", "tracking", "terminal", "slack", "total"] {
        assert!(json["cost"][term].is_f64(), "cost.{term}");
    }
    assert_eq!(json["states"].as_array().unwrap().len(), 51);
    assert_eq!(json["inputs"].as_array().unwrap().len(), 50);
    let svg = std::fs::read_to_string(out.join("plan.svg")).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("speed") && svg.contains("footprint risk"));
    let problem: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&dump).unwrap()).unwrap();
    assert_eq!(problem["initial_state"].as_array().unwrap().len(), 5);
    let g = &problem["field_grid"];
    assert_eq!(
        problem["field"].as_array().unwrap().len() as u64,
        g["nx"].as_u64().unwrap() * g["ny"].as_u64().unwrap()
    );
    assert!(problem["weights"]["w_risk"].is_f64() && problem["bounds"]["max_speed"].is_f64());

    // `planner plan` is the same command.
    let r = planner()
        .args(["plan", "--scenario", "scenarios/cut_in.toml", "--out"])
        .arg(&out)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(r.status.success());
}

#[test]
fn planner_without_arguments_plans_the_bundled_scenario() {
    let dir = temp_dir("default");
    std::fs::create_dir_all(&dir).unwrap();
    let r = planner().current_dir(&dir).output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stdout).contains("intersection_left_turn"));
    assert!(dir.join("out/plan.json").exists() && dir.join("out/plan.svg").exists());
}

#[test]
fn contradictory_plan_settings_exit_2() {
    let dir = temp_dir("bad-plan");
    std::fs::create_dir_all(&dir).unwrap();
    for (text, field) in [
        ("[plan]\nsteps = 0\n", "plan.steps"),
        ("[vehicle]\nmax_speed = -1.0\n", "vehicle.max_speed"),
        ("[vehicle]\nmin_accel = 1.0\n", "vehicle.min_accel"),
        ("[plan]\ndt = 0.0\n", "plan.dt"),
    ] {
        let cfg = dir.join("c.toml");
        std::fs::write(&cfg, text).unwrap();
        let r = planner()
            .args(["--scenario", "scenarios/cut_in.toml", "--config"])
            .arg(&cfg)
            .arg("--out")
            .arg(dir.join("o"))
            .current_dir(root())
            .output()
            .unwrap();
        assert_eq!(r.status.code(), Some(2), "{text}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains("c.toml:2:") && err.contains(field), "{err}");
    }
}

#[test]
fn replay_command_writes_report_log_and_pictures() {
    let out = temp_dir("replay");
    let r = planner()
        .args(["replay", "--scenario", "scenarios/pedestrian_crosswalk.toml", "--out"])
        .arg(&out)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    for key in [
        "collision",
        "min_distance",
        "min_ttc",
        "offroad_time",
        "progress",
        "progress_ratio",
        "comfort",
        "integrated_risk",
        "scp_iterations_mean",
        "fallbacks",
    ] {
        assert!(report.get(key).is_some(), "report has {key}");
    }
    let timing: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("timing.json")).unwrap()).unwrap();
    for key in ["p50", "p95", "max"] {
        assert!(timing["compute_ms_per_cycle"][key].is_f64());
    }
    let csv = std::fs::read_to_string(out.join("steps.csv")).unwrap();
    assert!(csv.starts_with("t,rear_x,rear_y,centre_x,centre_y,yaw,v,steer,accel"));
    assert_eq!(csv.lines().count(), 1 + 91);
    // Both pictures are well-formed XML with the expected elements.
    let still = std::fs::read_to_string(out.join("replay.svg")).unwrap();
    let doc = roxmltree::Document::parse(&still).expect("replay.svg is XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    assert!(doc.descendants().filter(|n| n.has_tag_name("polyline") || n.has_tag_name("path")).count() > 10);
    assert!(still.contains("speed") && still.contains("footprint risk"));
    let anim = std::fs::read_to_string(out.join("replay-animated.svg")).unwrap();
    let doc = roxmltree::Document::parse(&anim).expect("replay-animated.svg is XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    assert!(!anim.contains("<script"), "plays without scripts");
    let n = |name: &str| doc.descendants().filter(|d| d.has_tag_name(name)).count();
    assert!(n("animateTransform") >= 2 * 3, "ego and agents move");
    assert!(
        doc.descendants().any(|d| d.has_tag_name("polyline") && d.attribute("class") == Some("plan")),
        "current plan"
    );
    assert_eq!(
        doc.descendants().filter(|d| d.has_tag_name("text") && d.attribute("class") == Some("clock")).count(),
        91
    );
}

#[test]
fn batch_replay_writes_a_summary() {
    let out = temp_dir("batch");
    let r =
        planner().args(["replay", "--scenarios", "scenarios", "--out"]).arg(&out).current_dir(root()).output().unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(rows.as_array().unwrap().len(), files("scenarios", "toml").len());
    let table = std::fs::read_to_string(out.join("summary.txt")).unwrap();
    assert!(table.contains("min dist") && table.contains("cut_in"));
    assert!(out.join("cut_in/report.json").exists());
}

#[test]
fn risk_command_flags_the_risky_actor() {
    let out = temp_dir("risk");
    let r = planner()
        .args(["risk", "--scenario", "scenarios/right_turn.toml", "--out"])
        .arg(&out)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("risk.json")).unwrap()).unwrap();
    let frames = v["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 71);
    let flagged = |id: &str| {
        frames.iter().any(|f| f["actors"].as_array().unwrap().iter().any(|a| a["id"] == id && a["flagged"] == true))
    };
    assert!(flagged("turner"), "the turner is flagged at some frame");
    let svg = std::fs::read_to_string(out.join("risk.svg")).unwrap();
    assert!(roxmltree::Document::parse(&svg).is_ok() && svg.contains("actor scores"));
    // A scenario without a map is refused.
    let dir = temp_dir("risk-nomap");
    std::fs::create_dir_all(&dir).unwrap();
    let nomap = dir.join("nomap.toml");
    std::fs::write(&nomap, "name = \"n\"\nduration = 1.0\n[ego]\nx = 0.0\ny = 0.0\nyaw = 0.0\nv = 1.0\nlength = 4.5\nwidth = 1.8\nwheelbase = 2.7\ndesired_speed = 2.0\n").unwrap();
    let r = planner().args(["risk", "--scenario"]).arg(&nomap).arg("--out").arg(dir.join("o")).output().unwrap();
    assert_eq!(r.status.code(), Some(2));
}
