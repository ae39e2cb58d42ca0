//! `planner replay`: closed-loop replay of one scenario (every ego of it at once), or of every
//! scenario in a folder (in parallel, optionally one shard of them) with a summary; `planner
//! replay merge` combines the summaries of shards.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};

use planner::config::Config;
use planner::io::solution::ProblemSolution;
use planner::sim::metrics::timing;
use planner::sim::{replay_all, ReplayOptions, Report, Timing, Trace};
use planner::InputError;

use super::summary::{self, Row, TimingRow};

#[derive(Debug, Args)]
#[command(args_conflicts_with_subcommands = true)]
pub struct ReplayCmd {
    #[command(subcommand)]
    pub sub: Option<ReplaySub>,
    #[command(flatten)]
    pub args: ReplayArgs,
}

#[derive(Debug, Subcommand)]
pub enum ReplaySub {
    /// Combine the summaries of shards (`replay --scenarios D --shard K/N` runs) into one.
    Merge(MergeArgs),
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Output folders of the shards.
    #[arg(long, num_args = 1.., required = true)]
    pub inputs: Vec<PathBuf>,
    /// Where to write the merged summary.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// One scenario file (TOML, or CommonRoad .xml: also writes DIR/solution.xml).
    #[arg(long, conflicts_with = "scenarios")]
    pub scenario: Option<PathBuf>,
    /// A folder of scenarios: replay them all and write a summary.
    #[arg(long)]
    pub scenarios: Option<PathBuf>,
    /// Output directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Replan every K scenario steps (default: every plan.dt seconds).
    #[arg(long, conflicts_with = "replan_period")]
    pub replan_every: Option<usize>,
    /// Replan every this many seconds (default: plan.dt).
    #[arg(long)]
    pub replan_period: Option<f64>,
    /// Other agents react (IDM along their lanes) instead of following their logs.
    #[arg(long)]
    pub reactive: bool,
    /// Config file (TOML); missing keys take the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Threads for a folder of scenarios (default: all cores); the files written do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Replay only shard K of N of the folder's scenarios (every N-th, from the K-th).
    #[arg(long)]
    pub shard: Option<String>,
    /// A Python with the CommonRoad reference tools (commonroad-io, commonroad-drivability-checker):
    /// check every solution file with them (default: $PLANNER_COMMONROAD_PYTHON, if set).
    #[arg(long)]
    pub check_with: Option<PathBuf>,
    /// The pictures' view, `xmin,ymin,xmax,ymax` [m] (default: fitted to the ego's path and the agents near it).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub extent: Option<Vec<f64>>,
    /// Also write a recording for Foxglove (MCAP: map, agents, ego, plan, field and plots per step).
    #[arg(long, conflicts_with = "scenarios")]
    pub mcap: Option<PathBuf>,
}

/// What to write besides the files every replay writes.
#[derive(Debug, Clone, Default)]
pub struct Extras {
    pub extent: Option<planner::geometry::Aabb>,
    pub mcap: Option<PathBuf>,
}

pub fn run(c: &ReplayCmd) -> anyhow::Result<()> {
    if let Some(ReplaySub::Merge(m)) = &c.sub {
        return summary::merge(&m.inputs, &m.out);
    }
    let a = &c.args;
    let out = a.out.clone().ok_or_else(|| InputError::new("--out", "out", "expected an output directory"))?;
    let cfg = super::load_config(a.config.as_deref())?;
    let opts = ReplayOptions {
        replan_every: a.replan_every,
        replan_period: a.replan_period,
        reactive: a.reactive,
        keep_perceptions: false,
    };
    super::ensure_dir(&out)?;
    let check = a.check_with.clone().or_else(|| std::env::var_os("PLANNER_COMMONROAD_PYTHON").map(PathBuf::from));
    match (&a.scenario, &a.scenarios) {
        (Some(s), _) => {
            let extras = Extras { extent: super::extent(&a.extent)?, mcap: a.mcap.clone() };
            let done = replay_one(s, &out, &cfg, &opts, &extras)?;
            for (r, t) in &done.runs {
                println!("{}", summary_line(r, t));
            }
            if let (Some(py), Some(sol)) = (&check, &done.solution) {
                let checks = summary::check(py, &[(s.clone(), sol.clone(), done.logged.clone())], &out)?;
                println!("reference checks: {}", serde_json::to_string(&checks[0])?);
            }
            println!("wrote {}", out.display());
            Ok(())
        }
        (None, Some(dir)) => {
            let extras = Extras { extent: super::extent(&a.extent)?, mcap: None };
            batch(dir, &out, &cfg, &opts, a, &extras, check.as_deref())
        }
        (None, None) => {
            Err(InputError::new("--scenario", "scenario", "expected --scenario FILE or --scenarios FOLDER").into())
        }
    }
}

/// What one scenario's replay wrote.
pub struct Replayed {
    /// Each ego's report and timing (the main ego first).
    pub runs: Vec<(Report, Timing)>,
    /// The solution file, for CommonRoad scenarios.
    pub solution: Option<PathBuf>,
    /// The logged egos' obstacle ids (not traffic, left out of the reference checks).
    pub logged: Vec<String>,
}

/// Replays one scenario and writes its files into `out` (the main ego's; each further ego's in
/// `out/problem-<id>/`).
pub fn replay_one(
    path: &Path,
    out: &Path,
    cfg: &Config,
    opts: &ReplayOptions,
    extras: &Extras,
) -> anyhow::Result<Replayed> {
    let scenario = super::load_scenario(path, cfg)?;
    let started = std::time::Instant::now();
    // The perceptions are kept for the animation's field frames and the recording.
    let opts = ReplayOptions { keep_perceptions: true, ..*opts };
    let runs = replay_all(&scenario, cfg, &opts, &path.display().to_string())?;
    let total_ms = started.elapsed().as_secs_f64() * 1e3;
    super::ensure_dir(&out.to_path_buf())?;
    let egos = scenario.egos();
    let mut solutions = Vec::new();
    let mut reports = Vec::new();
    for (k, ((report, trace), (ego, problem, _))) in runs.iter().zip(&egos).enumerate() {
        let dir = if k == 0 { out.to_path_buf() } else { out.join(format!("problem-{}", problem.unwrap_or(k as i64))) };
        super::ensure_dir(&dir)?;
        let timing = timing(trace, total_ms);
        super::write(&dir.join("report.json"), &serde_json::to_string_pretty(report)?)?;
        super::write(&dir.join("timing.json"), &serde_json::to_string_pretty(&timing)?)?;
        super::write(&dir.join("timing.csv"), &timing_csv(trace))?;
        super::write(&dir.join("steps.csv"), &steps_csv(trace))?;
        if k == 0 {
            write_pictures(&dir, &scenario, report, trace, cfg, extras)?;
        }
        if let Some(id) = problem {
            solutions.push(ProblemSolution {
                planning_problem_id: *id,
                body: &ego.body,
                states: trace.steps.iter().map(|s| (s.t, s.state)).collect(),
            });
        }
        reports.push((report.clone(), timing));
    }
    let solution = if scenario.commonroad.is_some() {
        let p = out.join("solution.xml");
        super::write(&p, &planner::io::solution::write(&scenario, &solutions, &cfg.commonroad)?)?;
        Some(p)
    } else {
        None
    };
    let logged = egos.iter().filter_map(|e| e.2.map(|a| a.id.clone())).collect();
    Ok(Replayed { runs: reports, solution, logged })
}

/// replay.svg, replay-animated.svg and, on request, the MCAP recording of the main ego's run.
fn write_pictures(
    dir: &Path,
    scenario: &planner::scene::Scenario,
    report: &Report,
    trace: &Trace,
    cfg: &Config,
    extras: &Extras,
) -> anyhow::Result<()> {
    use planner::plot::{animation, replay};
    super::write(&dir.join("replay.svg"), &replay::render(scenario, report, trace, extras.extent)?)?;
    let (samples, _) = replay::sample_steps(trace);
    let ext = extras.extent.unwrap_or_else(|| replay::fit_extent(scenario, trace, &samples));
    let grid = animation::frame_grid(&ext, cfg.grid.resolution);
    // One field frame every half second (or every step, when steps are longer), the fields the
    // recording holds.
    let every = planner::record::field_every(trace.dt);
    let frames = animation::field_frames(scenario, trace, cfg, &grid, every);
    super::write(&dir.join("replay-animated.svg"), &animation::render(scenario, trace, &grid, &frames, extras.extent))?;
    if let Some(path) = &extras.mcap {
        planner::record::write(path, scenario, trace, cfg)?;
    }
    Ok(())
}

fn steps_csv(trace: &Trace) -> String {
    let mut s = String::from(
        "t,rear_x,rear_y,centre_x,centre_y,yaw,v,steer,accel,steer_rate,risk,agent_risk,min_distance,replanned,plan_status,scp_iterations\n",
    );
    for (k, l) in trace.steps.iter().enumerate() {
        let status = l
            .plan_status
            .map(|p| serde_json::to_string(&p).unwrap_or_default().trim_matches('"').to_string())
            .unwrap_or_default();
        let (r, c) = (l.state.pose.rear_axle, trace.centre(k));
        s.push_str(&format!(
            "{:.3},{:.4},{:.4},{:.4},{:.4},{:.5},{:.4},{:.5},{:.4},{:.5},{:.4},{:.4},{:.4},{},{},{}\n",
            l.t,
            r.x,
            r.y,
            c.x,
            c.y,
            l.state.pose.yaw,
            l.state.v,
            l.state.steer,
            l.accel,
            l.steer_rate,
            l.risk,
            l.agent_risk,
            l.min_distance,
            l.replanned as u8,
            status,
            l.scp_iterations,
        ));
    }
    s
}

/// Wall-clock time of each replan (kept out of steps.csv, which is the same for the same input).
fn timing_csv(trace: &Trace) -> String {
    let mut s = String::from("t,compute_ms\n");
    for l in trace.steps.iter().filter(|l| l.replanned) {
        s.push_str(&format!("{:.3},{:.3}\n", l.t, l.compute_ms));
    }
    s
}

fn summary_line(r: &Report, timing: &Timing) -> String {
    format!(
        "{}: goal {}, collision {}, min distance {:.2} m, progress {:.1} m, comfort violations {}, p95 compute {:.1} ms, {:.0}x real time",
        r.scenario,
        summary::goal_text(r),
        r.collision.as_ref().map_or("none".to_string(), |c| format!("with {} at {:.1} s ({})", c.agent, c.t, c.kind.text())),
        r.min_distance.value,
        r.progress,
        r.comfort.violating_steps,
        timing.compute_ms_per_cycle.p95,
        timing.realtime_factor
    )
}

/// Parses `K/N` (1 <= K <= N).
fn parse_shard(s: &str) -> Result<(usize, usize), InputError> {
    let bad = || InputError::new("--shard", "shard", format!("expected K/N with 1 <= K <= N, found `{s}`"));
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let (k, n): (usize, usize) = (k.trim().parse().map_err(|_| bad())?, n.trim().parse().map_err(|_| bad())?);
    if k == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

fn batch(
    dir: &Path,
    out: &Path,
    cfg: &Config,
    opts: &ReplayOptions,
    a: &ReplayArgs,
    extras: &Extras,
    check: Option<&Path>,
) -> anyhow::Result<()> {
    let mut files = super::list_files(dir, "toml")?;
    files.extend(super::list_files(dir, "xml")?);
    files.sort();
    if files.is_empty() {
        return Err(InputError::new(
            dir.display().to_string(),
            "",
            "expected at least one scenario (.toml, or CommonRoad .xml) in the folder",
        )
        .into());
    }
    if let Some(s) = &a.shard {
        let (k, n) = parse_shard(s)?;
        files = files.into_iter().enumerate().filter(|(i, _)| i % n == k - 1).map(|(_, f)| f).collect();
    }
    let keys: Vec<String> = files.iter().map(|f| summary::key(f)).collect();
    let results = super::parallel_with(
        a.threads,
        files.len(),
        1,
        |i| keys[i].clone(),
        |i| replay_one(&files[i], &out.join(&keys[i]), cfg, opts, extras),
    );
    let mut rows = Vec::new();
    let mut timings = Vec::new();
    let mut to_check = Vec::new();
    // `checked[j]` is the row of the j-th solution to check.
    let mut checked = Vec::new();
    for ((f, k), r) in files.iter().zip(&keys).zip(results) {
        match r {
            Ok(done) => {
                if let Some(sol) = &done.solution {
                    to_check.push((f.clone(), sol.clone(), done.logged.clone()));
                    checked.push(rows.len());
                }
                timings.push(TimingRow::of(k, &done.runs));
                rows.push(Row::of(k, &done.runs));
            }
            Err(e) => rows.push(Row::failed(k, &format!("{e:#}"))),
        }
    }
    if let Some(py) = check {
        for (row, c) in checked.into_iter().zip(summary::check(py, &to_check, out)?) {
            rows[row].checks = Some(c);
        }
    }
    summary::write(out, &rows, &timings)?;
    print!("{}", summary::table(&rows));
    Ok(())
}
