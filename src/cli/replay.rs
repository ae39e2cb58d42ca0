//! `planner replay`: closed-loop replay of one scenario, or of every scenario in a folder (in
//! parallel on all cores) with a summary table.

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;

use planner::config::Config;
use planner::sim::{replay, ReplayOptions, Report, Trace};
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
    /// Replan every K steps.
    #[arg(long, default_value_t = 1)]
    pub replan_every: usize,
    /// Other agents react (IDM along their lanes) instead of following their logs.
    #[arg(long)]
    pub reactive: bool,
    /// Config file (TOML); missing keys take the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

pub fn run(a: &ReplayArgs) -> anyhow::Result<()> {
    let cfg = super::load_config(a.config.as_deref())?;
    let opts = ReplayOptions { replan_every: a.replan_every, reactive: a.reactive };
    super::ensure_dir(&a.out)?;
    match (&a.scenario, &a.scenarios) {
        (Some(s), _) => {
            let report = replay_one(s, &a.out, &cfg, &opts)?;
            println!("{}", summary_line(&report));
            println!("wrote {}", a.out.display());
            Ok(())
        }
        (None, Some(dir)) => batch(dir, &a.out, &cfg, &opts),
        (None, None) => unreachable!("clap requires one of them"),
    }
}

/// Replays one scenario and writes its files into `out`.
pub fn replay_one(path: &Path, out: &Path, cfg: &Config, opts: &ReplayOptions) -> anyhow::Result<Report> {
    let scenario = super::load_scenario(path, cfg)?;
    let (report, trace) = replay(&scenario, cfg, opts, &path.display().to_string())?;
    super::ensure_dir(&out.to_path_buf())?;
    super::write(&out.join("report.json"), &serde_json::to_string_pretty(&report)?)?;
    super::write(&out.join("steps.csv"), &steps_csv(&trace))?;
    super::write(&out.join("replay.svg"), &planner::plot::replay::render(&scenario, &report, &trace)?)?;
    super::write(&out.join("replay-animated.svg"), &planner::plot::animation::render(&scenario, &trace))?;
    if scenario.commonroad.is_some() {
        super::write(
            &out.join("solution.xml"),
            &planner::io::solution::write(&scenario, &trace.steps, &cfg.commonroad)?,
        )?;
    }
    Ok(report)
}

fn steps_csv(trace: &Trace) -> String {
    let mut s = String::from("t,x,y,yaw,v,steer,accel,steer_rate,risk,agent_risk,min_distance,replanned,plan_status,scp_iterations,compute_ms\n");
    for l in &trace.steps {
        let status = l
            .plan_status
            .map(|p| serde_json::to_string(&p).unwrap_or_default().trim_matches('"').to_string())
            .unwrap_or_default();
        s.push_str(&format!(
            "{:.2},{:.4},{:.4},{:.5},{:.4},{:.5},{:.4},{:.5},{:.4},{:.4},{:.4},{},{},{},{:.3}\n",
            l.t,
            l.x,
            l.y,
            l.yaw,
            l.v,
            l.steer,
            l.accel,
            l.steer_rate,
            l.risk,
            l.agent_risk,
            l.min_distance,
            l.replanned as u8,
            status,
            l.scp_iterations,
            l.compute_ms
        ));
    }
    s
}

fn summary_line(r: &Report) -> String {
    format!(
        "{}: goal {}, collision {}, min distance {:.2} m, progress {:.1} m, comfort violations {}, p95 compute {:.1} ms, {:.0}x real time",
        r.scenario,
        goal_text(r),
        r.collision.as_ref().map_or("none".to_string(), |c| format!("with {} at {:.1} s", c.agent, c.t)),
        r.min_distance.value,
        r.progress,
        r.comfort.violating_steps,
        r.wall_clock.compute_ms_per_cycle.p95,
        r.wall_clock.realtime_factor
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
    p95_compute_ms: f64,
}

fn goal_text(r: &Report) -> String {
    match &r.goal {
        None => "-".into(),
        Some(g) => g.t.map_or("no".into(), |t| format!("yes at {t:.1} s")),
    }
}

fn batch(dir: &Path, out: &Path, cfg: &Config, opts: &ReplayOptions) -> anyhow::Result<()> {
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
    let results = super::parallel(files.len(), 1, stem, |i| replay_one(&files[i], &out.join(stem(i)), cfg, opts));
    let mut rows = Vec::new();
    let mut failures = Vec::new();
    for (f, r) in files.iter().zip(results) {
        match r {
            Ok(rep) => rows.push(Row {
                scenario: rep.scenario.clone(),
                goal: goal_text(&rep),
                collision: rep.collision.as_ref().map(|c| format!("{} at {:.1} s", c.agent, c.t)),
                min_distance: rep.min_distance.value,
                progress: rep.progress,
                comfort_violations: rep.comfort.violating_steps,
                p95_compute_ms: rep.wall_clock.compute_ms_per_cycle.p95,
            }),
            Err(e) => failures.push(format!("{}: {e:#}", f.display())),
        }
    }
    let mut table = format!(
        "{:<28} {:>14} {:>18} {:>12} {:>10} {:>8} {:>10}\n",
        "scenario", "goal", "collision", "min dist m", "progress m", "comfort", "p95 ms"
    );
    for r in &rows {
        table.push_str(&format!(
            "{:<28} {:>14} {:>18} {:>12.2} {:>10.1} {:>8} {:>10.1}\n",
            r.scenario,
            r.goal,
            r.collision.clone().unwrap_or_else(|| "none".into()),
            r.min_distance,
            r.progress,
            r.comfort_violations,
            r.p95_compute_ms
        ));
    }
    super::write(&out.join("summary.json"), &serde_json::to_string_pretty(&rows)?)?;
    super::write(&out.join("summary.txt"), &table)?;
    print!("{table}");
    if !failures.is_empty() {
        anyhow::bail!("{} of {} scenarios failed:\n{}", failures.len(), files.len(), failures.join("\n"));
    }
    Ok(())
}
