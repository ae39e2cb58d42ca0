//! The summary of a batch replay: one row per scenario (summary.json/.txt, the same for the same
//! input), one timing row per scenario (timing.json/.txt, wall clock), the CommonRoad reference
//! checks of the solution files, and the merge of shards' summaries.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::Value;

use planner::sim::metrics::{percentiles, CollisionKind};
use planner::sim::{Report, Timing};
use planner::InputError;

/// The reference checker (commonroad-io + commonroad-drivability-checker), written next to the
/// summary when it is run.
const CHECKER: &str = include_str!("../../tests/commonroad/check_solutions.py");

/// One scenario's outcome over all its egos.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Row {
    pub scenario: String,
    /// Why the scenario could not be loaded or replayed (then every other field is empty).
    pub error: Option<String>,
    pub egos: usize,
    /// The main ego's goal: "yes at T s", "no: WHY" (the parts that failed where the ego came
    /// closest, see `GoalMiss::text`), or "-" without a goal.
    pub goal: String,
    /// Egos with a goal, and those that reached it.
    pub goals: usize,
    pub goals_reached: usize,
    /// The first collision of any ego: "AGENT at T s, KIND" (who drove into whom).
    pub collision: Option<String>,
    /// Egos that collided, and those of them that drove into an agent (a later ego's collision is
    /// not in `collision` when an earlier one collided first).
    #[serde(default)]
    pub egos_collided: usize,
    #[serde(default)]
    pub egos_into_agent: usize,
    /// The smallest distance to an agent [m] (None: no agent ever present).
    pub min_distance: Option<f64>,
    /// The largest off-road time of an ego [s].
    pub offroad_time: f64,
    /// The main ego's progress along its route [m].
    pub progress: f64,
    pub comfort_violations: usize,
    /// Steps of every ego braking below the comfort limit (nuPlan's -4.05 m/s^2), and those of
    /// them with an agent ahead that braking at that limit could not have kept clear of
    /// (`report.json` `hard_braking` lists each step).
    #[serde(default)]
    pub hard_braking: usize,
    #[serde(default)]
    pub hard_braking_unavoidable: usize,
    pub fallbacks: usize,
    /// The reference checker's verdicts on the solution file (with `--check-with`).
    pub checks: Option<Value>,
}

impl Row {
    pub fn of(scenario: &str, runs: &[(Report, Timing)]) -> Row {
        let reports: Vec<&Report> = runs.iter().map(|(r, _)| r).collect();
        let first_collision = reports
            .iter()
            .filter_map(|r| r.collision.as_ref())
            .min_by(|a, b| a.t.total_cmp(&b.t).then_with(|| a.agent.cmp(&b.agent)));
        Row {
            scenario: scenario.to_string(),
            error: None,
            egos: reports.len(),
            goal: reports.first().map_or("-".into(), |r| goal_text(r)),
            goals: reports.iter().filter(|r| r.goal.is_some()).count(),
            goals_reached: reports.iter().filter(|r| r.goal.as_ref().is_some_and(|g| g.reached)).count(),
            collision: first_collision.map(|c| format!("{} at {:.1} s, {}", c.agent, c.t, c.kind.text())),
            egos_collided: reports.iter().filter(|r| r.collision.is_some()).count(),
            egos_into_agent: reports
                .iter()
                .filter(|r| r.collision.as_ref().is_some_and(|c| c.kind == CollisionKind::EgoIntoAgent))
                .count(),
            min_distance: Some(reports.iter().map(|r| r.min_distance.value).fold(f64::INFINITY, f64::min))
                .filter(|d| d.is_finite()),
            offroad_time: reports.iter().map(|r| r.offroad_time).fold(0.0, f64::max),
            progress: reports.first().map_or(0.0, |r| r.progress),
            comfort_violations: reports.iter().map(|r| r.comfort.violating_steps).sum(),
            hard_braking: reports.iter().map(|r| r.hard_braking.len()).sum(),
            hard_braking_unavoidable: reports
                .iter()
                .map(|r| r.hard_braking.iter().filter(|h| h.unavoidable).count())
                .sum(),
            fallbacks: reports.iter().map(|r| r.fallbacks).sum(),
            checks: None,
        }
    }

    pub fn failed(scenario: &str, error: &str) -> Row {
        Row {
            scenario: scenario.to_string(),
            error: Some(error.to_string()),
            egos: 0,
            goal: "-".into(),
            goals: 0,
            goals_reached: 0,
            collision: None,
            egos_collided: 0,
            egos_into_agent: 0,
            min_distance: None,
            offroad_time: 0.0,
            progress: 0.0,
            comfort_violations: 0,
            hard_braking: 0,
            hard_braking_unavoidable: 0,
            fallbacks: 0,
            checks: None,
        }
    }

    /// Whether the reference checker accepted the solution (None: not checked).
    pub fn check_passed(&self) -> Option<bool> {
        self.checks.as_ref().map(|c| c.get("passed").and_then(Value::as_bool).unwrap_or(false))
    }
}

/// One scenario's compute time: the percentiles over every planning cycle of all its egos.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TimingRow {
    pub scenario: String,
    pub p50_ms: f64,
    pub p95_ms: f64,
    pub max_ms: f64,
    pub total_ms: f64,
    pub realtime_factor: f64,
}

impl TimingRow {
    pub fn of(scenario: &str, runs: &[(Report, Timing)]) -> TimingRow {
        let cycles = percentiles(runs.iter().flat_map(|(_, t)| t.cycles_ms.iter().copied()).collect());
        TimingRow {
            scenario: scenario.to_string(),
            p50_ms: cycles.p50,
            p95_ms: cycles.p95,
            max_ms: cycles.max,
            total_ms: runs.iter().map(|(_, t)| t.total_ms).fold(0.0, f64::max),
            realtime_factor: runs.iter().map(|(_, t)| t.realtime_factor).fold(f64::INFINITY, f64::min),
        }
    }
}

/// A scenario's key: its file name without `.xml`/`.toml` and a further `.cr`.
pub fn key(path: &Path) -> String {
    let name = path.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    let name = name.strip_suffix(".xml").or_else(|| name.strip_suffix(".toml")).unwrap_or(&name);
    name.strip_suffix(".cr").unwrap_or(name).to_string()
}

pub fn goal_text(r: &Report) -> String {
    match &r.goal {
        None => "-".into(),
        Some(g) => match (g.t, &g.missed) {
            (Some(t), _) => format!("yes at {t:.1} s"),
            (None, Some(m)) => format!("no: {}", m.text()),
            (None, None) => "no".into(),
        },
    }
}

/// Runs the reference checker on (scenario, solution, logged ego ids) triples, in parallel
/// processes; one verdict per triple, in order.
pub fn check(python: &Path, pairs: &[(PathBuf, PathBuf, Vec<String>)], out: &Path) -> anyhow::Result<Vec<Value>> {
    if pairs.is_empty() {
        return Ok(Vec::new());
    }
    let script = out.join("check_solutions.py");
    super::write(&script, CHECKER)?;
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let chunk = pairs.len().div_ceil(cores);
    let chunks: Vec<&[(PathBuf, PathBuf, Vec<String>)]> = pairs.chunks(chunk).collect();
    let results = super::parallel_with(
        Some(chunks.len()),
        chunks.len(),
        1,
        |_| String::new(),
        |i| check_chunk(python, &script, chunks[i]),
    );
    let mut verdicts = Vec::new();
    for r in results {
        verdicts.extend(r?);
    }
    Ok(verdicts)
}

fn check_chunk(python: &Path, script: &Path, pairs: &[(PathBuf, PathBuf, Vec<String>)]) -> anyhow::Result<Vec<Value>> {
    let mut cmd = std::process::Command::new(python);
    cmd.arg(script);
    for (scenario, solution, logged) in pairs {
        cmd.arg(scenario).arg(solution);
        // The checker names a scenario by its file name without the last extension.
        let name = scenario.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        let name = name.rsplit_once('.').map_or(name.clone(), |(n, _)| n.to_string());
        for id in logged {
            cmd.arg("--ignore-obstacle").arg(format!("{name}:{id}"));
        }
    }
    let output = cmd
        .output()
        .map_err(|e| InputError::new("--check-with", "check_with", format!("cannot run {}: {e}", python.display())))?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    let mut lines: Vec<Value> = stdout.lines().filter_map(|l| serde_json::from_str(l).ok()).collect();
    if lines.is_empty() && !pairs.is_empty() {
        return Err(InputError::new(
            "--check-with",
            "check_with",
            format!(
                "expected a Python with commonroad-io and commonroad-drivability-checker; {} printed: {}",
                python.display(),
                stderr.lines().last().unwrap_or("nothing")
            ),
        )
        .into());
    }
    // A checker that died part-way leaves the rest unchecked: failed, with the reason.
    while lines.len() < pairs.len() {
        lines.push(serde_json::json!({"passed": false, "error": stderr.lines().last().unwrap_or("no verdict")}));
    }
    Ok(lines)
}

/// Writes summary.json, summary.txt, timing.json and timing.txt (rows sorted by scenario).
pub fn write(out: &Path, rows: &[Row], timings: &[TimingRow]) -> anyhow::Result<()> {
    let mut rows = rows.to_vec();
    rows.sort_by(|a, b| a.scenario.cmp(&b.scenario));
    let mut timings = timings.to_vec();
    timings.sort_by(|a, b| a.scenario.cmp(&b.scenario));
    super::write(&out.join("summary.json"), &serde_json::to_string_pretty(&rows)?)?;
    super::write(&out.join("summary.txt"), &table(&rows))?;
    super::write(&out.join("timing.json"), &serde_json::to_string_pretty(&timings)?)?;
    super::write(&out.join("timing.txt"), &timing_table(&timings))?;
    Ok(())
}

/// The summary table, with totals at the end.
pub fn table(rows: &[Row]) -> String {
    let mut s = format!(
        "{:<44} {:>4} {:>14} {:>44} {:>10} {:>9} {:>10} {:>7} {:>6}\n",
        "scenario", "egos", "goal", "collision", "min dist m", "offroad s", "progress m", "comfort", "check"
    );
    for r in rows {
        if let Some(e) = &r.error {
            s.push_str(&format!("{:<44} FAILED: {}\n", r.scenario, e.lines().next().unwrap_or("")));
            continue;
        }
        let check = match r.check_passed() {
            None => "-",
            Some(true) => "pass",
            Some(false) => "FAIL",
        };
        s.push_str(&format!(
            "{:<44} {:>4} {:>14} {:>44} {:>10} {:>9.1} {:>10.1} {:>7} {:>6}\n",
            r.scenario,
            r.egos,
            r.goal,
            match (&r.collision, r.egos_collided) {
                (None, _) => "none".to_string(),
                (Some(c), n) if n > 1 => format!("{c} (+{} more {})", n - 1, if n == 2 { "ego" } else { "egos" }),
                (Some(c), _) => c.clone(),
            },
            r.min_distance.map_or("-".into(), |d| format!("{d:.2}")),
            r.offroad_time,
            r.progress,
            r.comfort_violations,
            check
        ));
    }
    let ran: Vec<&Row> = rows.iter().filter(|r| r.error.is_none()).collect();
    let checked: Vec<bool> = ran.iter().filter_map(|r| r.check_passed()).collect();
    s.push_str(&format!(
        "\nran {}/{} scenarios; goals reached {}/{}; {} with a collision ({} egos collided, {} of them into an agent); \
         {} off the road; checker passed {}/{}; braking below -4.05 m/s^2 in {} steps ({} with a collision ahead otherwise)\n",
        ran.len(),
        rows.len(),
        ran.iter().map(|r| r.goals_reached).sum::<usize>(),
        ran.iter().map(|r| r.goals).sum::<usize>(),
        ran.iter().filter(|r| r.collision.is_some()).count(),
        ran.iter().map(|r| r.egos_collided).sum::<usize>(),
        ran.iter().map(|r| r.egos_into_agent).sum::<usize>(),
        ran.iter().filter(|r| r.offroad_time > 0.0).count(),
        checked.iter().filter(|&&p| p).count(),
        checked.len(),
        ran.iter().map(|r| r.hard_braking).sum::<usize>(),
        ran.iter().map(|r| r.hard_braking_unavoidable).sum::<usize>()
    ));
    s
}

fn timing_table(rows: &[TimingRow]) -> String {
    let mut s = format!("{:<44} {:>8} {:>8} {:>8} {:>10}\n", "scenario", "p50 ms", "p95 ms", "max ms", "x realtime");
    for r in rows {
        s.push_str(&format!(
            "{:<44} {:>8.1} {:>8.1} {:>8.1} {:>10.1}\n",
            r.scenario, r.p50_ms, r.p95_ms, r.max_ms, r.realtime_factor
        ));
    }
    s
}

/// Merges the summaries of shards into one (the same files as a single run writes).
pub fn merge(inputs: &[PathBuf], out: &Path) -> anyhow::Result<()> {
    let mut rows: Vec<Row> = Vec::new();
    let mut timings: Vec<TimingRow> = Vec::new();
    for dir in inputs {
        rows.extend(read_json::<Vec<Row>>(&dir.join("summary.json"))?);
        timings.extend(read_json::<Vec<TimingRow>>(&dir.join("timing.json"))?);
    }
    let mut seen = std::collections::BTreeSet::new();
    for r in &rows {
        if !seen.insert(r.scenario.clone()) {
            return Err(InputError::new(
                "--inputs",
                "inputs",
                format!("expected each scenario in one shard only; `{}` is in two", r.scenario),
            )
            .into());
        }
    }
    rows.sort_by(|a, b| a.scenario.cmp(&b.scenario));
    super::ensure_dir(&out.to_path_buf())?;
    write(out, &rows, &timings)?;
    print!("{}", table(&rows));
    Ok(())
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, InputError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError::new(path.display().to_string(), "", format!("cannot read the shard summary: {e}")))?;
    serde_json::from_str(&text).map_err(|e| {
        InputError::new(path.display().to_string(), "", format!("expected a summary written by `planner replay`: {e}"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_names_the_first_collision_and_counts_the_other_egos_that_collided() {
        let row = |name: &str, collided: usize| Row {
            collision: (collided > 0).then(|| "7 at 1.0 s, agent into ego".to_string()),
            egos: 3,
            egos_collided: collided,
            ..Row::failed(name, "")
        };
        let rows = [
            Row { error: None, ..row("a", 3) },
            Row { error: None, ..row("b", 1) },
            Row { error: None, ..row("c", 0) },
        ];
        let t = table(&rows);
        assert!(t.contains("7 at 1.0 s, agent into ego (+2 more egos)"), "{t}");
        assert!(t.lines().any(|l| l.starts_with("b ") && l.contains("agent into ego") && !l.contains("more")), "{t}");
        assert!(t.contains("2 with a collision (4 egos collided, 0 of them into an agent)"), "{t}");
    }
}
