//! `planner [plan] --scenario S --out DIR`: predict, build the field, plan one trajectory with
//! the risk-aware MPC, write `plan.json` and `plan.svg` (and the problem, on request).

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;

use planner::field::{Grid, Layers, Scratch};
use planner::plan::profile::RouteProfile;
use planner::plan::qp::QpSolver;
use planner::plan::setup::Setup;
use planner::plan::{plan, Plan};
use planner::scene::Scenario;

/// The scenario planned when none is given.
pub const DEFAULT_SCENARIO: (&str, &str) =
    ("<bundled scenarios/intersection_left_turn.toml>", include_str!("../../scenarios/intersection_left_turn.toml"));

#[derive(Debug, Args, Clone, Default)]
pub struct PlanArgs {
    /// Scenario file (TOML, or CommonRoad .xml); without it the bundled intersection scenario is planned.
    #[arg(long)]
    pub scenario: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Config file (TOML); missing keys take the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also write the planning problem (state, route, weights, bounds, field grid) as JSON.
    #[arg(long)]
    pub dump_problem: Option<PathBuf>,
}

pub fn load_scenario(path: Option<&Path>, cfg: &planner::Config) -> anyhow::Result<Scenario> {
    Ok(match path {
        Some(p) => super::load_scenario(p, cfg)?,
        None => planner::io::scenario::parse(DEFAULT_SCENARIO.0, DEFAULT_SCENARIO.1)?,
    })
}

#[derive(Serialize)]
struct DumpedProblem<'a> {
    /// Rear-axle state x, y, yaw, v, steer.
    initial_state: [f64; 5],
    previous_input: [f64; 2],
    wheelbase: f64,
    /// Footprint length, width, centre offset ahead of the rear axle, and the sample points in
    /// the body frame.
    footprint: [f64; 3],
    footprint_samples: Vec<[f64; 2]>,
    desired_speed: f64,
    /// Reference path points, with drivable extents and speed caps every metre.
    route: Vec<[f64; 2]>,
    route_profile: &'a RouteProfile,
    weights: &'a planner::config::PlanParams,
    bounds: &'a planner::config::VehicleParams,
    /// The risk field on the ego-centred grid, row-major from the lower-left corner.
    field_grid: Grid,
    field: Vec<f64>,
}

pub fn run(a: &PlanArgs) -> anyhow::Result<()> {
    let cfg = super::load_config(a.config.as_deref())?;
    let scenario = load_scenario(a.scenario.as_deref(), &cfg)?;
    let setup = Setup::new(scenario, cfg);
    let problem = setup.problem();
    let mut solver = QpSolver::new(setup.cfg.plan.qp_max_iterations);
    let result = plan(&problem, None, &mut solver);
    super::ensure_dir(&a.out)?;
    let grid = Grid::centred(
        setup.scenario.ego.state.pos(),
        setup.cfg.grid.size_x,
        setup.cfg.grid.size_y,
        setup.cfg.grid.resolution,
    );
    let mut layers = Layers::new(grid);
    setup.field.rasterize(&mut layers, &mut Scratch::default());
    if let Some(path) = &a.dump_problem {
        let x0 = problem.x0;
        let dump = DumpedProblem {
            initial_state: [x0[0], x0[1], x0[2], x0[3], x0[4]],
            previous_input: [problem.u_prev[0], problem.u_prev[1]],
            wheelbase: problem.model.wheelbase,
            footprint: [setup.footprint.length, setup.footprint.width, setup.footprint.center_offset],
            footprint_samples: setup.footprint.samples.iter().map(|p| [p.x, p.y]).collect(),
            desired_speed: problem.desired_speed,
            route: setup.scenario.ego.reference.points().iter().map(|p| [p.x, p.y]).collect(),
            route_profile: &setup.route,
            weights: &setup.cfg.plan,
            bounds: &setup.cfg.vehicle,
            field_grid: grid,
            field: layers.total.clone(),
        };
        super::write(path, &serde_json::to_string(&dump)?)?;
    }
    let baseline = plan_baseline(&setup);
    let svg = planner::plot::plan::render(
        &setup.scenario,
        &setup.predictions,
        &layers,
        &setup.footprint,
        &result,
        setup.cfg.plan.dt,
    )?;
    super::write(&a.out.join("plan.svg"), &svg)?;
    let report = PlanReport { scenario: &setup.scenario.name, plan: &result, baseline_agent_peak_risk: baseline };
    super::write(&a.out.join("plan.json"), &serde_json::to_string_pretty(&report)?)?;
    println!(
        "{}: {:?} after {} SCP iterations ({} QP solves) in {:.1} ms; peak agents' footprint risk {:.1} (route follower: {:.1})",
        setup.scenario.name,
        result.status,
        result.iterations,
        result.qp_solves,
        result.solve_ms,
        result.agent_peak_risk.iter().cloned().fold(0.0, f64::max),
        baseline
    );
    println!("wrote {} and {}", a.out.join("plan.json").display(), a.out.join("plan.svg").display());
    Ok(())
}

#[derive(Serialize)]
struct PlanReport<'a> {
    scenario: &'a str,
    #[serde(flatten)]
    plan: &'a Plan,
    /// Peak agents' footprint risk of simply following the route at the desired speed, for comparison.
    baseline_agent_peak_risk: f64,
}

/// Peak agents' footprint risk of the route follower at the desired speed.
pub fn plan_baseline(setup: &Setup) -> f64 {
    let problem = setup.problem();
    let baseline = problem.assess(problem.follow_route(planner::plan::SpeedTarget::Desired));
    baseline.agent_peak_risk.iter().copied().fold(0.0, f64::max)
}
