//! The public CommonRoad corpus (`../shared/data/commonroad/corpus`): a stratified subset (the
//! smallest file of every source category, of every time step, a file with several planning
//! problems and one with occupancy-set predictions) replayed by `planner replay --scenarios` and
//! checked with the CommonRoad reference tools (at least the measured floor accepted); shards
//! merge to the single run's summary.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn corpus() -> PathBuf {
    crate::common::root().join("../shared/data/commonroad/corpus")
}

/// Rows of a tab-separated file with a header, as maps from column name to value.
fn tsv(path: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split('\t').collect();
    lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| header.iter().zip(l.split('\t')).map(|(h, v)| (h.to_string(), v.to_string())).collect())
        .collect()
}

/// The stratified subset, by file name (deterministic: the smallest file of each stratum).
fn subset() -> Vec<String> {
    let dir = corpus();
    let provenance = tsv(&dir.join("PROVENANCE.tsv"));
    let notes = tsv(&dir.join("NOTES.tsv"));
    let bytes: BTreeMap<&str, u64> =
        provenance.iter().map(|r| (r["file"].as_str(), r["bytes"].parse().unwrap())).collect();
    let dt: BTreeMap<&str, &str> = provenance.iter().map(|r| (r["file"].as_str(), r["dt"].as_str())).collect();
    let smallest = |files: Vec<&str>| files.into_iter().min_by_key(|f| (bytes[f], f.to_string())).unwrap().to_string();
    let mut chosen = BTreeSet::new();
    let categories: BTreeSet<&str> = notes.iter().map(|r| r["category"].as_str()).collect();
    for c in &categories {
        chosen.insert(smallest(notes.iter().filter(|r| r["category"] == *c).map(|r| r["file"].as_str()).collect()));
    }
    let dts: BTreeSet<&str> = dt.values().copied().collect();
    for d in &dts {
        if !chosen.iter().any(|f| dt[f.as_str()] == *d) {
            chosen.insert(smallest(dt.iter().filter(|(_, v)| *v == d).map(|(f, _)| *f).collect()));
        }
    }
    let multi: Vec<&str> = notes
        .iter()
        .filter(|r| r["n_planning_problems"].parse::<usize>().unwrap() > 1)
        .map(|r| r["file"].as_str())
        .collect();
    assert!(!multi.is_empty());
    if !chosen.iter().any(|f| multi.contains(&f.as_str())) {
        chosen.insert(smallest(multi));
    }
    let occupancy: Vec<&str> = bytes
        .keys()
        .copied()
        .filter(|f| std::fs::read_to_string(dir.join(f)).unwrap().contains("<occupancySet>"))
        .collect();
    assert!(!occupancy.is_empty());
    if !chosen.iter().any(|f| occupancy.contains(&f.as_str())) {
        chosen.insert(smallest(occupancy));
    }
    chosen.into_iter().collect()
}

fn temp(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("corpus-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A folder of links to the given corpus files.
fn folder_of(name: &str, files: &[String]) -> PathBuf {
    let d = temp(name);
    for f in files {
        std::os::unix::fs::symlink(corpus().join(f), d.join(f)).unwrap();
    }
    d
}

fn planner(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_planner")).args(args).output().unwrap()
}

fn summary(dir: &Path) -> Vec<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn a_stratified_corpus_subset_runs_and_passes_the_reference_checks() {
    let files = subset();
    assert!(files.len() >= 28, "one file per category at least: {files:?}");
    let input = folder_of("subset", &files);
    let out = temp("subset-out");
    let python = crate::common::venv("commonroad", "PLANNER_COMMONROAD_PYTHON");
    let run = planner(&[
        "replay",
        "--scenarios",
        &input.display().to_string(),
        "--out",
        &out.display().to_string(),
        "--check-with",
        &python.display().to_string(),
    ]);
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{text}\n{}", String::from_utf8_lossy(&run.stderr));
    let rows = summary(&out);
    assert_eq!(rows.len(), files.len());
    let mut failed = Vec::new();
    for r in &rows {
        assert!(r["error"].is_null(), "{} was not replayed: {}", r["scenario"], r["error"]);
        let checks = &r["checks"];
        // Every file: the solution starts at the problem's state and covers every problem.
        assert_eq!(checks["starts_at_correct_state"], true, "{}: {checks}", r["scenario"]);
        assert_eq!(checks["solved_all_problems"], true, "{}: {checks}", r["scenario"]);
        // No ego of any problem drove into an agent, and a file's first collision is counted
        // among its egos' collisions.
        assert_eq!(r["egos_into_agent"], 0, "{}: {}", r["scenario"], r["collision"]);
        assert!(r["egos_collided"].as_u64().unwrap() >= u64::from(!r["collision"].is_null()), "{r}");
        if checks["passed"] != true {
            failed.push(format!("{}: {checks}", r["scenario"]));
        }
    }
    // The measured floor: 27 of 28 accepted by the checker since an ego starting in the oncoming
    // lane is routed along its own direction (C-DEU_B471-1_5 passes; USA_Lanker-1_18 passes
    // again, see the README's corpus section). C-DEU_AachenBendplatz-1_141760 still fails (hit by
    // 10126 following its recording). Before: 25 of 28 when the keep-out held each
    // agent's likely paths at its own speed only, 26 from 5576bb2, 24 when the corridor first
    // held the corners, 22 before that. A change that loses one more fails here.
    assert!(
        failed.len() <= 1,
        "{} of {} rejected by the reference checker:\n{}",
        failed.len(),
        rows.len(),
        failed.join("\n")
    );
    assert!(text.contains(&format!("ran {}/{} scenarios", files.len(), files.len())), "{text}");
}

#[test]
fn shards_merge_to_the_single_run() {
    // Three small files of different time steps, in two shards.
    let files: Vec<String> = subset().into_iter().take(3).collect();
    let input = folder_of("shards", &files);
    let dir = |n: &str| temp(n).display().to_string();
    let (all, s1, s2, merged) = (dir("all"), dir("s1"), dir("s2"), dir("merged"));
    let input = input.display().to_string();
    for (out, shard) in [(&all, None), (&s1, Some("1/2")), (&s2, Some("2/2"))] {
        let mut args = vec!["replay", "--scenarios", &input, "--out", out];
        if let Some(s) = shard {
            args.extend(["--shard", s]);
        }
        let r = planner(&args);
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    assert_eq!(summary(Path::new(&s1)).len() + summary(Path::new(&s2)).len(), files.len());
    let r = planner(&["replay", "merge", "--inputs", &s1, &s2, "--out", &merged]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    for f in ["summary.json", "summary.txt"] {
        let read = |d: &str| std::fs::read_to_string(Path::new(d).join(f)).unwrap();
        assert_eq!(read(&merged), read(&all), "{f}");
    }
    // A scenario in two shards is refused, naming it.
    let r = planner(&["replay", "merge", "--inputs", &s1, &s1, "--out", &merged]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("in two"));
    // A bad shard spec exits 2.
    let r = planner(&["replay", "--scenarios", &input, "--out", &merged, "--shard", "3/2"]);
    assert_eq!(r.status.code(), Some(2));
}

/// Replays the corpus file `file` alone (in a folder named by `tag`): its output folder and
/// its one summary row.
fn replay_one(tag: &str, file: &str) -> (PathBuf, Vec<serde_json::Value>) {
    let dir = folder_of(tag, &[file.to_string()]);
    let out = dir.join("out");
    let run = planner(&["replay", "--scenarios", &dir.display().to_string(), "--out", &out.display().to_string()]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let rows = summary(&out);
    assert_eq!(rows.len(), 1);
    (out, rows)
}

#[test]
fn a_faster_follower_merging_behind_the_ego_does_not_run_into_it() {
    // ZAM_Tutorial-1_2: a car in the left lane behind the ego, blocked by a parked car, merges
    // behind it at 23 m/s. Its field and its predicted occupancy ahead of the ego made braking
    // in front of it the cheapest plan, and the recorded car ran into the ego at 2.4 s. With
    // followers out of the cost and the budget, and kept out of only where they are not
    // predicted ahead of the ego (`plan.follower_risk_weight`), the ego keeps clear.
    let (_, rows) = replay_one("follower", "ZAM_Tutorial-1_2_T-1.xml");
    assert!(rows[0]["collision"].is_null(), "{}", rows[0]);
}

#[test]
fn the_safety_filter_stops_the_ego_short_of_a_standing_car() {
    // DEU_Luckenwalde-1_1: car 339 stands in the ego's lane. The SCP's keep-out rows are soft,
    // and the ego crept into its rear at 0.9 m/s (6.6 s) while every plan reported a regular
    // status. The exact check of each plan's first seconds replaces the plans that touch it by
    // braking along their path, and the ego stops short of it.
    let (out, rows) = replay_one("standing", "DEU_Luckenwalde-1_1_T-1.xml");
    let collision = rows[0]["collision"].as_str().unwrap_or("");
    assert!(!collision.contains("ego into agent") && !collision.starts_with("339 "), "{}", rows[0]);
    let steps = std::fs::read_to_string(out.join("DEU_Luckenwalde-1_1_T-1/steps.csv")).unwrap();
    assert!(steps.contains("safety_filter"), "the filter acted");
}
