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
        assert!(json["timing"]["total_ms"].as_f64().unwrap() > 0.0);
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
