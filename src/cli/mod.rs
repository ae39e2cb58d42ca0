//! Command-line definitions (clap derive) and dispatch.

mod eval;
mod field;
mod import;
pub mod plan;
mod replay;
mod risk;
mod summary;

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use clap::{Parser, Subcommand};

use planner::{Config, InputError};

#[derive(Debug, Parser)]
#[command(
    name = "planner",
    version,
    about = "MC-Risk: multi-component risk fields for risk identification and motion planning",
    long_about = "MC-Risk planner. Without a subcommand it plans (`planner --scenario x.toml --out DIR`); \
                  with no scenario it plans the bundled intersection scenario.",
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    #[command(flatten)]
    pub plan: plan::PlanArgs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Plan the ego trajectory with the risk-aware MPC: DIR/plan.json and DIR/plan.svg (the default).
    Plan(plan::PlanArgs),
    /// Closed-loop replay: DIR/report.json, steps.csv, replay.svg, replay-animated.svg (and solution.xml for CommonRoad).
    Replay(replay::ReplayCmd),
    /// Render the risk field of a scenario at one instant: DIR/field.svg and DIR/field.json.
    Field(field::FieldArgs),
    /// Risk identification along the ego's closed-loop path: DIR/risk.json and DIR/risk.svg.
    Risk(risk::RiskArgs),
    /// Risk identification on RiskBench and metric evaluation.
    #[command(subcommand)]
    Eval(eval::EvalCommand),
    /// Convert a scenario from another format into scenario TOML.
    #[command(subcommand)]
    Import(import::ImportCommand),
    /// Print the default configuration (every parameter with unit, default and source).
    Config,
}

pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        None => plan::run(&cli.plan),
        Some(Command::Plan(a)) => plan::run(&a),
        Some(Command::Field(a)) => field::run(&a),
        Some(Command::Replay(a)) => replay::run(&a),
        Some(Command::Eval(c)) => eval::run(&c),
        Some(Command::Risk(a)) => risk::run(&a),
        Some(Command::Import(c)) => import::run(&c),
        Some(Command::Config) => {
            print!("{}", planner::config::DEFAULT_TOML);
            Ok(())
        }
    }
}

/// Loads `--config` if given, else the defaults.
pub fn load_config(path: Option<&Path>) -> Result<Config, InputError> {
    match path {
        Some(p) => Config::load(p),
        None => Ok(Config::default()),
    }
}

/// Loads a scenario (TOML, or CommonRoad XML imported with the config's `[commonroad]`
/// parameters), printing the importer's notes on stderr.
pub fn load_scenario(path: &Path, cfg: &Config) -> Result<planner::scene::Scenario, InputError> {
    let (scenario, notes) = planner::io::scenario::load_with(path, &cfg.commonroad)?;
    for n in notes {
        eprintln!("note: {}: {n}", path.display());
    }
    Ok(scenario)
}

/// Runs `job(i)` for every `i < n` on all cores and returns the results in order (see
/// [`parallel_with`]).
pub fn parallel<T: Send>(
    n: usize,
    every: usize,
    label: impl Fn(usize) -> String + Sync,
    job: impl Fn(usize) -> T + Sync,
) -> Vec<T> {
    parallel_with(None, n, every, label, job)
}

/// Runs `job(i)` for every `i < n` on `threads` threads (all cores when None) and returns the
/// results in order. On a terminal a progress bar on stderr is redrawn every `every` finished
/// jobs, followed by `label(i)` of the job that just finished (when not empty).
pub fn parallel_with<T: Send>(
    threads: Option<usize>,
    n: usize,
    every: usize,
    label: impl Fn(usize) -> String + Sync,
    job: impl Fn(usize) -> T + Sync,
) -> Vec<T> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    let tty = std::io::stderr().is_terminal();
    let threads =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |c| c.get())).clamp(1, n.max(1));
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= n {
                    break;
                }
                let r = job(i);
                results.lock().unwrap()[i] = Some(r);
                let d = done.fetch_add(1, Ordering::SeqCst) + 1;
                if tty && (d.is_multiple_of(every.max(1)) || d == n) {
                    let filled = d * 30 / n;
                    let name = label(i);
                    let name = if name.is_empty() { name } else { format!(" {name:<30}") };
                    eprint!("\r[{}{}] {d}/{n}{name}", "#".repeat(filled), " ".repeat(30 - filled));
                    let _ = std::io::stderr().flush();
                }
            });
        }
    });
    if tty && n > 0 {
        eprintln!();
    }
    results.into_inner().unwrap().into_iter().map(|r| r.expect("every job ran")).collect()
}

/// The `--extent xmin,ymin,xmax,ymax` of a picture, checked.
pub fn extent(e: &Option<Vec<f64>>) -> Result<Option<planner::geometry::Aabb>, InputError> {
    let Some(v) = e else { return Ok(None) };
    let bad = |why: &str| InputError::new("--extent", "extent", format!("expected xmin,ymin,xmax,ymax [m]: {why}"));
    if v.len() != 4 {
        return Err(bad(&format!("found {} numbers", v.len())));
    }
    if v.iter().any(|x| !x.is_finite()) || v[2] <= v[0] || v[3] <= v[1] {
        return Err(bad("finite, with xmax > xmin and ymax > ymin"));
    }
    Ok(Some(planner::plot::heat::extent_of([v[0], v[1], v[2], v[3]])))
}

/// Creates the output directory.
pub fn ensure_dir(dir: &PathBuf) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("cannot create output directory {}: {e}", dir.display()))
}

/// Writes a file, naming it in the error.
pub fn write(path: &Path, contents: &str) -> anyhow::Result<()> {
    std::fs::write(path, contents).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))
}

/// The files with extension `ext` in `dir`, sorted.
pub fn list_files(dir: &Path, ext: &str) -> Result<Vec<PathBuf>, InputError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| InputError::new(dir.display().to_string(), "", format!("cannot read the folder: {e}")))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == ext))
        .collect();
    files.sort();
    Ok(files)
}
