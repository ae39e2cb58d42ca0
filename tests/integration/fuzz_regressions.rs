//! What fuzzing found (`examples/fuzz`), kept as small inputs under `tests/fuzz/`: every file in
//! `tests/fuzz/bad/` makes `planner` exit 2 with a one-line message naming the file and the
//! field; every file in `tests/fuzz/valid/` is a degenerate but legal scene (the ego starts
//! inside its goal, or inside another road user) that runs to a defined, reported outcome.

use std::path::Path;
use std::process::Command;

use crate::common::{files, path_str, root};

fn planner(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_planner")).args(args).current_dir(root()).output().unwrap();
    let text = |b: &[u8]| String::from_utf8_lossy(b).to_string();
    (out.status.code().unwrap_or(-1), text(&out.stdout), text(&out.stderr))
}

fn temp_dir(name: &str) -> String {
    let d = std::env::temp_dir().join(format!("planner-fuzz-{}-{name}", std::process::id()));
    path_str(&d)
}

/// The commands a bad file is given to, by its name.
fn commands(file: &Path, out: &str) -> Vec<Vec<String>> {
    let (f, name) = (path_str(file), file.file_name().unwrap().to_string_lossy().to_string());
    let v = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
    if name.ends_with(".config.toml") {
        vec![
            v(&["--config", &f, "--out", out]),
            v(&["replay", "--scenario", "scenarios/cut_in.toml", "--config", &f, "--out", out]),
        ]
    } else if name.starts_with("predictions_") {
        vec![v(&["field", "--scenario", "scenarios/cut_in.toml", "--predictions", &f, "--out", out])]
    } else {
        vec![
            v(&["--scenario", &f, "--out", out]),
            v(&["field", "--scenario", &f, "--out", out]),
            v(&["replay", "--scenario", &f, "--out", out]),
            v(&["risk", "--scenario", &f, "--out", out]),
        ]
    }
}

#[test]
fn every_bad_file_exits_2_with_a_one_line_message() {
    let bad: Vec<_> = ["toml", "xml", "json"].iter().flat_map(|e| files("tests/fuzz/bad", e)).collect();
    assert!(bad.len() >= 15, "the regression inputs are there");
    let out = temp_dir("bad");
    for file in bad.iter().filter(|f| !path_str(f).contains("riskbench_")) {
        let rel = path_str(file.strip_prefix(root()).unwrap());
        for args in commands(Path::new(&rel), &out) {
            let args: Vec<&str> = args.iter().map(String::as_str).collect();
            let (code, _, err) = planner(&args);
            assert_eq!(code, 2, "planner {args:?}: expected exit 2, stderr: {err}");
            let lines: Vec<&str> = err.lines().filter(|l| !l.starts_with("note:")).collect();
            assert_eq!(lines.len(), 1, "planner {args:?}: one line expected: {err}");
            assert!(lines[0].starts_with("error: ") && lines[0].contains(&rel), "names the file: {err}");
            if rel.ends_with(".toml") {
                assert!(lines[0].contains("field `"), "names the field: {err}");
                assert!(lines[0].contains(".toml:"), "names the line: {err}");
            }
        }
    }
}

#[test]
fn bad_riskbench_state_files_name_the_frame() {
    for (name, field) in [("riskbench_frame_huge.json", "9223372036854775807"), ("riskbench_far.json", "1.7")] {
        let path = root().join("tests/fuzz/bad").join(name);
        let e = planner::risk::riskbench::load_state_file(&path).unwrap_err();
        let msg = e.to_string();
        assert!(e.field == field && !msg.contains('\n'), "{name}: {msg}");
    }
}

#[test]
fn the_ego_starting_in_its_goal_is_done_at_once() {
    let out = temp_dir("goal");
    let (code, stdout, err) = planner(&["replay", "--scenario", "tests/fuzz/valid/ego_in_goal.toml", "--out", &out]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("goal yes at 0.0 s"), "{stdout}");
    let (code, stdout, err) = planner(&["risk", "--scenario", "tests/fuzz/valid/ego_in_goal.toml", "--out", &out]);
    assert_eq!(code, 0, "{err}");
    // The trajectory still has one transition (two frames).
    assert!(stdout.contains("2 frames"), "{stdout}");
}

#[test]
fn the_ego_starting_inside_an_agent_is_a_collision_at_the_start() {
    let out = temp_dir("overlap");
    let f = "tests/fuzz/valid/ego_inside_agent.toml";
    let (code, stdout, err) = planner(&["replay", "--scenario", f, "--out", &out]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("collision with car1 at 0.0 s (overlapping at the start)"), "{stdout}");
    // Risk identification: from inside the agent's box the ego sees nothing (no panic).
    let (code, _, err) = planner(&["risk", "--scenario", f, "--out", &out]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = planner(&["--scenario", f, "--out", &out]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn oversized_text_inputs_are_rejected_before_parsing() {
    // A scenario whose lines were duplicated into tens of megabytes made the TOML parser
    // allocate gigabytes (an abort under a memory limit).
    let big = format!("name = \"x\"\n{}", "# padding\n".repeat(2 << 20));
    let e = planner::io::scenario::parse("big.toml", &big).unwrap_err();
    assert!(e.to_string().starts_with("big.toml: file of") && e.to_string().contains("at most"), "{e}");
    let e = planner::predict::FilePredictions::parse("big.json", &big).unwrap_err();
    assert!(e.to_string().contains("at most"), "{e}");
    let e = planner::risk::riskbench::parse_state_file("big.json", "big", &big).unwrap_err();
    assert!(e.to_string().contains("at most"), "{e}");
}
