//! A reproducible parameter search under leave-one-town-out cross-validation.
//!
//! A search spec names config keys and the values to try: `grid:KEY=V1,V2;KEY2=V3,V4` (every
//! combination) or `coord:KEY=...;KEY2=...` (coordinate ascent: from the base config, each key in
//! turn takes its best value with the others fixed, passes repeat until nothing changes). Values
//! are TOML literals (`1.5`, `true`, `"exact"`; a bare word is a string).
//!
//! Every choice is made on training towns only: for each held-out town the search runs on the
//! other towns (each point's threshold and objective measured there) and the chosen point scores
//! the held-out town at its training threshold (nested cross-validation, the figures that
//! generalise). The search over all towns gives the values to ship. Every point evaluated is
//! recorded with its objective on each training set and its own leave-one-town-out figures.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::config::Config;
use crate::error::InputError;

use super::cv::{assemble, CvResult, Folds};
use super::metrics::{Metrics, Triples};

/// How the points are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Kind {
    Grid,
    Coordinate,
}

/// A parsed search spec.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Spec {
    pub kind: Kind,
    /// Config keys (dotted) and their candidate values (TOML literal text).
    pub keys: Vec<(String, Vec<String>)>,
}

/// Largest grid searched (a guard against typing one value list too many).
pub const MAX_GRID: usize = 2000;

fn spec_error(msg: impl Into<String>) -> InputError {
    InputError::new("--search", "", msg)
}

impl Spec {
    /// Parses `grid:K=a,b;K2=c` or `coord:...` (no prefix: grid).
    pub fn parse(text: &str) -> Result<Spec, InputError> {
        let (kind, body) = match text.split_once(':') {
            Some(("grid", b)) => (Kind::Grid, b),
            Some(("coord", b)) => (Kind::Coordinate, b),
            Some((k, _)) if !k.contains('=') => {
                return Err(spec_error(format!("expected `grid:` or `coord:` before the keys, found `{k}:`")))
            }
            _ => (Kind::Grid, text),
        };
        let mut keys: Vec<(String, Vec<String>)> = Vec::new();
        for part in body.split(';').map(str::trim).filter(|p| !p.is_empty()) {
            let Some((k, vs)) = part.split_once('=') else {
                return Err(spec_error(format!("expected KEY=V1,V2,... , found `{part}`")));
            };
            let values: Vec<String> = vs.split(',').map(|v| v.trim().to_string()).filter(|v| !v.is_empty()).collect();
            let k = k.trim().to_string();
            if values.is_empty() {
                return Err(spec_error(format!("no values for `{k}`")));
            }
            if keys.iter().any(|(x, _)| *x == k) {
                return Err(spec_error(format!("`{k}` given twice")));
            }
            keys.push((k, values));
        }
        if keys.is_empty() {
            return Err(spec_error("expected at least one KEY=V1,V2,..."));
        }
        let size: usize = keys.iter().map(|(_, v)| v.len()).product();
        if kind == Kind::Grid && size > MAX_GRID {
            return Err(spec_error(format!("the grid has {size} points, more than {MAX_GRID}")));
        }
        Ok(Spec { kind, keys })
    }
}

/// A TOML value from literal text; a bare word is a string.
fn literal(text: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {text}")) {
        Ok(mut t) => t.remove("v").unwrap_or_else(|| toml::Value::String(text.to_string())),
        Err(_) => toml::Value::String(text.to_string()),
    }
}

/// `cfg` with `key` (dotted, e.g. `field.maf.sigma_max`) set to the TOML literal `value`,
/// validated like a config file.
pub fn set(cfg: &Config, key: &str, value: &str) -> Result<Config, InputError> {
    let mut root = toml::Table::try_from(cfg).map_err(|e| InputError::new("--search", key, e.to_string()))?;
    let mut table = &mut root;
    let parts: Vec<&str> = key.split('.').collect();
    for p in &parts[..parts.len() - 1] {
        table = match table.get_mut(*p) {
            Some(toml::Value::Table(t)) => t,
            _ => return Err(InputError::new("--search", key, "no such config section")),
        };
    }
    let last = parts[parts.len() - 1];
    let Some(old) = table.get(last) else {
        return Err(InputError::new("--search", key, "no such config key"));
    };
    let new = match (old, literal(value)) {
        (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
        (_, v) => v,
    };
    if std::mem::discriminant(old) != std::mem::discriminant(&new) {
        return Err(InputError::new("--search", key, format!("expected a value like `{old}`, found `{value}`")));
    }
    table.insert(last.to_string(), new);
    let text = toml::to_string(&root).map_err(|e| InputError::new("--search", key, e.to_string()))?;
    Config::parse("--search", &text).map_err(|e| InputError { file: "--search".into(), position: None, ..e })
}

/// What the search maximises on a training set (each at the set's own best threshold).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Objective {
    /// Pooled OT-F1.
    OtF1,
    /// Pooled wMOTA.
    Wmota,
    /// Minus PIC.
    Pic,
    /// OT-F1 + wMOTA - PIC (percentage points, equal weights).
    Sum,
}

impl Objective {
    pub const NAMES: &'static [&'static str] = &["ot-f1", "wmota", "pic", "sum"];

    pub fn parse(s: &str) -> Option<Objective> {
        Some(match s {
            "ot-f1" => Objective::OtF1,
            "wmota" => Objective::Wmota,
            "pic" => Objective::Pic,
            "sum" => Objective::Sum,
            _ => return None,
        })
    }

    /// Higher is better.
    pub fn value(self, m: &Metrics) -> f64 {
        match self {
            Objective::OtF1 => m.ot_f1,
            Objective::Wmota => m.wmota,
            Objective::Pic => -m.pic,
            Objective::Sum => m.ot_f1 + m.wmota - m.pic,
        }
    }
}

/// One point evaluated, as recorded.
#[derive(Debug, Clone, Serialize)]
pub struct PointRecord {
    pub params: BTreeMap<String, String>,
    /// The objective on each training set: all towns but the named one, and `all`.
    pub objective: BTreeMap<String, f64>,
    /// This point's own leave-one-town-out figures (threshold per fold, parameters fixed).
    pub loto: Metrics,
}

/// The choice made without one town.
#[derive(Debug, Clone, Serialize)]
pub struct FoldChoice {
    pub held_out: String,
    pub params: BTreeMap<String, String>,
    /// The objective on the training towns.
    pub objective: f64,
    pub threshold: f64,
}

/// The outcome of a search.
#[derive(Debug, Clone, Serialize)]
pub struct SearchResult {
    pub spec: Spec,
    pub objective: Objective,
    /// Every point evaluated, in the order first evaluated.
    pub points: Vec<PointRecord>,
    /// The choice of each fold.
    pub folds: Vec<FoldChoice>,
    /// The choice on all towns (the values to ship) and its objective there.
    pub chosen: FoldChoice,
    /// Every town scored by the point chosen without it, at that fold's threshold.
    pub nested: CvResult,
}

/// What is kept of one evaluated point.
struct Evaluated {
    point: Vec<usize>,
    /// Per training set (fold k = all but town k; the last = all towns): objective, threshold.
    train: Vec<(f64, f64)>,
    /// Each triple flagged at the threshold of the fold that holds its town out.
    held_out_flags: Vec<bool>,
    loto: Metrics,
}

/// The points evaluated so far (each once), in first-use order.
struct Cache<'a, F> {
    spec: &'a Spec,
    objective: Objective,
    base: &'a Config,
    t: &'a Triples,
    folds: &'a Folds,
    /// Scenario masks of the training sets.
    masks: Vec<Vec<bool>>,
    score: F,
    index: BTreeMap<Vec<usize>, usize>,
    evaluated: Vec<Evaluated>,
}

impl<F: FnMut(&Config) -> anyhow::Result<Vec<f64>>> Cache<'_, F> {
    /// The id of `point` (value indices per key), evaluating it first if new.
    fn eval(&mut self, point: &[usize]) -> anyhow::Result<usize> {
        if let Some(&i) = self.index.get(point) {
            return Ok(i);
        }
        let (t, folds) = (self.t, self.folds);
        let mut cfg = self.base.clone();
        for ((key, values), &v) in self.spec.keys.iter().zip(point) {
            cfg = set(&cfg, key, &values[v])?;
        }
        let scores = (self.score)(&cfg)?;
        anyhow::ensure!(scores.len() == t.len(), "scores of a search point do not match the layout");
        let order = Triples::by_score(&scores);
        let train: Vec<(f64, f64)> = self
            .masks
            .iter()
            .map(|m| {
                let tau = t.best_threshold(&scores, &order, Some(m));
                (self.objective.value(&t.evaluate_at(&scores, tau, Some(m))), tau)
            })
            .collect();
        let mut flags = vec![false; t.len()];
        for s in 0..t.scenario_count() {
            let tau = train[folds.of_scenario[s]].1;
            for i in t.scenario_triples(s) {
                flags[i] = scores[i] > tau;
            }
        }
        let loto = t.evaluate(&flags, None, None);
        self.evaluated.push(Evaluated { point: point.to_vec(), train, held_out_flags: flags, loto });
        self.index.insert(point.to_vec(), self.evaluated.len() - 1);
        eprintln!("search point {}: {}", self.evaluated.len(), describe(self.spec, point));
        Ok(self.evaluated.len() - 1)
    }

    /// The objective of point `id` on training set `f`.
    fn train(&self, id: usize, f: usize) -> f64 {
        self.evaluated[id].train[f].0
    }
}

/// Runs `spec` from `base`; `score` gives the scores of a config in the layout of `t`.
pub fn run(
    spec: &Spec,
    objective: Objective,
    base: &Config,
    t: &Triples,
    folds: &Folds,
    score: impl FnMut(&Config) -> anyhow::Result<Vec<f64>>,
) -> anyhow::Result<SearchResult> {
    let n_folds = folds.towns.len();
    let masks: Vec<Vec<bool>> =
        (0..n_folds).map(|k| folds.mask(k, true)).chain(std::iter::once(vec![true; t.scenario_count()])).collect();
    let mut c = Cache { spec, objective, base, t, folds, masks, score, index: BTreeMap::new(), evaluated: Vec::new() };
    // The chosen point id of each training set.
    let mut chosen: Vec<usize> = Vec::with_capacity(n_folds + 1);
    match spec.kind {
        Kind::Grid => {
            let grid = cartesian(&spec.keys.iter().map(|(_, v)| v.len()).collect::<Vec<_>>());
            let ids: Vec<usize> = grid.iter().map(|p| c.eval(p)).collect::<anyhow::Result<_>>()?;
            for f in 0..=n_folds {
                // Ties keep the earlier point.
                chosen.push(ids.iter().copied().fold(ids[0], |b, i| if c.train(i, f) > c.train(b, f) { i } else { b }));
            }
        }
        Kind::Coordinate => {
            let start: Vec<usize> = spec
                .keys
                .iter()
                .map(|(k, values)| {
                    let current = lookup(base, k);
                    values.iter().position(|v| current.as_ref() == Some(&literal(v))).unwrap_or(0)
                })
                .collect();
            for f in 0..=n_folds {
                let mut cur = c.eval(&start)?;
                for _pass in 0..4 {
                    let mut changed = false;
                    for key in 0..spec.keys.len() {
                        for v in 0..spec.keys[key].1.len() {
                            let mut p = c.evaluated[cur].point.clone();
                            p[key] = v;
                            let id = c.eval(&p)?;
                            if c.train(id, f) > c.train(cur, f) {
                                (cur, changed) = (id, true);
                            }
                        }
                    }
                    if !changed {
                        break;
                    }
                }
                chosen.push(cur);
            }
        }
    }
    let params = |p: &[usize]| -> BTreeMap<String, String> {
        spec.keys.iter().zip(p).map(|((k, v), &i)| (k.clone(), v[i].clone())).collect()
    };
    let choice = |f: usize| {
        let e = &c.evaluated[chosen[f]];
        FoldChoice {
            held_out: folds.towns.get(f).cloned().unwrap_or_else(|| "none".into()),
            params: params(&e.point),
            objective: e.train[f].0,
            threshold: e.train[f].1,
        }
    };
    let mut flags = vec![false; t.len()];
    for s in 0..t.scenario_count() {
        let e = &c.evaluated[chosen[folds.of_scenario[s]]];
        for i in t.scenario_triples(s) {
            flags[i] = e.held_out_flags[i];
        }
    }
    let thresholds: Vec<f64> = (0..n_folds).map(|f| c.evaluated[chosen[f]].train[f].1).collect();
    let nested = assemble(t, folds, flags, &thresholds);
    let names: Vec<String> = folds.towns.iter().cloned().chain(std::iter::once("all".to_string())).collect();
    let points = c
        .evaluated
        .iter()
        .map(|e| PointRecord {
            params: params(&e.point),
            objective: names.iter().cloned().zip(e.train.iter().map(|x| x.0)).collect(),
            loto: e.loto.clone(),
        })
        .collect();
    Ok(SearchResult {
        spec: spec.clone(),
        objective,
        points,
        folds: (0..n_folds).map(choice).collect(),
        chosen: choice(n_folds),
        nested,
    })
}

/// The current value of a dotted key in `cfg`.
fn lookup(cfg: &Config, key: &str) -> Option<toml::Value> {
    let root = toml::Value::try_from(cfg).ok()?;
    key.split('.').try_fold(root, |v, p| v.get(p).cloned())
}

fn describe(spec: &Spec, p: &[usize]) -> String {
    spec.keys.iter().zip(p).map(|((k, v), &i)| format!("{k}={}", v[i])).collect::<Vec<_>>().join(" ")
}

/// Every combination of `sizes[i]` choices, the last index fastest.
fn cartesian(sizes: &[usize]) -> Vec<Vec<usize>> {
    let mut out = vec![vec![]];
    for &n in sizes {
        out = out.into_iter().flat_map(|p| (0..n).map(move |i| [p.clone(), vec![i]].concat())).collect();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_bad_ones_are_named() {
        let s = Spec::parse("coord:risk.score_margin=2,3.5; field.maf.sigma_max=0.5,1").unwrap();
        assert_eq!(s.kind, Kind::Coordinate);
        assert_eq!(s.keys[1], ("field.maf.sigma_max".to_string(), vec!["0.5".to_string(), "1".to_string()]));
        assert_eq!(Spec::parse("a=1,2;b=3").unwrap().kind, Kind::Grid);
        for bad in ["", "grid:", "random:a=1", "a", "a=", "a=1;a=2"] {
            assert!(Spec::parse(bad).is_err(), "{bad}");
        }
        assert_eq!(cartesian(&[2, 3]).len(), 6);
        assert_eq!(cartesian(&[2, 3])[1], [0, 1]);
    }

    #[test]
    fn keys_are_set_and_checked() {
        let c = set(&Config::default(), "field.maf.sigma_max", "2").unwrap();
        assert_eq!(c.field.maf.sigma_max, 2.0);
        let c = set(&c, "risk.visibility", "exact").unwrap();
        assert_eq!(c.risk.visibility, crate::config::VisibilityShape::Exact);
        assert_eq!(lookup(&c, "field.maf.sigma_max"), Some(toml::Value::Float(2.0)));
        let e = set(&c, "field.maf.sigma_maxx", "2").unwrap_err().to_string();
        assert!(e.contains("field.maf.sigma_maxx") && e.contains("no such config key"), "{e}");
        let e = set(&c, "field.maf.sigma_max", "wide").unwrap_err().to_string();
        assert!(e.contains("expected a value like"), "{e}");
        let e = set(&c, "field.maf.sigma_max", "-1").unwrap_err().to_string();
        assert!(e.starts_with("--search: field `field.maf.sigma_max`"), "{e}");
    }
}
