//! RiskBench evaluation protocol: files list frames in numeric order (RiskBench's own tool walks
//! them in file order), leave-one-town-out chooses every threshold on the other towns, the
//! parameter search records its points and makes its choices per fold, the visibility scope
//! keeps what the camera sees, and the risk modules import no module that imports them back.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::de::{Deserialize, Deserializer, MapAccess, Visitor};

use planner::config::Config;
use planner::risk::cv::{leave_one_town_out, Folds};
use planner::risk::metrics::{GroundTruth, PerTriple, Triples};
use planner::risk::search::{self, Objective, Spec};

fn data() -> PathBuf {
    crate::common::root().join("../shared/data/riskbench")
}

fn out_dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("risk-eval-{name}"));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `planner eval riskbench` on the real states with the tuned config and `extra` arguments.
fn eval(out: &Path, extra: &[&str]) -> std::process::Output {
    let d = data();
    Command::new(env!("CARGO_BIN_EXE_planner"))
        .args(["eval", "riskbench", "--states"])
        .arg(d.join("states"))
        .arg("--gt")
        .arg(d.join("metadata/GT_risk_collision.json"))
        .arg("--critical")
        .arg(d.join("metadata/GT_critical_point_collision.json"))
        .arg("--config")
        .arg(crate::common::root().join("configs/riskbench.toml"))
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// A JSON object read in file order.
struct Ordered<T>(Vec<(String, T)>);

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Ordered<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = Ordered<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Ordered<T>, A::Error> {
                let mut v = Vec::new();
                while let Some(e) = m.next_entry()? {
                    v.push(e);
                }
                Ok(Ordered(v))
            }
        }
        d.deserialize_map(V(std::marker::PhantomData))
    }
}

type FileOrder = Ordered<Ordered<Ordered<bool>>>;

/// Flags per scenario, per frame, per actor, in file order.
type InOrder = Vec<(String, Vec<(String, Vec<(String, bool)>)>)>;

/// wMOTA as RiskBench's tool counts it: frames in the order given, an id switch against the
/// previous frame in that order.
fn wmota_in_order(pred: &InOrder, risky: &BTreeMap<String, String>) -> f64 {
    let (mut fn_, mut fp, mut nr, mut nn, mut swr, mut swn) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for (sc, frames) in pred {
        let mut prev: BTreeMap<&str, bool> = BTreeMap::new();
        for (_, actors) in frames {
            let mut now = BTreeMap::new();
            for (id, flag) in actors {
                let pos = risky[sc] == *id;
                if pos {
                    nr += 1.0;
                    fn_ += (!flag) as u8 as f64;
                } else {
                    nn += 1.0;
                    fp += *flag as u8 as f64;
                }
                if prev.get(id.as_str()).is_some_and(|p| p != flag) {
                    if pos {
                        swr += 1.0;
                    } else {
                        swn += 1.0;
                    }
                }
                now.insert(id.as_str(), *flag);
            }
            prev = now;
        }
    }
    100.0 * (1.0 - ((fn_ + swr) + (fp + swn) * nr / nn) / (2.0 * nr))
}

#[test]
fn predictions_are_written_in_numeric_frame_order_and_score_the_same_in_file_order() {
    let out = out_dir("order");
    let r = eval(&out, &["--shard", "1/40"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let text = std::fs::read_to_string(out.join("predictions.json")).unwrap();
    let file: FileOrder = serde_json::from_str(&text).unwrap();
    let pred: InOrder =
        file.0.into_iter().map(|(s, f)| (s, f.0.into_iter().map(|(k, a)| (k, a.0)).collect())).collect();
    for (sc, frames) in &pred {
        let numbers: Vec<i64> = frames.iter().map(|(k, _)| k.parse().unwrap()).collect();
        assert!(numbers.windows(2).all(|w| w[0] < w[1]), "{sc}: frames not in numeric order");
    }
    assert!(pred.iter().any(|(_, f)| f.len() > 10), "some scenario has frames 1..10 and beyond");
    let gt = read_json(&data().join("metadata/GT_risk_collision.json"));
    let risky: BTreeMap<String, String> =
        pred.iter().map(|(sc, _)| (sc.clone(), gt[sc][0].as_str().unwrap().to_string())).collect();
    let metrics = read_json(&out.join("metrics.json"));
    let suite = metrics["wMOTA"].as_f64().unwrap();
    let in_order = wmota_in_order(&pred, &risky);
    assert!((in_order - suite).abs() < 1e-9, "file order {in_order} vs metric suite {suite}");
    // The same flags with frames sorted as strings ("1", "10", "11", ..., "2") count other
    // id switches: the order matters, and ours is the right one.
    let mut lexical = pred.clone();
    for (_, frames) in &mut lexical {
        frames.sort_by(|a, b| a.0.cmp(&b.0));
    }
    assert!((wmota_in_order(&lexical, &risky) - suite).abs() > 0.01);
    // scores.json too.
    #[derive(serde::Deserialize)]
    struct ScoresFile {
        scores: Ordered<Ordered<Ordered<f64>>>,
    }
    let scores: ScoresFile = serde_json::from_str(&std::fs::read_to_string(out.join("scores.json")).unwrap()).unwrap();
    for (sc, frames) in &scores.scores.0 {
        let numbers: Vec<i64> = frames.0.iter().map(|(k, _)| k.parse().unwrap()).collect();
        assert!(numbers.windows(2).all(|w| w[0] < w[1]), "{sc}: scores.json frames not in numeric order");
    }
}

/// Two towns whose best thresholds differ: town A's risky actors score 0.9 and its others 0.6,
/// town B's 0.4 and 0.1.
fn two_towns() -> (PerTriple<f64>, GroundTruth) {
    let mut pred: PerTriple<f64> = BTreeMap::new();
    let mut gt = GroundTruth::default();
    for (town, hi, lo) in [("A", 0.9, 0.6), ("B", 0.4, 0.1)] {
        for k in 0..3 {
            let name = format!("{town}_s{k}");
            let frames = (1..=5).map(|f| (f, BTreeMap::from([("r".to_string(), hi), ("o".to_string(), lo)]))).collect();
            pred.insert(name.clone(), frames);
            gt.risky.insert(name.clone(), ["r".to_string()].into());
            gt.critical.insert(name, 5);
        }
    }
    (pred, gt)
}

#[test]
fn leave_one_town_out_takes_each_threshold_from_the_other_towns() {
    let (pred, gt) = two_towns();
    let t = Triples::new(&pred, &gt);
    let folds = Folds::by_town(&t);
    assert_eq!(folds.towns, ["A", "B"]);
    let cv = leave_one_town_out(&t, &folds, &Triples::values(&pred, &gt));
    let (a, b) = (&cv.towns[0].metrics, &cv.towns[1].metrics);
    // A is thresholded between B's scores (0.25): everything flagged, precision 1/2.
    assert!((a.threshold.unwrap() - 0.25).abs() < 1e-12 && (a.recall - 100.0).abs() < 1e-3);
    assert!((a.precision - 50.0).abs() < 1e-3);
    // B is thresholded between A's (0.75): nothing flagged.
    assert!((b.threshold.unwrap() - 0.75).abs() < 1e-12 && b.recall < 1e-6);
    assert_eq!(cv.pooled.triples, a.triples + b.triples);
    assert_eq!(cv.pooled.scenarios, 6);
    assert!((cv.spread.ot_f1.mean - (a.ot_f1 + b.ot_f1) / 2.0).abs() < 1e-9);
}

#[test]
fn search_chooses_per_fold_on_the_training_towns_and_records_every_point() {
    let (pred, gt) = two_towns();
    let t = Triples::new(&pred, &gt);
    let folds = Folds::by_town(&t);
    let spec = Spec::parse("grid:risk.score_margin=1,2,3").unwrap();
    // A fake scorer: the margin decides which town is separable. Margin 1 separates town A only,
    // margin 3 town B only, margin 2 neither.
    let result = search::run(&spec, Objective::OtF1, &Config::default(), &t, &folds, |cfg: &Config| {
        let m = cfg.risk.score_margin;
        let mut p = pred.clone();
        for (sc, frames) in p.iter_mut() {
            let separable = (sc.starts_with('A') && m == 1.0) || (sc.starts_with('B') && m == 3.0);
            for actors in frames.values_mut() {
                actors.insert("o".to_string(), if separable { 0.0 } else { 1.0 });
            }
        }
        Ok(Triples::values(&p, &gt))
    })
    .unwrap();
    assert_eq!(result.points.len(), 3);
    assert!(result.points.iter().all(|p| p.objective.len() == 3), "each point's objective on A, B and all");
    // Without A the search sees only B and picks margin 3; without B it picks margin 1.
    assert_eq!(result.folds[0].held_out, "A");
    assert_eq!(result.folds[0].params["risk.score_margin"], "3");
    assert_eq!(result.folds[1].params["risk.score_margin"], "1");
    // Each town is then scored by the other town's choice, which does not separate it.
    // A: everything flagged (P 1/2, R 1); B: only the other actor (P 0, R 0): pooled P 1/3, R 1/2.
    assert!((result.nested.pooled.ot_f1 - 40.0).abs() < 1e-2, "{}", result.nested.pooled.ot_f1);
}

#[test]
fn cross_validation_and_search_on_the_command_line() {
    let out = out_dir("cv");
    let r = eval(&out, &["--shard", "1/40", "--cv", "town"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let m = read_json(&out.join("metrics.json"));
    assert_eq!(m["protocol"], "leave-one-town-out");
    let towns = m["towns"].as_array().unwrap();
    assert!(towns.len() >= 5, "the shard covers several towns");
    let sum: u64 = towns.iter().map(|t| t["triples"].as_u64().unwrap()).sum();
    assert_eq!(m["pooled"]["triples"].as_u64().unwrap(), sum);
    assert!(m["spread"]["OT-F1"]["std"].as_f64().unwrap() > 0.0);
    let table = std::fs::read_to_string(out.join("table.txt")).unwrap();
    assert!(table.contains("OT-F1 per held-out town"), "{table}");

    let out = out_dir("search");
    let r = eval(&out, &["--shard", "1/40", "--search", "grid:risk.score_margin=2,3.5"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let s = read_json(&out.join("search.json"));
    assert_eq!(s["points"].as_array().unwrap().len(), 2);
    assert_eq!(s["folds"].as_array().unwrap().len(), towns.len());
    assert!(s["chosen"]["params"]["risk.score_margin"].is_string());
    let r = eval(&out, &["--shard", "1/40", "--search", "grid:risk.score_margn=2"]);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("risk.score_margn") && err.contains("no such config key"), "{err}");
}

#[test]
fn visibility_keeps_what_the_camera_sees() {
    let out = out_dir("visibility");
    let r = eval(&out, &["--shard", "1/40", "--visibility"]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let m = read_json(&out.join("metrics.json"));
    let (all, kept) =
        (m["counts"]["actor_frames"].as_u64().unwrap(), m["counts"]["actor_frames_visible"].as_u64().unwrap());
    assert!(kept > all / 4 && kept < all, "{kept} of {all}");
    assert_eq!(m["triples"].as_u64().unwrap(), kept);
    // Every kept triple is in the predictions; the others are not.
    let p = read_json(&out.join("predictions.json"));
    let n: usize = p
        .as_object()
        .unwrap()
        .values()
        .flat_map(|f| f.as_object().unwrap().values())
        .map(|a| a.as_object().unwrap().len())
        .sum();
    assert_eq!(n as u64, kept);
}

#[test]
fn method_names_are_parsed_by_the_command_line() {
    let r = eval(&out_dir("names"), &["--method", "kalmann"]);
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("kalmann") && err.contains("mc-risk") && err.contains("random"), "{err}");
}
