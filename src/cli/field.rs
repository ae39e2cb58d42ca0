//! `planner field`: predictions, the composed field on the ego-centred grid, and its picture.

use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use serde::Serialize;

use planner::field::{Field, Grid, Layers, Scratch, Stats};
use planner::predict::{predict_all, FilePredictions};
use planner::InputError;

#[derive(Debug, Args)]
pub struct FieldArgs {
    /// Scenario file (TOML, or CommonRoad .xml).
    #[arg(long)]
    pub scenario: PathBuf,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Scenario time of the snapshot [s].
    #[arg(long, default_value_t = 0.0)]
    pub time: f64,
    /// Config file (TOML); missing keys take the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// External predictions (JSON, see README) used for the agents they list.
    #[arg(long)]
    pub predictions: Option<PathBuf>,
    /// The picture's view, `xmin,ymin,xmax,ymax` [m] (default: fitted to the road and agents).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub extent: Option<Vec<f64>>,
}

#[derive(Serialize)]
struct ComponentStats {
    total: Stats,
    maf: Stats,
    vrf: Stats,
    rpf: Stats,
}

#[derive(Serialize)]
struct AgentSummary {
    id: String,
    class: &'static str,
    predictor: String,
    modes: usize,
    component: &'static str,
}

#[derive(Serialize)]
struct Timing {
    predict_ms: f64,
    build_ms: f64,
    rasterize_ms: f64,
    total_ms: f64,
}

#[derive(Serialize)]
struct FieldReport {
    scenario: String,
    time: f64,
    grid: Grid,
    extent: [f64; 4],
    components: ComponentStats,
    agents: Vec<AgentSummary>,
}

pub fn run(a: &FieldArgs) -> anyhow::Result<()> {
    let cfg = super::load_config(a.config.as_deref())?;
    let extent = super::extent(&a.extent)?;
    let scenario = super::load_scenario(&a.scenario, &cfg)?;
    if !(a.time >= 0.0 && a.time <= scenario.duration) {
        return Err(InputError::new(
            "--time",
            "time",
            format!("expected a time within the scenario, 0 to {} s, found {}", scenario.duration, a.time),
        )
        .into());
    }
    let file = a.predictions.as_deref().map(FilePredictions::load).transpose()?;
    let t_start = Instant::now();
    let predictions = predict_all(&scenario.map, &scenario.agents, a.time, &cfg.prediction, file.as_ref());
    let t_pred = Instant::now();
    let ego = &scenario.ego;
    let field = Field::of_scenario(&scenario, &scenario.agents, &predictions, &cfg);
    let t_build = Instant::now();
    let grid = Grid::centred(ego.start_centre(), cfg.grid.size_x, cfg.grid.size_y, cfg.grid.resolution);
    let mut layers = Layers::new(grid);
    field.rasterize(&mut layers, &mut Scratch::default());
    let t_raster = Instant::now();
    let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;

    super::ensure_dir(&a.out)?;
    let title = format!("{}: MC-Risk field at t = {:.1} s", scenario.name, a.time);
    let svg = planner::plot::field::render(&scenario, &predictions, &layers, a.time, &title, extent)?;
    super::write(&a.out.join("field.svg"), &svg)?;

    let ext = grid.extent();
    let report = FieldReport {
        scenario: scenario.name.clone(),
        time: a.time,
        grid,
        extent: [ext.min.x, ext.min.y, ext.max.x, ext.max.y],
        components: ComponentStats {
            total: Stats::of(&layers.total),
            maf: Stats::of(&layers.maf),
            vrf: Stats::of(&layers.vrf),
            rpf: Stats::of(&layers.rpf),
        },
        agents: predictions
            .iter()
            .zip(&field.agents)
            .map(|(p, f)| AgentSummary {
                id: f.id.clone(),
                class: f.class.name(),
                predictor: p.source.clone(),
                modes: p.modes.len(),
                component: if f.is_vrf() { "vrf" } else { "maf" },
            })
            .collect(),
    };
    super::write(&a.out.join("field.json"), &serde_json::to_string_pretty(&report)?)?;
    let timing = Timing {
        predict_ms: ms(t_start, t_pred),
        build_ms: ms(t_pred, t_build),
        rasterize_ms: ms(t_build, t_raster),
        total_ms: ms(t_start, t_raster),
    };
    super::write(&a.out.join("timing.json"), &serde_json::to_string_pretty(&timing)?)?;
    println!("wrote {} and {}", a.out.join("field.svg").display(), a.out.join("field.json").display());
    Ok(())
}
