//! Leave-one-town-out cross-validation: each town (the prefix of the scenario name) is held out
//! in turn; the threshold is chosen on the other towns only and applied to the held-out one.
//! Every scenario is thus scored by a model that did not see its town. Reported: each town's
//! metrics, the pooled held-out metrics (all towns' held-out flags evaluated together) and the
//! spread of each metric across towns.

use serde::Serialize;

use super::metrics::{Metrics, Triples};
use super::states::town_of;

/// The towns of a layout and the fold of each scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Folds {
    /// Town names, sorted.
    pub towns: Vec<String>,
    /// Per laid-out scenario, the index of its town.
    pub of_scenario: Vec<usize>,
}

impl Folds {
    /// One fold per town of the laid-out scenarios.
    pub fn by_town(t: &Triples) -> Folds {
        let mut towns: Vec<String> = t.scenario_names().map(|n| town_of(n).to_string()).collect();
        towns.sort();
        towns.dedup();
        let of_scenario = t.scenario_names().map(|n| towns.iter().position(|x| x == town_of(n)).unwrap_or(0)).collect();
        Folds { towns, of_scenario }
    }

    /// Scenario mask of town `k` (held out) or of every other town (`train`).
    pub fn mask(&self, k: usize, train: bool) -> Vec<bool> {
        self.of_scenario.iter().map(|&f| (f == k) != train).collect()
    }

    /// Triple mask of the scenarios of town `k`.
    fn triple_mask(&self, t: &Triples, k: usize) -> Vec<bool> {
        let mut m = vec![false; t.len()];
        for (s, &f) in self.of_scenario.iter().enumerate() {
            if f == k {
                m[t.scenario_triples(s)].fill(true);
            }
        }
        m
    }
}

/// One held-out town.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TownResult {
    pub town: String,
    /// Metrics of the town at the threshold chosen on the other towns.
    #[serde(flatten)]
    pub metrics: Metrics,
}

/// Mean, sample standard deviation, minimum and maximum of one metric across towns.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    pub mean: f64,
    pub std: f64,
    pub min: f64,
    pub max: f64,
}

impl Spread {
    pub fn of(v: &[f64]) -> Spread {
        let n = v.len().max(1) as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = if v.len() > 1 { v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) } else { 0.0 };
        let (min, max) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
        Spread { mean, std: var.sqrt(), min, max }
    }
}

/// The spread across towns of the headline metrics.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spreads {
    #[serde(rename = "OT-F1")]
    pub ot_f1: Spread,
    #[serde(rename = "wMOTA")]
    pub wmota: Spread,
    #[serde(rename = "PIC")]
    pub pic: Spread,
    #[serde(rename = "OT-F1-1s")]
    pub ot_f1_1s: Spread,
    #[serde(rename = "OT-F1-2s")]
    pub ot_f1_2s: Spread,
    #[serde(rename = "OT-F1-3s")]
    pub ot_f1_3s: Spread,
}

/// A cross-validated evaluation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CvResult {
    pub protocol: &'static str,
    /// Every scenario flagged by the fold that held its town out, evaluated together.
    pub pooled: Metrics,
    pub towns: Vec<TownResult>,
    pub spread: Spreads,
    /// The held-out flag of every triple (layout order).
    #[serde(skip)]
    pub flags: Vec<bool>,
}

/// Assembles a cross-validated result from each town's held-out flags (`flags[i]` set by the
/// fold of triple i's town) and thresholds.
pub fn assemble(t: &Triples, folds: &Folds, flags: Vec<bool>, thresholds: &[f64]) -> CvResult {
    let towns: Vec<TownResult> = folds
        .towns
        .iter()
        .enumerate()
        .map(|(k, town)| TownResult {
            town: town.clone(),
            metrics: t.evaluate(&flags, Some(&folds.mask(k, false)), Some(thresholds[k])),
        })
        .collect();
    let col = |f: fn(&Metrics) -> f64| Spread::of(&towns.iter().map(|r| f(&r.metrics)).collect::<Vec<_>>());
    let spread = Spreads {
        ot_f1: col(|m| m.ot_f1),
        wmota: col(|m| m.wmota),
        pic: col(|m| m.pic),
        ot_f1_1s: col(|m| m.ot_f1_1s),
        ot_f1_2s: col(|m| m.ot_f1_2s),
        ot_f1_3s: col(|m| m.ot_f1_3s),
    };
    let pooled = t.evaluate(&flags, None, None);
    CvResult { protocol: "leave-one-town-out", pooled, towns, spread, flags }
}

/// Leave-one-town-out evaluation of fixed scores: per town, the threshold that maximises OT-F1 on
/// the other towns.
pub fn leave_one_town_out(t: &Triples, folds: &Folds, scores: &[f64]) -> CvResult {
    let order = Triples::by_score(scores);
    let mut flags = vec![false; t.len()];
    let mut thresholds = Vec::with_capacity(folds.towns.len());
    for k in 0..folds.towns.len() {
        let tau = t.best_threshold(scores, &order, Some(&folds.mask(k, true)));
        for (i, held) in folds.triple_mask(t, k).into_iter().enumerate() {
            if held {
                flags[i] = scores[i] > tau;
            }
        }
        thresholds.push(tau);
    }
    assemble(t, folds, flags, &thresholds)
}
