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
use planner::risk::scores::score;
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

/// Scores every loaded scenario on all cores; also returns the single-observation count.
fn score_all(data: &Loaded, method: Method, ablation: Ablation, cfg: &Config) -> (PerTriple<f64>, usize) {
    let results =
        super::parallel(data.states.len(), 50, |_| String::new(), |i| score(&data.states[i], method, ablation, cfg));
    let mut single = 0;
    let mut out = BTreeMap::new();
    for (st, s) in data.states.iter().zip(results) {
        single += s.single_observation;
        out.insert(st.name.clone(), s.scores);
    }
    (out, single)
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
    super::ensure_dir(&a.out)?;
    if a.cv.is_some() {
        return cross_validate(a, &cfg, &gt, &data);
    }
    if !a.table {
        let (scores, single) = score_all(&data, a.method, a.ablation, &cfg);
        let counts = Counts { single_observation_actor_frames: single, ..data.counts.clone() };
        let file = ScoresFile { method: a.method, ablation: a.ablation, counts, scores };
        super::write(&a.out.join("scores.json"), &serde_json::to_string(&file)?)?;
        return finish(&file, &gt, a.threshold, &a.out);
    }
    let mut lines = vec![table::header()];
    for (name, method, ablation) in TABLE {
        let (scores, _) = score_all(&data, method, ablation, &cfg);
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
fn cross_validate(a: &RiskbenchArgs, cfg: &Config, gt: &GroundTruth, data: &Loaded) -> anyhow::Result<()> {
    let runs: Vec<(&str, Method, Ablation)> =
        if a.table { TABLE.to_vec() } else { vec![("selected", a.method, a.ablation)] };
    let mut results = Vec::new();
    let mut files = Vec::new();
    for (name, method, ablation) in runs {
        let (scores, single) = score_all(data, method, ablation, cfg);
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
        let counts = Counts {
            single_observation_actor_frames: single,
            scenarios_without_ground_truth: layout.skipped.clone(),
            ..data.counts.clone()
        };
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
