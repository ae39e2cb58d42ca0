//! `planner eval`: risk identification on RiskBench (scores, thresholds, metrics, tables,
//! leave-one-town-out cross-validation), scoring of any RiskBench prediction file, and merging of
//! sharded runs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clap::builder::{PossibleValuesParser, TypedValueParser};
use clap::{Args, Subcommand};
use serde::{Deserialize, Serialize};

use planner::risk::cv::{leave_one_town_out, CvResult, Folds};
use planner::risk::dataset::{load_scenario, scenario_paths, Counts, Loaded};
use planner::risk::method::{Ablation, Method};
use planner::risk::metrics::{best_threshold, score_at, score_flags, GroundTruth, Metrics, PerTriple, Triples};
use planner::risk::riskbench::{load_ground_truth, load_predictions};
use planner::risk::scope::{mask, restrict, Mask};
use planner::risk::scores::score;
use planner::risk::search::{self, Objective, Spec};
use planner::risk::table;
use planner::{Config, InputError};

#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// Score every scenario of a RiskBench states folder (state files, or recording folders of the
    /// full per-frame format) and evaluate: DIR/metrics.json, DIR/predictions.json, DIR/scores.json.
    Riskbench(RiskbenchArgs),
    /// Evaluate a RiskBench prediction file (booleans).
    Score(ScoreArgs),
    /// Combine the scores of shards (`--shard K/N` runs) and evaluate them together.
    Merge(MergeArgs),
}

fn method_parser() -> impl TypedValueParser<Value = Method> {
    PossibleValuesParser::new(Method::NAMES).map(|s| s.parse::<Method>().expect("a listed name"))
}

fn ablation_parser() -> impl TypedValueParser<Value = Ablation> {
    PossibleValuesParser::new(Ablation::NAMES).map(|s| s.parse::<Ablation>().expect("a listed name"))
}

#[derive(Debug, Args)]
pub struct RiskbenchArgs {
    /// Folder of per-scenario state files (`*.json`) and/or recording folders (with `actors_data/`
    /// and `ego_data/`, found below it; named `<basic>_<variant>` in the
    /// `<basic>/variant_scenario/<variant>` layout).
    #[arg(long)]
    pub states: PathBuf,
    /// Ground-truth risky actors (GT_risk_collision.json).
    #[arg(long)]
    pub gt: PathBuf,
    /// Critical frames (GT_critical_point_collision.json).
    #[arg(long)]
    pub critical: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value = "mc-risk", value_parser = method_parser())]
    pub method: Method,
    #[arg(long, default_value = "none", value_parser = ablation_parser())]
    pub ablation: Ablation,
    /// Fixed threshold (default: the one maximising OT-F1, on the training towns with --cv).
    #[arg(long)]
    pub threshold: Option<f64>,
    /// Run only slice K of N (1-based), e.g. 3/8.
    #[arg(long)]
    pub shard: Option<String>,
    /// Evaluate every method and ablation and print one table in the paper's column order.
    #[arg(long)]
    pub table: bool,
    /// Cross-validation: `town` holds each town (the scenario name's prefix) out in turn and
    /// chooses the threshold on the other towns; reports per-town, pooled held-out and spread.
    #[arg(long, value_parser = ["town"])]
    pub cv: Option<String>,
    /// Parameter search under leave-one-town-out: `grid:KEY=V1,V2;KEY2=...` (every combination)
    /// or `coord:...` (coordinate ascent from the config). Each held-out town is scored by the
    /// point chosen on the other towns; DIR/search.json records every point.
    #[arg(long, conflicts_with_all = ["table", "threshold"])]
    pub search: Option<String>,
    /// What the search maximises on the training towns (at their best threshold).
    #[arg(long, default_value = "ot-f1", value_parser = PossibleValuesParser::new(Objective::NAMES))]
    pub objective: String,
    /// Evaluate only the actor-frames the ego's front camera sees (field of view `risk.fov`,
    /// occlusion by actors' boxes, range `risk.max_range`, polygon `risk.visibility`).
    #[arg(long)]
    pub visibility: bool,
    /// Config file (TOML) for the field parameters.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct ScoreArgs {
    #[arg(long)]
    pub predictions: PathBuf,
    #[arg(long)]
    pub gt: PathBuf,
    #[arg(long)]
    pub critical: PathBuf,
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Output folders of the shards.
    #[arg(long, num_args = 1.., required = true)]
    pub inputs: Vec<PathBuf>,
    #[arg(long)]
    pub gt: PathBuf,
    #[arg(long)]
    pub critical: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long)]
    pub threshold: Option<f64>,
}

/// What `scores.json` holds: enough to merge shards exactly.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ScoresFile {
    method: Method,
    ablation: Ablation,
    counts: Counts,
    scores: PerTriple<f64>,
}

#[derive(Serialize)]
struct MetricsFile<'a> {
    method: Method,
    ablation: Ablation,
    #[serde(flatten)]
    metrics: &'a Metrics,
    counts: &'a Counts,
}

/// One cross-validated run in `metrics.json`.
#[derive(Serialize)]
struct CvFile<'a> {
    model: &'a str,
    method: Method,
    ablation: Ablation,
    #[serde(flatten)]
    cv: &'a CvResult,
    counts: &'a Counts,
}

pub fn run(cmd: &EvalCommand) -> anyhow::Result<()> {
    match cmd {
        EvalCommand::Riskbench(a) => riskbench(a),
        EvalCommand::Score(a) => {
            let gt = load_ground_truth(&a.gt, &a.critical)?;
            let pred = load_predictions(&a.predictions)?;
            let (m, skipped) = score_flags(&pred, &gt);
            let counts =
                Counts { scenarios_read: pred.len(), scenarios_without_ground_truth: skipped, ..Counts::default() };
            println!("{}", serde_json::to_string_pretty(&serde_json::json!({"metrics": m, "counts": counts}))?);
            Ok(())
        }
        EvalCommand::Merge(a) => {
            let gt = load_ground_truth(&a.gt, &a.critical)?;
            let mut merged: Option<ScoresFile> = None;
            for dir in &a.inputs {
                let path = dir.join("scores.json");
                let text = std::fs::read_to_string(&path)
                    .map_err(|e| InputError::new(path.display().to_string(), "", format!("cannot read: {e}")))?;
                let part: ScoresFile = serde_json::from_str(&text)
                    .map_err(|e| InputError::new(path.display().to_string(), "", e.to_string()))?;
                merged = Some(match merged {
                    None => part,
                    Some(mut m) => {
                        if (m.method, m.ablation) != (part.method, part.ablation) {
                            return Err(InputError::new(
                                path.display().to_string(),
                                "method",
                                "shards of different methods or ablations",
                            )
                            .into());
                        }
                        m.scores.extend(part.scores);
                        m.counts.scenarios_read += part.counts.scenarios_read;
                        m.counts.single_observation_actor_frames += part.counts.single_observation_actor_frames;
                        m.counts.actor_frames += part.counts.actor_frames;
                        if let Some(v) = part.counts.actor_frames_visible {
                            *m.counts.actor_frames_visible.get_or_insert(0) += v;
                        }
                        m.counts.scenarios_failed.extend(part.counts.scenarios_failed);
                        m
                    }
                });
            }
            let m = merged.expect("clap requires at least one input");
            super::ensure_dir(&a.out)?;
            super::write(&a.out.join("scores.json"), &serde_json::to_string(&m)?)?;
            finish(&m, &gt, a.threshold, &a.out)
        }
    }
}

fn parse_shard(s: Option<&str>) -> Result<Option<(usize, usize)>, InputError> {
    let Some(s) = s else { return Ok(None) };
    let bad = || InputError::new("--shard", "shard", format!("expected K/N with 1 <= K <= N, found `{s}`"));
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n): (usize, usize) = (k.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if k == 0 || k > n {
        return Err(bad());
    }
    Ok(Some((k, n)))
}

/// Reads every scenario of `dir` (or one shard of them) on all cores.
fn load_folder(dir: &Path, shard: Option<(usize, usize)>) -> anyhow::Result<Loaded> {
    let mut files = scenario_paths(dir)?;
    if let Some((k, n)) = shard {
        files = files.into_iter().enumerate().filter(|(i, _)| i % n == k - 1).map(|(_, f)| f).collect();
    }
    let results = super::parallel(files.len(), 50, |_| String::new(), |i| load_scenario(&files[i]));
    Ok(Loaded::collect(dir, results)?)
}

/// What is scored: the loaded scenarios and, with `--visibility`, their visibility masks.
struct Scope<'a> {
    data: &'a Loaded,
    masks: Option<Vec<Mask>>,
}

impl<'a> Scope<'a> {
    fn new(data: &'a Loaded, cfg: &Config, visibility: bool) -> Scope<'a> {
        let n = data.states.len();
        let masks = visibility.then(|| super::parallel(n, 50, |_| String::new(), |i| mask(&data.states[i], &cfg.risk)));
        Scope { data, masks }
    }

    /// Scores every scenario on all cores (only the visible actor-frames with masks), with counts.
    fn score(&self, method: Method, ablation: Ablation, cfg: &Config) -> (PerTriple<f64>, Counts) {
        let states = &self.data.states;
        let results =
            super::parallel(states.len(), 50, |_| String::new(), |i| score(&states[i], method, ablation, cfg));
        let mut counts = self.data.counts.clone();
        let mut out = BTreeMap::new();
        for (i, (st, mut s)) in states.iter().zip(results).enumerate() {
            counts.single_observation_actor_frames += s.single_observation;
            counts.actor_frames += s.scores.values().map(|r| r.len()).sum::<usize>();
            if let Some(m) = &self.masks {
                restrict(&mut s.scores, st, &m[i]);
                *counts.actor_frames_visible.get_or_insert(0) += s.scores.values().map(|r| r.len()).sum::<usize>();
            }
            out.insert(st.name.clone(), s.scores);
        }
        (out, counts)
    }
}

/// The runs of `--table`: every method and ablation, in the paper's order.
const TABLE: [(&str, Method, Ablation); 7] = [
    ("Random", Method::Random, Ablation::None),
    ("Range", Method::Range, Ablation::None),
    ("Kalman", Method::Kalman, Ablation::None),
    ("MC-Risk", Method::McRisk, Ablation::None),
    ("MC-Risk w/o vel-width", Method::McRisk, Ablation::NoVelocityWidth),
    ("MC-Risk w/o VRF", Method::McRisk, Ablation::NoVrf),
    ("MC-Risk w/o RPF", Method::McRisk, Ablation::NoRpf),
];

fn riskbench(a: &RiskbenchArgs) -> anyhow::Result<()> {
    let cfg = super::load_config(a.config.as_deref())?;
    let gt = load_ground_truth(&a.gt, &a.critical)?;
    let data = load_folder(&a.states, parse_shard(a.shard.as_deref())?)?;
    let scope = Scope::new(&data, &cfg, a.visibility);
    super::ensure_dir(&a.out)?;
    if let Some(spec) = &a.search {
        return search(a, &Spec::parse(spec)?, &cfg, &gt, &scope);
    }
    if a.cv.is_some() {
        return cross_validate(a, &cfg, &gt, &scope);
    }
    if !a.table {
        let (scores, counts) = scope.score(a.method, a.ablation, &cfg);
        let file = ScoresFile { method: a.method, ablation: a.ablation, counts, scores };
        super::write(&a.out.join("scores.json"), &serde_json::to_string(&file)?)?;
        return finish(&file, &gt, a.threshold, &a.out);
    }
    let mut lines = vec![table::header()];
    for (name, method, ablation) in TABLE {
        let (scores, _) = scope.score(method, ablation, &cfg);
        let tau = a.threshold.unwrap_or_else(|| best_threshold(&scores, &gt));
        let (m, _) = score_at(&scores, &gt, tau);
        lines.push(table::row(name, &m));
        eprintln!("{}", lines.last().unwrap());
    }
    let text = lines.join("\n") + "\n";
    super::write(&a.out.join("table.txt"), &text)?;
    print!("{text}");
    Ok(())
}

/// `--cv town`: every run (one, or the table's) held out town by town.
fn cross_validate(a: &RiskbenchArgs, cfg: &Config, gt: &GroundTruth, scope: &Scope) -> anyhow::Result<()> {
    let runs: Vec<(&str, Method, Ablation)> =
        if a.table { TABLE.to_vec() } else { vec![("selected", a.method, a.ablation)] };
    let mut results = Vec::new();
    let mut files = Vec::new();
    for (name, method, ablation) in runs {
        let (scores, mut counts) = scope.score(method, ablation, cfg);
        let layout = Triples::new(&scores, gt);
        let folds = Folds::by_town(&layout);
        let values = Triples::values(&scores, gt);
        let cv = match a.threshold {
            Some(tau) => planner::risk::cv::assemble(
                &layout,
                &folds,
                values.iter().map(|s| *s > tau).collect(),
                &vec![tau; folds.towns.len()],
            ),
            None => leave_one_town_out(&layout, &folds, &values),
        };
        counts.scenarios_without_ground_truth = layout.skipped.clone();
        let name = if a.table { name.to_string() } else { format!("{method}/{ablation}") };
        eprintln!("{}", table::row(&name, &cv.pooled));
        if !a.table {
            write_flags(&a.out, &scores, gt, &cv.flags)?;
        }
        files.push((name.clone(), method, ablation, counts));
        results.push((name, cv));
    }
    let json: Vec<CvFile> = files
        .iter()
        .zip(&results)
        .map(|((name, method, ablation, counts), (_, cv))| CvFile {
            model: name,
            method: *method,
            ablation: *ablation,
            cv,
            counts,
        })
        .collect();
    if a.table {
        super::write(&a.out.join("metrics.json"), &serde_json::to_string_pretty(&json)?)?;
    } else {
        super::write(&a.out.join("metrics.json"), &serde_json::to_string_pretty(&json[0])?)?;
    }
    let mut lines = vec![format!("Leave-one-town-out, pooled held-out ({} towns)", results[0].1.towns.len())];
    lines.push(table::header());
    lines.extend(results.iter().map(|(n, cv)| table::row(n, &cv.pooled)));
    lines.push(String::new());
    lines.push(table::per_town(&results.iter().map(|(n, cv)| (n.clone(), cv)).collect::<Vec<_>>()));
    let text = lines.join("\n") + "\n";
    super::write(&a.out.join("table.txt"), &text)?;
    print!("{text}");
    Ok(())
}

/// `--search SPEC`: the search under leave-one-town-out, its nested figures and every point.
fn search(a: &RiskbenchArgs, spec: &Spec, cfg: &Config, gt: &GroundTruth, scope: &Scope) -> anyhow::Result<()> {
    let scope_keys = ["risk.fov", "risk.max_range", "risk.rays", "risk.visibility"];
    if let Some((k, _)) = spec.keys.iter().find(|(k, _)| a.visibility && scope_keys.contains(&k.as_str())) {
        return Err(
            InputError::new("--search", k, "the visibility scope defines what is evaluated: not searched").into()
        );
    }
    let objective = Objective::parse(&a.objective).expect("clap checks the name");
    let (scores, mut counts) = scope.score(a.method, a.ablation, cfg);
    let layout = Triples::new(&scores, gt);
    let folds = Folds::by_town(&layout);
    counts.scenarios_without_ground_truth = layout.skipped.clone();
    let result = search::run(spec, objective, cfg, &layout, &folds, |c| {
        let (s, _) = scope.score(a.method, a.ablation, c);
        Ok(Triples::values(&s, gt))
    })?;
    super::write(&a.out.join("search.json"), &serde_json::to_string_pretty(&result)?)?;
    let name = format!("{}/{}", a.method, a.ablation);
    let file = CvFile { model: &name, method: a.method, ablation: a.ablation, cv: &result.nested, counts: &counts };
    super::write(&a.out.join("metrics.json"), &serde_json::to_string_pretty(&file)?)?;
    write_flags(&a.out, &scores, gt, &result.nested.flags)?;
    let mut lines =
        vec![format!("Search ({} points), nested leave-one-town-out, pooled held-out", result.points.len())];
    lines.push(table::header());
    lines.push(table::row(&name, &result.nested.pooled));
    lines.push(String::new());
    lines.push(table::per_town(&[(name.clone(), &result.nested)]));
    lines.push(String::new());
    for f in result.folds.iter().chain(std::iter::once(&result.chosen)) {
        let p: Vec<String> = f.params.iter().map(|(k, v)| format!("{k}={v}")).collect();
        let set = if f.held_out == "none" { "all towns".to_string() } else { format!("without {}", f.held_out) };
        lines.push(format!("chosen {set:<13} {}", p.join(" ")));
    }
    let text = lines.join("\n") + "\n";
    super::write(&a.out.join("table.txt"), &text)?;
    print!("{text}");
    Ok(())
}

/// Writes `predictions.json` from flags in layout order (scenarios without ground truth left out).
fn write_flags(out: &Path, scores: &PerTriple<f64>, gt: &GroundTruth, flags: &[bool]) -> anyhow::Result<()> {
    let mut it = flags.iter();
    let pred: PerTriple<bool> = scores
        .iter()
        .filter(|(s, _)| gt.risky.contains_key(*s) && gt.critical.contains_key(*s))
        .map(|(s, fr)| {
            let frames = fr
                .iter()
                .map(|(f, a)| (*f, a.keys().map(|id| (id.clone(), *it.next().expect("one flag per triple"))).collect()))
                .collect();
            (s.clone(), frames)
        })
        .collect();
    super::write(&out.join("predictions.json"), &serde_json::to_string(&pred)?)
}

/// Picks the threshold, evaluates, writes metrics.json and predictions.json, prints the metrics.
fn finish(file: &ScoresFile, gt: &GroundTruth, threshold: Option<f64>, out: &Path) -> anyhow::Result<()> {
    let tau = threshold.unwrap_or_else(|| best_threshold(&file.scores, gt));
    let (m, skipped) = score_at(&file.scores, gt, tau);
    let mut counts = file.counts.clone();
    counts.scenarios_without_ground_truth = skipped;
    let flags: PerTriple<bool> = file
        .scores
        .iter()
        .map(|(s, fr)| {
            (
                s.clone(),
                fr.iter().map(|(f, a)| (*f, a.iter().map(|(id, v)| (id.clone(), *v > tau)).collect())).collect(),
            )
        })
        .collect();
    super::write(&out.join("predictions.json"), &serde_json::to_string(&flags)?)?;
    let mf = MetricsFile { method: file.method, ablation: file.ablation, metrics: &m, counts: &counts };
    super::write(&out.join("metrics.json"), &serde_json::to_string_pretty(&mf)?)?;
    println!("{}", table::row(&format!("{}/{}", file.method, file.ablation), &m));
    Ok(())
}
