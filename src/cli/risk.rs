//! `planner risk --scenario S --out DIR`: per-frame actor scores and flags along the ego's
//! closed-loop path (`DIR/risk.json`) and a picture (`DIR/risk.svg`).

use std::path::PathBuf;

use clap::Args;
use serde::Serialize;

use planner::field::{Grid, Layers, Scratch};
use planner::plan::Perception;
use planner::risk::scene::{identify, FrameRisk};
use planner::sim::{replay, ReplayOptions};

#[derive(Debug, Args)]
pub struct RiskArgs {
    /// Scenario file (TOML, or CommonRoad .xml) with a map.
    #[arg(long)]
    pub scenario: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    /// Config file (TOML); `[risk]` holds the threshold and visibility settings.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Serialize)]
struct RiskFile<'a> {
    scenario: &'a str,
    threshold: f64,
    frames: &'a [FrameRisk],
}

pub fn run(a: &RiskArgs) -> anyhow::Result<()> {
    let cfg = super::load_config(a.config.as_deref())?;
    let scenario = super::load_scenario(&a.scenario, &cfg)?;
    if scenario.map.is_empty() {
        return Err(planner::InputError::new(
            a.scenario.display().to_string(),
            "map",
            "risk identification needs a scenario with a map",
        )
        .into());
    }
    let opts = ReplayOptions { keep_perceptions: true, ..ReplayOptions::default() };
    let (_, trace) = replay(&scenario, &cfg, &opts, &a.scenario.display().to_string())?;
    let frames = identify(&scenario, &cfg, &trace);
    super::ensure_dir(&a.out)?;
    let file = RiskFile { scenario: &scenario.name, threshold: cfg.risk.threshold, frames: &frames };
    super::write(&a.out.join("risk.json"), &serde_json::to_string_pretty(&file)?)?;
    // The snapshot: the frame with the highest score.
    let k = (0..frames.len())
        .max_by(|&x, &y| {
            let m = |f: &FrameRisk| f.actors.iter().filter_map(|a| a.score).fold(0.0, f64::max);
            m(&frames[x]).total_cmp(&m(&frames[y])).then(y.cmp(&x))
        })
        .unwrap_or(0);
    let fresh;
    let perception = match trace.perception_at(k) {
        Some(p) => p,
        None => {
            fresh = Perception::observe(&scenario, &scenario.agents, trace.steps[k].t, &cfg, None);
            &fresh
        }
    };
    let field = &perception.field;
    let mut layers = Layers::new(Grid::centred(trace.centre(k), cfg.grid.size_x, cfg.grid.size_y, cfg.grid.resolution));
    field.rasterize(&mut layers, &mut Scratch::default());
    super::write(
        &a.out.join("risk.svg"),
        &planner::plot::risk::render(&scenario, &trace, &frames, k, &layers, cfg.risk.threshold)?,
    )?;
    let flagged: Vec<String> = frames
        .iter()
        .flat_map(|f| f.actors.iter().filter(|a| a.flagged).map(|a| a.id.clone()))
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    println!(
        "{}: {} frames, flagged at some frame: {}",
        scenario.name,
        frames.len(),
        if flagged.is_empty() { "none".to_string() } else { flagged.join(", ") }
    );
    Ok(())
}
