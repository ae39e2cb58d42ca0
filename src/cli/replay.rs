//! `planner replay`: closed-loop replay of one scenario, or of every scenario in a folder (in
//! parallel on all cores) with a summary table.

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;

use planner::config::Config;
use planner::sim::metrics::timing;
use planner::sim::{ClosedLoop, ReplayOptions, Report, Timing, Trace};
use planner::InputError;

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// One scenario file (TOML, or CommonRoad .xml: also writes DIR/solution.xml).
    #[arg(long, conflicts_with = "scenarios", required_unless_present = "scenarios")]
    pub scenario: Option<PathBuf>,
    /// A folder of scenarios: replay them all and write a summary.
    #[arg(long)]
    pub scenarios: Option<PathBuf>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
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
}

pub fn run(a: &ReplayArgs) -> anyhow::Result<()> {
    let cfg = super::load_config(a.config.as_deref())?;
    let opts = ReplayOptions {
        replan_every: a.replan_every,
        replan_period: a.replan_period,
        reactive: a.reactive,
        keep_perceptions: false,
    };
    super::ensure_dir(&a.out)?;
    match (&a.scenario, &a.scenarios) {
        (Some(s), _) => {
            let (report, timing) = replay_one(s, &a.out, &cfg, &opts)?;
            println!("{}", summary_line(&report, &timing));
            println!("wrote {}", a.out.display());
            Ok(())
        }
        (None, Some(dir)) => batch(dir, &a.out, &cfg, &opts, a.threads),
        (None, None) => unreachable!("clap requires one of them"),
    }
}

/// Replays one scenario and writes its files into `out`.
pub fn replay_one(path: &Path, out: &Path, cfg: &Config, opts: &ReplayOptions) -> anyhow::Result<(Report, Timing)> {
    let scenario = super::load_scenario(path, cfg)?;
    let started = std::time::Instant::now();
    let (report, trace) = ClosedLoop::new(&scenario, cfg, *opts, &path.display().to_string())?.run();
    let timing = timing(&trace, started.elapsed().as_secs_f64() * 1e3);
    super::ensure_dir(&out.to_path_buf())?;
    super::write(&out.join("report.json"), &serde_json::to_string_pretty(&report)?)?;
    super::write(&out.join("timing.json"), &serde_json::to_string_pretty(&timing)?)?;
    super::write(&out.join("timing.csv"), &timing_csv(&trace))?;
    super::write(&out.join("steps.csv"), &steps_csv(&trace))?;
    super::write(&out.join("replay.svg"), &planner::plot::replay::render(&scenario, &report, &trace)?)?;
    super::write(&out.join("replay-animated.svg"), &planner::plot::animation::render(&scenario, &trace))?;
    if scenario.commonroad.is_some() {
        super::write(
            &out.join("solution.xml"),
            &planner::io::solution::write(&scenario, &driven(&trace), &cfg.commonroad)?,
        )?;
    }
    Ok((report, timing))
}

/// The driven states with their times (for the solution file).
fn driven(trace: &Trace) -> Vec<(f64, planner::scene::VehicleState)> {
    trace.steps.iter().map(|s| (s.t, s.state)).collect()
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
        goal_text(r),
        r.collision.as_ref().map_or("none".to_string(), |c| format!("with {} at {:.1} s", c.agent, c.t)),
        r.min_distance.value,
        r.progress,
        r.comfort.violating_steps,
        timing.compute_ms_per_cycle.p95,
        timing.realtime_factor
    )
}

#[derive(Serialize)]
struct Row {
    scenario: String,
    /// "yes at T s", "no", or "-" without a goal.
    goal: String,
    collision: Option<String>,
    min_distance: f64,
    progress: f64,
    comfort_violations: usize,
}

fn goal_text(r: &Report) -> String {
    match &r.goal {
        None => "-".into(),
        Some(g) => g.t.map_or("no".into(), |t| format!("yes at {t:.1} s")),
    }
}

fn batch(dir: &Path, out: &Path, cfg: &Config, opts: &ReplayOptions, threads: Option<usize>) -> anyhow::Result<()> {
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
    let stem = |i: usize| files[i].file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    let results =
        super::parallel_with(threads, files.len(), 1, stem, |i| replay_one(&files[i], &out.join(stem(i)), cfg, opts));
    let mut rows = Vec::new();
    let mut timings = Vec::new();
    let mut failures = Vec::new();
    for (f, r) in files.iter().zip(results) {
        match r {
            Ok((rep, timing)) => {
                timings.push((rep.scenario.clone(), timing.compute_ms_per_cycle));
                rows.push(Row {
                    scenario: rep.scenario.clone(),
                    goal: goal_text(&rep),
                    collision: rep.collision.as_ref().map(|c| format!("{} at {:.1} s", c.agent, c.t)),
                    min_distance: rep.min_distance.value,
                    progress: rep.progress,
                    comfort_violations: rep.comfort.violating_steps,
                })
            }
            Err(e) => failures.push(format!("{}: {e:#}", f.display())),
        }
    }
    let mut table = format!(
        "{:<28} {:>14} {:>18} {:>12} {:>10} {:>8}\n",
        "scenario", "goal", "collision", "min dist m", "progress m", "comfort"
    );
    for r in &rows {
        table.push_str(&format!(
            "{:<28} {:>14} {:>18} {:>12.2} {:>10.1} {:>8}\n",
            r.scenario,
            r.goal,
            r.collision.clone().unwrap_or_else(|| "none".into()),
            r.min_distance,
            r.progress,
            r.comfort_violations,
        ));
    }
    let mut timing_table = format!("{:<28} {:>10} {:>10} {:>10}\n", "scenario", "p50 ms", "p95 ms", "max ms");
    for (name, p) in &timings {
        timing_table.push_str(&format!("{name:<28} {:>10.1} {:>10.1} {:>10.1}\n", p.p50, p.p95, p.max));
    }
    super::write(&out.join("timing.txt"), &timing_table)?;
    super::write(&out.join("summary.json"), &serde_json::to_string_pretty(&rows)?)?;
    super::write(&out.join("summary.txt"), &table)?;
    print!("{table}");
    if !failures.is_empty() {
        anyhow::bail!("{} of {} scenarios failed:\n{}", failures.len(), files.len(), failures.join("\n"));
    }
    Ok(())
}
