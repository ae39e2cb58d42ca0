//! The RiskBench metric suite, exactly as `data/riskbench/README.md` defines it: OT-F1 (with a
//! threshold sweep when scores are given), OT-F1-1s/2s/3s, wMOTA and PIC, plus precision, recall
//! and F1 at a threshold. Counts run over the (scenario, frame, actor) triples of the predictions.

use std::collections::{BTreeMap, BTreeSet};

use serde::Serialize;

/// Per scenario, per frame, per actor: a value (a boolean flag or a score).
pub type PerTriple<T> = BTreeMap<String, BTreeMap<String, BTreeMap<String, T>>>;

/// Ground truth: the risky actor ids and the critical frame of each scenario.
#[derive(Debug, Clone, Default)]
pub struct GroundTruth {
    pub risky: BTreeMap<String, BTreeSet<String>>,
    pub critical: BTreeMap<String, i64>,
}

/// F1 with the README's epsilons.
pub fn f1(tp: f64, fp: f64, fn_: f64) -> f64 {
    let r = tp / (tp + fn_ + 1e-5);
    let p = tp / (tp + fp + 1e-5);
    2.0 * p * r / (p + r + 1e-5)
}

/// Worst PIC of one scenario: `-ln(1e-8) * sum_{k=0}^{59} exp(-k/60)`.
pub const PIC_WORST: f64 = 704.483678;

/// The metrics, in percent (PIC normalised, lower is better), with counts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    #[serde(rename = "OT-F1")]
    pub ot_f1: f64,
    #[serde(rename = "OT-F1-1s")]
    pub ot_f1_1s: f64,
    #[serde(rename = "OT-F1-2s")]
    pub ot_f1_2s: f64,
    #[serde(rename = "OT-F1-3s")]
    pub ot_f1_3s: f64,
    #[serde(rename = "wMOTA")]
    pub wmota: f64,
    #[serde(rename = "PIC")]
    pub pic: f64,
    pub precision: f64,
    pub recall: f64,
    /// The threshold used (None for boolean predictions).
    pub threshold: Option<f64>,
    pub scenarios: usize,
    pub triples: usize,
    pub positives: usize,
    pub negatives: usize,
}

/// One triple in frame order.
struct Triple {
    frame: i64,
    crit: i64,
    positive: bool,
    flag: bool,
    /// Index of the same actor's triple in the previous frame of the scenario, if present there.
    prev: Option<usize>,
    /// Index of the first triple of this frame (frames are contiguous).
    frame_start: usize,
    scenario: usize,
}

/// Flattens predictions (scenario, frame in increasing order, actor) with flags from `flag`.
/// Scenarios absent from the ground truth are skipped and returned by name.
fn flatten<T>(pred: &PerTriple<T>, gt: &GroundTruth, flag: impl Fn(&T) -> bool) -> (Vec<Triple>, usize, Vec<String>) {
    let mut out = Vec::new();
    let mut skipped = Vec::new();
    let mut scenarios = 0;
    for (sc, frames) in pred {
        let (Some(risky), Some(&crit)) = (gt.risky.get(sc), gt.critical.get(sc)) else {
            skipped.push(sc.clone());
            continue;
        };
        let mut keys: Vec<(i64, &BTreeMap<String, T>)> =
            frames.iter().filter_map(|(k, v)| k.parse::<i64>().ok().map(|f| (f, v))).collect();
        keys.sort_by_key(|k| k.0);
        let mut prev: BTreeMap<&str, usize> = BTreeMap::new();
        for (frame, actors) in keys {
            let start = out.len();
            let mut now = BTreeMap::new();
            for (actor, v) in actors {
                let idx = out.len();
                out.push(Triple {
                    frame,
                    crit,
                    positive: risky.contains(actor),
                    flag: flag(v),
                    prev: prev.get(actor.as_str()).copied(),
                    frame_start: start,
                    scenario: scenarios,
                });
                now.insert(actor.as_str(), idx);
            }
            prev = now;
        }
        scenarios += 1;
    }
    (out, scenarios, skipped)
}

fn evaluate(t: &[Triple], scenarios: usize, threshold: Option<f64>) -> Metrics {
    let (mut tp, mut fp, mut fn_) = (0.0, 0.0, 0.0);
    let mut ks = [[0.0f64; 3]; 3];
    let (mut nr, mut nn, mut swr, mut swn) = (0.0, 0.0, 0.0, 0.0);
    let mut pic = 0.0;
    let mut i = 0;
    while i < t.len() {
        // One frame: [i, end).
        let mut end = i;
        while end < t.len() && t[end].frame_start == t[i].frame_start && t[end].scenario == t[i].scenario {
            end += 1;
        }
        let (mut ftp, mut ffp, mut ffn) = (0.0, 0.0, 0.0);
        for x in &t[i..end] {
            if x.positive {
                nr += 1.0;
            } else {
                nn += 1.0;
            }
            match (x.flag, x.positive) {
                (true, true) => ftp += 1.0,
                (true, false) => ffp += 1.0,
                (false, true) => ffn += 1.0,
                _ => {}
            }
            if let Some(p) = x.prev {
                if t[p].flag != x.flag {
                    if x.positive {
                        swr += 1.0;
                    } else {
                        swn += 1.0;
                    }
                }
            }
        }
        tp += ftp;
        fp += ffp;
        fn_ += ffn;
        let lead = t[i].crit - t[i].frame;
        for (k, acc) in ks.iter_mut().enumerate() {
            if lead >= 0 && lead < 20 * (k as i64 + 1) {
                acc[0] += ftp;
                acc[1] += ffp;
                acc[2] += ffn;
            }
        }
        if (0..60).contains(&lead) && end > i && ftp + ffp + ffn > 0.0 {
            pic += -(-(lead as f64) / 60.0).exp() * (f1(ftp, ffp, ffn) + 1e-8).ln();
        }
        i = end;
    }
    let wmota = if nr > 0.0 && nn > 0.0 { 1.0 - ((fn_ + swr) + (fp + swn) * nr / nn) / (2.0 * nr) } else { f64::NAN };
    Metrics {
        ot_f1: 100.0 * f1(tp, fp, fn_),
        ot_f1_1s: 100.0 * f1(ks[0][0], ks[0][1], ks[0][2]),
        ot_f1_2s: 100.0 * f1(ks[1][0], ks[1][1], ks[1][2]),
        ot_f1_3s: 100.0 * f1(ks[2][0], ks[2][1], ks[2][2]),
        wmota: 100.0 * wmota,
        pic: 100.0 * (pic / scenarios.max(1) as f64) / PIC_WORST,
        precision: 100.0 * tp / (tp + fp + 1e-5),
        recall: 100.0 * tp / (tp + fn_ + 1e-5),
        threshold,
        scenarios,
        triples: t.len(),
        positives: nr as usize,
        negatives: nn as usize,
    }
}

/// Metrics of boolean predictions. Also returns the scenarios skipped for lacking ground truth.
pub fn score_flags(pred: &PerTriple<bool>, gt: &GroundTruth) -> (Metrics, Vec<String>) {
    let (t, n, skipped) = flatten(pred, gt, |b| *b);
    (evaluate(&t, n, None), skipped)
}

/// Metrics of scores at threshold `tau` (an actor is risky when its score exceeds it).
pub fn score_at(pred: &PerTriple<f64>, gt: &GroundTruth, tau: f64) -> (Metrics, Vec<String>) {
    let (t, n, skipped) = flatten(pred, gt, |s| *s > tau);
    (evaluate(&t, n, Some(tau)), skipped)
}

/// The threshold maximising OT-F1 over every distinct score (and below the smallest): a sweep
/// over the scores sorted once. Ties go to the lower threshold.
pub fn best_threshold(pred: &PerTriple<f64>, gt: &GroundTruth) -> f64 {
    let mut v: Vec<(f64, bool)> = Vec::new();
    for (sc, frames) in pred {
        let Some(risky) = gt.risky.get(sc) else { continue };
        if !gt.critical.contains_key(sc) {
            continue;
        }
        for actors in frames.values() {
            for (a, s) in actors {
                v.push((*s, risky.contains(a)));
            }
        }
    }
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| b.0.total_cmp(&a.0));
    let positives = v.iter().filter(|x| x.1).count() as f64;
    // Thresholds just below each distinct score, from the highest down: everything above is flagged.
    let (mut tp, mut fp) = (0.0, 0.0);
    let mut best = (f1(0.0, 0.0, positives), v[0].0);
    let mut i = 0;
    while i < v.len() {
        let s = v[i].0;
        while i < v.len() && v[i].0 == s {
            if v[i].1 {
                tp += 1.0;
            } else {
                fp += 1.0;
            }
            i += 1;
        }
        let next = if i < v.len() { v[i].0 } else { s - 1.0 };
        let f = f1(tp, fp, positives - tp);
        if f > best.0 {
            // Any threshold in [next, s) flags exactly these; take the midpoint.
            best = (f, (s + next) / 2.0);
        }
    }
    best.1
}
