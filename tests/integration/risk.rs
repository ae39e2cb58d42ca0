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
