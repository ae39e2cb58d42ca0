//! `planner [plan] --scenario S --out DIR`: perceive the scene at time 0, plan one trajectory with
//! the risk-aware MPC, write `plan.json`, `plan.svg` and `timing.json` (and the problem, on
//! request). With `--score-inputs FILE` it scores given inputs with the planner's own objective.

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;

use planner::field::{Grid, Layers, Scratch};
use planner::plan::model::Input;
use planner::plan::planner::Score;
use planner::plan::profile::RouteProfile;
use planner::plan::{Perception, Plan, Planner, Snapshot, SpeedTarget};
use planner::scene::Scenario;
use planner::InputError;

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
    /// Instead of planning, score these inputs (JSON: `[[accel, steer_rate], ...]`, or an object
    /// with such an `inputs` array, like plan.json) with the planner's objective: DIR/score.json.
    #[arg(long)]
    pub score_inputs: Option<PathBuf>,
    /// The picture's view, `xmin,ymin,xmax,ymax` [m] (default: fitted to the road and agents).
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, num_args = 1)]
    pub extent: Option<Vec<f64>>,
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
    /// Reference path points (the planner's, bent through a goal region the lane centre misses),
    /// with drivable extents and speed caps every metre.
    route: Vec<[f64; 2]>,
    route_profile: &'a RouteProfile,
    /// Whether the road's end binds ([`planner::plan::Problem::road_closed`]): the speed cap is
    /// then the smaller of `route_profile.speed_cap` and `route_profile.end_cap`.
    road_closed: bool,
    /// Per state, the factor on the lateral and heading tracking weights (a timed goal's window).
    goal_emphasis: Vec<f64>,
    /// Per state, the speed reference before the curve caps and the speed limit (both approached
    /// comfortably from a start above them).
    desired_per_state: Vec<f64>,
    speed_ceiling: Vec<f64>,
    /// Per state, the speed a start above the route's speed limits or curve caps has come down
    /// to at `comfort_decel` (the speed reference is capped by `max(limit_cap(s), this)` and
    /// `max(speed_cap(s), this)`).
    limit_floor_per_state: Vec<f64>,
    weights: &'a planner::config::PlanParams,
    /// The planner's limits (the config's, tightened by the vehicle's own).
    bounds: &'a planner::config::VehicleParams,
    /// The risk field on the ego-centred grid, row-major from the lower-left corner.
    field_grid: Grid,
    field: Vec<f64>,
    /// The inputs the SCP starts from (the cheapest initial guess), for a solver to start alike.
    initial_guess: Vec<[f64; 2]>,
    /// The planner's own result on the problem: its inputs and cost.
    planned_inputs: Vec<[f64; 2]>,
    planned_cost: f64,
}

pub fn run(a: &PlanArgs) -> anyhow::Result<()> {
    let cfg = super::load_config(a.config.as_deref())?;
    let extent = super::extent(&a.extent)?;
    let scenario = load_scenario(a.scenario.as_deref(), &cfg)?;
    let perception = Perception::observe(&scenario, &scenario.agents, 0.0, &cfg, None);
    let mut planner = Planner::new(&scenario.ego, &scenario.map, &cfg);
    let snap = Snapshot { t: 0.0, state: scenario.ego.start, u_prev: Input::zeros(), perception: &perception };
    super::ensure_dir(&a.out)?;
    if let Some(path) = &a.score_inputs {
        let inputs = read_inputs(path, cfg.plan.steps)?;
        let score = planner.score(&snap, &inputs);
        super::write(&a.out.join("score.json"), &serde_json::to_string_pretty(&ScoreReport::new(&scenario, &score))?)?;
        println!(
            "{}: cost {:.4} (risk {:.4}, effort {:.4}, smoothness {:.4}, tracking {:.4}, terminal {:.4}, slack {:.4})",
            scenario.name,
            score.plan.cost.total,
            score.plan.cost.risk,
            score.plan.cost.effort,
            score.plan.cost.smoothness,
            score.plan.cost.tracking,
            score.plan.cost.terminal,
            score.plan.cost.slack
        );
        println!("wrote {}", a.out.join("score.json").display());
        return Ok(());
    }
    let result = planner.plan(&snap, None);
    let grid = Grid::centred(scenario.ego.start_centre(), cfg.grid.size_x, cfg.grid.size_y, cfg.grid.resolution);
    let mut layers = Layers::new(grid);
    perception.field.rasterize(&mut layers, &mut Scratch::default());
    if let Some(path) = &a.dump_problem {
        let problem = planner.problem(&snap);
        let (x0, fp) = (problem.x0, planner.footprint());
        let dump = DumpedProblem {
            initial_state: [x0[0], x0[1], x0[2], x0[3], x0[4]],
            previous_input: [problem.u_prev[0], problem.u_prev[1]],
            wheelbase: problem.model.wheelbase,
            footprint: [fp.length, fp.width, fp.center_offset],
            footprint_samples: fp.samples.iter().map(|p| [p.x, p.y]).collect(),
            desired_speed: problem.desired_speed,
            route: planner.profile().reference.points().iter().map(|p| [p.x, p.y]).collect(),
            goal_emphasis: (0..=problem.n()).map(|k| problem.emphasis(k)).collect(),
            desired_per_state: (0..=problem.n()).map(|k| problem.v_desired(k)).collect(),
            speed_ceiling: (0..=problem.n()).map(|k| problem.speed_ceiling(k)).collect(),
            limit_floor_per_state: (0..=problem.n()).map(|k| problem.comfortable(k, 0.0)).collect(),
            route_profile: planner.profile(),
            road_closed: problem.road_closed,
            weights: planner.params(),
            bounds: &problem.vehicle,
            field_grid: grid,
            field: layers.total.clone(),
            initial_guess: planner::plan::scp::start(&problem, None).us.iter().map(|u| [u[0], u[1]]).collect(),
            planned_inputs: result.inputs.clone(),
            planned_cost: result.cost.total,
        };
        super::write(path, &serde_json::to_string(&dump)?)?;
    }
    let baseline = {
        let problem = planner.problem(&snap);
        let inputs = problem.follow_route(SpeedTarget::Desired);
        planner.score(&snap, &inputs).plan.agent_peak_risk.iter().copied().fold(0.0, f64::max)
    };
    let svg = planner::plot::plan::render(
        &scenario,
        &perception.predictions,
        &layers,
        planner.footprint(),
        &result,
        cfg.plan.dt,
        extent,
    )?;
    super::write(&a.out.join("plan.svg"), &svg)?;
    let report = PlanReport { scenario: &scenario.name, plan: &result, baseline_agent_peak_risk: baseline };
    super::write(&a.out.join("plan.json"), &serde_json::to_string_pretty(&report)?)?;
    super::write(
        &a.out.join("timing.json"),
        &serde_json::to_string_pretty(&PlanTiming { solve_ms: result.solve_ms, qp_ms: result.qp_ms })?,
    )?;
    println!(
        "{}: {:?} after {} SCP iterations ({} QP solves, {} interior-point iterations) in {:.1} ms ({:.1} ms in QPs); cost {:.3}; peak agents' footprint risk {:.1} (route follower: {:.1})",
        scenario.name,
        result.status,
        result.iterations,
        result.qp_solves,
        result.ipm_iterations,
        result.solve_ms,
        result.qp_ms,
        result.cost.total,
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

/// Wall-clock time of the plan: kept out of plan.json, which is the same for the same input.
#[derive(Serialize)]
struct PlanTiming {
    solve_ms: f64,
    qp_ms: f64,
}

#[derive(Serialize)]
struct ScoreReport<'a> {
    scenario: &'a str,
    /// The objective, term by term, exactly as the SCP minimises it.
    cost: &'a planner::plan::terms::CostBreakdown,
    /// Largest violation of each soft constraint over the horizon (0 = satisfied) [m/s, rad, m,
    /// risk, m] and the steps that violate it.
    violations: std::collections::BTreeMap<&'static str, Violation>,
    /// Whether an input lay outside its hard bounds (such inputs are clamped before scoring).
    inputs_clamped: bool,
    #[serde(flatten)]
    plan: &'a Plan,
}

#[derive(Serialize)]
struct Violation {
    max: f64,
    steps: usize,
}

impl<'a> ScoreReport<'a> {
    fn new(scenario: &'a Scenario, s: &'a Score) -> ScoreReport<'a> {
        let violations = s
            .violations
            .iter()
            .map(|(kind, per_step)| {
                let max = per_step.iter().copied().fold(0.0, f64::max);
                (kind.name(), Violation { max, steps: per_step.iter().filter(|v| **v > 0.0).count() })
            })
            .collect();
        ScoreReport {
            scenario: &scenario.name,
            cost: &s.plan.cost,
            violations,
            inputs_clamped: s.clamped,
            plan: &s.plan,
        }
    }
}

/// Reads an input sequence of `n` steps.
fn read_inputs(path: &Path, n: usize) -> Result<Vec<Input>, InputError> {
    let file = path.display().to_string();
    let text =
        std::fs::read_to_string(path).map_err(|e| InputError::new(&file, "", format!("cannot read file: {e}")))?;
    let value: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| InputError::new(&file, "", format!("malformed JSON: {e}")))?;
    let (field, list) = match &value {
        serde_json::Value::Object(o) => ("inputs", o.get("inputs").cloned().unwrap_or(serde_json::Value::Null)),
        other => ("", other.clone()),
    };
    let pairs: Vec<[f64; 2]> = serde_json::from_value(list).map_err(|_| {
        InputError::new(&file, field, "expected an array of [acceleration, steering rate] pairs of numbers")
    })?;
    if pairs.len() != n {
        return Err(InputError::new(&file, field, format!("expected {n} inputs (plan.steps), found {}", pairs.len())));
    }
    if let Some(k) = pairs.iter().position(|p| !p[0].is_finite() || !p[1].is_finite()) {
        return Err(InputError::new(&file, format!("{field}[{k}]"), "expected finite numbers"));
    }
    Ok(pairs.iter().map(|p| Input::new(p[0], p[1])).collect())
}
