//! `planner eval`: risk identification on RiskBench (scores, thresholds, metrics, tables), scoring
//! of any RiskBench prediction file, and merging of sharded runs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use serde::{Deserialize, Serialize};

use planner::risk::metrics::{best_threshold, score_at, score_flags, GroundTruth, Metrics, PerTriple};
use planner::risk::riskbench::{load_ground_truth, load_predictions, States};
use planner::risk::scores::{score, Ablation, Method};
use planner::InputError;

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
    #[arg(long, value_enum, default_value = "mc-risk")]
    pub method: Method,
    #[arg(long, value_enum, default_value = "none")]
    pub ablation: Ablation,
    /// Fixed threshold (default: the one maximising OT-F1).
    #[arg(long)]
    pub threshold: Option<f64>,
    /// Run only slice K of N (1-based), e.g. 3/8.
    #[arg(long)]
    pub shard: Option<String>,
    /// Evaluate every method and ablation and print one table in the paper's column order.
    #[arg(long)]
    pub table: bool,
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

/// Counts of what was skipped or degraded.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Counts {
    pub scenarios_read: usize,
    pub scenarios_failed: Vec<String>,
    pub scenarios_without_ground_truth: Vec<String>,
    pub single_observation_actor_frames: usize,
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

pub fn run(cmd: &EvalCommand) -> anyhow::Result<()> {
    match cmd {
        EvalCommand::Riskbench(a) if a.table => table(a),
        EvalCommand::Riskbench(a) => {
            let cfg = super::load_config(a.config.as_deref())?;
            let gt = load_ground_truth(&a.gt, &a.critical)?;
            let (scores, counts) =
                score_folder(&a.states, a.method, a.ablation, &cfg, parse_shard(a.shard.as_deref())?)?;
            let file = ScoresFile { method: a.method, ablation: a.ablation, counts, scores };
            super::ensure_dir(&a.out)?;
            super::write(&a.out.join("scores.json"), &serde_json::to_string(&file)?)?;
            finish(&file, &gt, a.threshold, &a.out)
        }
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

/// One scenario's scores, or why it could not be read.
type ScenarioResult = Result<(String, planner::risk::scores::ScenarioScores), String>;

/// Scores every state file of `dir` (or one shard of them) on all cores.
pub fn score_folder(
    dir: &Path,
    method: Method,
    ablation: Ablation,
    cfg: &planner::Config,
    shard: Option<(usize, usize)>,
) -> anyhow::Result<(PerTriple<f64>, Counts)> {
    let mut files = planner::risk::recording::scenario_paths(dir)?;
    if let Some((k, n)) = shard {
        files = files.into_iter().enumerate().filter(|(i, _)| i % n == k - 1).map(|(_, f)| f).collect();
    }
    let results: Vec<ScenarioResult> = super::parallel(
        files.len(),
        25,
        |_| String::new(),
        |i| {
            States::load_any(&files[i])
                .map(|st| (st.name.clone(), score(&st, method, ablation, cfg)))
                .map_err(|e| e.to_string())
        },
    );
    let mut scores = BTreeMap::new();
    let mut counts = Counts::default();
    for r in results {
        match r {
            Ok((name, s)) => {
                counts.scenarios_read += 1;
                counts.single_observation_actor_frames += s.single_observation;
                scores.insert(name, s.scores);
            }
            Err(e) => counts.scenarios_failed.push(e),
        }
    }
    // Failed scenarios are counted and skipped; but with none read there is nothing to evaluate.
    if counts.scenarios_read == 0 && !files.is_empty() {
        return Err(InputError::new(
            dir.display().to_string(),
            "",
            format!(
                "no scenario could be read ({} failed; the first: {})",
                counts.scenarios_failed.len(),
                counts.scenarios_failed[0]
            ),
        )
        .into());
    }
    Ok((scores, counts))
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
                fr.iter().map(|(f, a)| (f.clone(), a.iter().map(|(id, v)| (id.clone(), *v > tau)).collect())).collect(),
            )
        })
        .collect();
    super::write(&out.join("predictions.json"), &serde_json::to_string(&flags)?)?;
    let mf = MetricsFile { method: file.method, ablation: file.ablation, metrics: &m, counts: &counts };
    super::write(&out.join("metrics.json"), &serde_json::to_string_pretty(&mf)?)?;
    println!("{}", row(&format!("{:?}/{:?}", file.method, file.ablation), &m));
    Ok(())
}

fn header() -> String {
    format!(
        "{:<28} {:>8} {:>8} {:>8} {:>9} {:>9} {:>9}",
        "model", "OT-F1", "wMOTA", "PIC", "OT-F1-1s", "OT-F1-2s", "OT-F1-3s"
    )
}

fn row(name: &str, m: &Metrics) -> String {
    format!(
        "{:<28} {:>8.2} {:>8.2} {:>8.2} {:>9.2} {:>9.2} {:>9.2}",
        name, m.ot_f1, m.wmota, m.pic, m.ot_f1_1s, m.ot_f1_2s, m.ot_f1_3s
    )
}

/// All methods and ablations on one set, one table in the paper's column order.
fn table(a: &RiskbenchArgs) -> anyhow::Result<()> {
    let cfg = super::load_config(a.config.as_deref())?;
    let gt = load_ground_truth(&a.gt, &a.critical)?;
    let runs = [
        ("Random", Method::Random, Ablation::None),
        ("Range", Method::Range, Ablation::None),
        ("Kalman", Method::Kalman, Ablation::None),
        ("MC-Risk", Method::McRisk, Ablation::None),
        ("MC-Risk w/o vel-width", Method::McRisk, Ablation::NoVelocityWidth),
        ("MC-Risk w/o VRF", Method::McRisk, Ablation::NoVrf),
        ("MC-Risk w/o RPF", Method::McRisk, Ablation::NoRpf),
    ];
    let mut lines = vec![header()];
    super::ensure_dir(&a.out)?;
    for (name, method, ablation) in runs {
        let (scores, _) = score_folder(&a.states, method, ablation, &cfg, parse_shard(a.shard.as_deref())?)?;
        let tau = a.threshold.unwrap_or_else(|| best_threshold(&scores, &gt));
        let (m, _) = score_at(&scores, &gt, tau);
        lines.push(row(name, &m));
        eprintln!("{}", lines.last().unwrap());
    }
    let text = lines.join("\n") + "\n";
    super::write(&a.out.join("table.txt"), &text)?;
    print!("{text}");
    Ok(())
}
