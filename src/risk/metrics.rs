//! The RiskBench metric suite, exactly as `data/riskbench/README.md` defines it: OT-F1 (with a
//! threshold sweep when scores are given), OT-F1-1s/2s/3s, wMOTA and PIC, plus precision, recall
//! and F1 at a threshold. Counts run over the (scenario, frame, actor) triples of the predictions.
//!
//! [`Triples`] lays the triples out once (ground truth, frame boundaries, the same actor's
//! previous triple); scores and flags are then plain slices in that order, so that thresholds
//! and metrics over any subset of scenarios (a cross-validation fold) cost one pass.

use std::collections::{BTreeMap, BTreeSet};
use std::ops::Range;

use serde::Serialize;

/// Per scenario, per frame (numeric order), per actor: a value (a boolean flag or a score).
/// Serialised with the frame numbers as string keys, in numeric order.
pub type PerTriple<T> = BTreeMap<String, BTreeMap<i64, BTreeMap<String, T>>>;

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
    /// The threshold used (None for boolean predictions, or several thresholds pooled).
    pub threshold: Option<f64>,
    pub scenarios: usize,
    pub triples: usize,
    pub positives: usize,
    pub negatives: usize,
}

/// One triple.
#[derive(Debug, Clone, Copy)]
struct Triple {
    positive: bool,
    /// Index of the same actor's triple in the previous frame of the scenario, if present there.
    prev: Option<u32>,
}

/// One frame: its triples and `crit - frame`.
#[derive(Debug, Clone)]
struct Frame {
    triples: Range<usize>,
    lead: i64,
}

/// The triples of a prediction set that have ground truth, in (scenario, frame, actor) order.
#[derive(Debug, Clone, Default)]
pub struct Triples {
    items: Vec<Triple>,
    frames: Vec<Frame>,
    /// Per scenario: its name and its frames (a range of `frames`).
    scenarios: Vec<(String, Range<usize>)>,
    /// Scenarios of the predictions without ground truth (not laid out).
    pub skipped: Vec<String>,
}

/// The values of `pred` in layout order (scenarios without ground truth left out).
fn each<'a, T>(pred: &'a PerTriple<T>, gt: &GroundTruth) -> impl Iterator<Item = (&'a String, &'a T)> {
    let ok = |sc: &String| gt.risky.contains_key(sc) && gt.critical.contains_key(sc);
    let keep: Vec<bool> = pred.keys().map(ok).collect();
    pred.iter().zip(keep).filter(|(_, k)| *k).flat_map(|((_, frames), _)| frames.values().flat_map(|a| a.iter()))
}

impl Triples {
    /// Lays out the triples of `pred`.
    pub fn new<T>(pred: &PerTriple<T>, gt: &GroundTruth) -> Triples {
        let mut out = Triples::default();
        for (sc, frames) in pred {
            let (Some(risky), Some(&crit)) = (gt.risky.get(sc), gt.critical.get(sc)) else {
                out.skipped.push(sc.clone());
                continue;
            };
            let first = out.frames.len();
            let mut prev: BTreeMap<&str, u32> = BTreeMap::new();
            for (&frame, actors) in frames {
                let start = out.items.len();
                let mut now = BTreeMap::new();
                for actor in actors.keys() {
                    now.insert(actor.as_str(), out.items.len() as u32);
                    out.items.push(Triple { positive: risky.contains(actor), prev: prev.get(actor.as_str()).copied() });
                }
                out.frames.push(Frame { triples: start..out.items.len(), lead: crit - frame });
                prev = now;
            }
            out.scenarios.push((sc.clone(), first..out.frames.len()));
        }
        out
    }

    /// The values of `pred` (laid out by [`Triples::new`] with the same `gt`) in layout order.
    pub fn values<T: Copy>(pred: &PerTriple<T>, gt: &GroundTruth) -> Vec<T> {
        each(pred, gt).map(|(_, v)| *v).collect()
    }

    /// Number of triples.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The laid-out scenarios' names, in order.
    pub fn scenario_names(&self) -> impl Iterator<Item = &str> {
        self.scenarios.iter().map(|(n, _)| n.as_str())
    }

    /// Number of laid-out scenarios.
    pub fn scenario_count(&self) -> usize {
        self.scenarios.len()
    }

    /// The triples of scenario `k`.
    pub fn scenario_triples(&self, k: usize) -> Range<usize> {
        let f = &self.scenarios[k].1;
        if f.is_empty() {
            0..0
        } else {
            self.frames[f.start].triples.start..self.frames[f.end - 1].triples.end
        }
    }

    /// Metrics of `flags` (one per triple) over the scenarios `include` selects (all with None).
    pub fn evaluate(&self, flags: &[bool], include: Option<&[bool]>, threshold: Option<f64>) -> Metrics {
        assert_eq!(flags.len(), self.items.len(), "one flag per triple");
        let (mut tp, mut fp, mut fn_) = (0.0, 0.0, 0.0);
        let mut ks = [[0.0f64; 3]; 3];
        let (mut nr, mut nn, mut swr, mut swn) = (0.0, 0.0, 0.0, 0.0);
        let (mut pic, mut scenarios, mut triples) = (0.0, 0, 0);
        for (k, (_, frames)) in self.scenarios.iter().enumerate() {
            if include.is_some_and(|inc| !inc[k]) {
                continue;
            }
            scenarios += 1;
            for fr in &self.frames[frames.clone()] {
                let (mut ftp, mut ffp, mut ffn) = (0.0, 0.0, 0.0);
                for i in fr.triples.clone() {
                    let (x, flag) = (&self.items[i], flags[i]);
                    triples += 1;
                    if x.positive {
                        nr += 1.0;
                    } else {
                        nn += 1.0;
                    }
                    match (flag, x.positive) {
                        (true, true) => ftp += 1.0,
                        (true, false) => ffp += 1.0,
                        (false, true) => ffn += 1.0,
                        _ => {}
                    }
                    if x.prev.is_some_and(|p| flags[p as usize] != flag) {
                        if x.positive {
                            swr += 1.0;
                        } else {
                            swn += 1.0;
                        }
                    }
                }
                tp += ftp;
                fp += ffp;
                fn_ += ffn;
                for (k, acc) in ks.iter_mut().enumerate() {
                    if fr.lead >= 0 && fr.lead < 20 * (k as i64 + 1) {
                        acc[0] += ftp;
                        acc[1] += ffp;
                        acc[2] += ffn;
                    }
                }
                if (0..60).contains(&fr.lead) && !fr.triples.is_empty() && ftp + ffp + ffn > 0.0 {
                    pic += -(-(fr.lead as f64) / 60.0).exp() * (f1(ftp, ffp, ffn) + 1e-8).ln();
                }
            }
        }
        let wmota =
            if nr > 0.0 && nn > 0.0 { 1.0 - ((fn_ + swr) + (fp + swn) * nr / nn) / (2.0 * nr) } else { f64::NAN };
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
            triples,
            positives: nr as usize,
            negatives: nn as usize,
        }
    }

    /// Metrics of `scores` at threshold `tau` (an actor is risky when its score exceeds it).
    pub fn evaluate_at(&self, scores: &[f64], tau: f64, include: Option<&[bool]>) -> Metrics {
        let flags: Vec<bool> = scores.iter().map(|s| *s > tau).collect();
        self.evaluate(&flags, include, Some(tau))
    }

    /// The triple indices by decreasing score (the order [`Triples::best_threshold`] sweeps).
    pub fn by_score(scores: &[f64]) -> Vec<u32> {
        let mut order: Vec<u32> = (0..scores.len() as u32).collect();
        order.sort_by(|&a, &b| scores[b as usize].total_cmp(&scores[a as usize]));
        order
    }

    /// The threshold maximising OT-F1 over the scenarios `include` selects, among every distinct
    /// score (and below the smallest); `order` is [`Triples::by_score`] of `scores`. Of equal F1,
    /// the highest threshold is kept.
    pub fn best_threshold(&self, scores: &[f64], order: &[u32], include: Option<&[bool]>) -> f64 {
        let mut selected = vec![include.is_none(); self.items.len()];
        if let Some(inc) = include {
            for k in (0..self.scenarios.len()).filter(|&k| inc[k]) {
                selected[self.scenario_triples(k)].fill(true);
            }
        }
        let v: Vec<(f64, bool)> = order
            .iter()
            .map(|&i| i as usize)
            .filter(|&i| selected[i])
            .map(|i| (scores[i], self.items[i].positive))
            .collect();
        if v.is_empty() {
            return 0.0;
        }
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
}

/// Metrics of boolean predictions. Also returns the scenarios skipped for lacking ground truth.
pub fn score_flags(pred: &PerTriple<bool>, gt: &GroundTruth) -> (Metrics, Vec<String>) {
    let t = Triples::new(pred, gt);
    (t.evaluate(&Triples::values(pred, gt), None, None), t.skipped)
}

/// Metrics of scores at threshold `tau` (an actor is risky when its score exceeds it).
pub fn score_at(pred: &PerTriple<f64>, gt: &GroundTruth, tau: f64) -> (Metrics, Vec<String>) {
    let t = Triples::new(pred, gt);
    (t.evaluate_at(&Triples::values(pred, gt), tau, None), t.skipped)
}

/// The threshold maximising OT-F1 over all scenarios with ground truth.
pub fn best_threshold(pred: &PerTriple<f64>, gt: &GroundTruth) -> f64 {
    let t = Triples::new(pred, gt);
    let scores = Triples::values(pred, gt);
    t.best_threshold(&scores, &Triples::by_score(&scores), None)
}
