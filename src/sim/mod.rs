//! Closed-loop replay: receding horizon over a scenario's duration. At every replanning step the
//! ego predicts the other agents from what is known then (their tracks up to now; the logged
//! future only under the explicitly chosen oracle predictor), builds the field, plans, applies
//! the first input and is propagated by the bicycle model. Other agents follow their logs or,
//! reactive, drive their lanes under IDM.

pub mod contact;
pub mod idm;
pub mod metrics;

use std::time::Instant;

use serde::Serialize;

use crate::config::Config;
use crate::error::InputError;
use crate::field::Field;
use crate::geometry::Vec2;
use crate::plan::footprint::Footprint;
use crate::plan::model::{Bicycle, Input, State};
use crate::plan::obstacles::Obstacles;
use crate::plan::profile::RouteProfile;
use crate::plan::qp::QpSolver;
use crate::plan::scp::rear_axle_state;
use crate::plan::{plan, Plan, PlanStatus, Problem};
use crate::predict::predict_all;
use crate::scene::{AgentState, Scenario};

pub use metrics::Report;

/// How to replay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayOptions {
    /// Replan every this many steps (1 = every step).
    pub replan_every: usize,
    /// Agents react (IDM along their lanes) instead of following their logs.
    pub reactive: bool,
}

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions { replan_every: 1, reactive: false }
    }
}

/// One simulated step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepLog {
    pub t: f64,
    /// Footprint centre and heading, speed, steering.
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub v: f64,
    pub steer: f64,
    /// Applied input.
    pub accel: f64,
    pub steer_rate: f64,
    /// Footprint risk of the whole field and of the agents' part at this pose.
    pub risk: f64,
    pub agent_risk: f64,
    /// Smallest footprint distance to any agent [m].
    pub min_distance: f64,
    /// Whether this step replanned, and how that plan went.
    pub replanned: bool,
    pub plan_status: Option<PlanStatus>,
    pub scp_iterations: usize,
    /// Wall-clock time of this step's plan [ms] (0 when not replanning).
    pub compute_ms: f64,
}

/// Everything a replay produced: the per-step log, the agents' states and the current plan at
/// every step (for pictures).
#[derive(Debug, Clone)]
pub struct Trace {
    pub dt: f64,
    pub steps: Vec<StepLog>,
    pub agents: Vec<Vec<Option<AgentState>>>,
    /// Footprint centres of the plan in force at each step.
    pub plans: Vec<Vec<Vec2>>,
    pub footprint: Footprint,
    /// When the ego first satisfied its goal region [s].
    pub goal_reached: Option<f64>,
}

/// Runs the closed loop.
pub fn replay(
    scenario: &Scenario,
    cfg: &Config,
    opts: &ReplayOptions,
    source: &str,
) -> Result<(Report, Trace), InputError> {
    let p = &cfg.plan;
    if (p.dt - scenario.dt).abs() > 1e-9 {
        return Err(InputError::new(
            source,
            "dt",
            format!("the replay steps at the scenario's dt ({} s), which must equal plan.dt ({} s)", scenario.dt, p.dt),
        ));
    }
    if opts.replan_every == 0 {
        return Err(InputError::new("--replan-every", "replan_every", "expected at least 1"));
    }
    let started = Instant::now();
    let ego = &scenario.ego;
    let dt = scenario.dt;
    let n_steps = (scenario.duration / dt).round() as usize;
    let model = Bicycle { wheelbase: ego.wheelbase };
    let footprint =
        Footprint::new(ego.length, ego.width, ego.rear_offset, p.footprint_samples_long, p.footprint_samples_lat);
    let vehicle = crate::plan::setup::vehicle_limits(&cfg.vehicle, ego);
    let route = RouteProfile::new(&scenario.map, &ego.reference, cfg.vehicle.comfort_lat_accel);
    let mut solver = QpSolver::new(p.qp_max_iterations);
    let mut traffic = opts.reactive.then(|| idm::Traffic::new(&scenario.map, &scenario.agents));
    let s = &ego.state;
    let mut x: State = rear_axle_state(s.x, s.y, s.yaw, s.v, s.steer, footprint.center_offset);
    let mut u_prev = Input::zeros();
    let mut current: Option<(Plan, Field)> = None;
    let mut since = 0usize;
    let mut trace = Trace {
        dt,
        steps: Vec::with_capacity(n_steps + 1),
        agents: Vec::new(),
        plans: Vec::new(),
        footprint: footprint.clone(),
        goal_reached: None,
    };
    for step in 0..=n_steps {
        let t = step as f64 * dt;
        let states = match &mut traffic {
            Some(tr) => tr.states(&scenario.agents, t),
            None => scenario.agents.iter().map(|a| a.track.state_at(t)).collect(),
        };
        let c = footprint.center(x[0], x[1], x[2]);
        let at_goal = ego.goal.as_ref().is_some_and(|g| g.reached(t, c, x[2], x[3]));
        if at_goal && trace.goal_reached.is_none() {
            trace.goal_reached = Some(t);
        }
        // The run ends at the goal or at the end of the scenario.
        let last = step == n_steps || at_goal;
        let mut log = StepLog {
            t,
            x: 0.0,
            y: 0.0,
            yaw: x[2],
            v: x[3],
            steer: x[4],
            accel: 0.0,
            steer_rate: 0.0,
            risk: 0.0,
            agent_risk: 0.0,
            min_distance: f64::INFINITY,
            replanned: false,
            plan_status: None,
            scp_iterations: 0,
            compute_ms: 0.0,
        };
        (log.x, log.y) = (c.x, c.y);
        if !last && (current.is_none() || since >= opts.replan_every) {
            let known;
            let agents = match &traffic {
                Some(tr) => {
                    known = tr.as_agents(&scenario.agents);
                    &known
                }
                None => &scenario.agents,
            };
            let clock = Instant::now();
            let preds = predict_all(&scenario.map, agents, t, &cfg.prediction, None);
            let field = Field::of_scenario(scenario, agents, &preds, cfg);
            field.prepare_point_queries();
            let obstacles = Obstacles::from_predictions(agents, &preds, p.steps, p.dt, p.collision_min_probability);
            let agent_positions = crate::plan::setup::positions(agents, &preds);
            let problem = Problem {
                x0: x,
                u_prev,
                model,
                footprint: &footprint,
                route: &route,
                desired_speed: ego.speed_target(t, ego.reference.project(c).s),
                field: &field,
                obstacles: &obstacles,
                agent_positions: &agent_positions,
                vehicle: &vehicle,
                params: p,
            };
            let warm = current.as_ref().map(|(pl, _)| shifted(pl, since));
            let result = plan(&problem, warm.as_deref(), &mut solver);
            log.compute_ms = clock.elapsed().as_secs_f64() * 1e3;
            log.replanned = true;
            log.plan_status = Some(result.status);
            log.scp_iterations = result.iterations;
            current = Some((result, field));
            since = 0;
        }
        let (pl, field) = current.as_ref().expect("a plan exists after the first step");
        let tau = p.time_indexed_field.then_some(since as f64 * dt);
        let r = footprint.risk(field, x[0], x[1], x[2], tau, p.footprint_aggregation, p.smooth_max_sharpness);
        (log.risk, log.agent_risk) = (r.total.value, r.agents.value);
        let eb = metrics::ego_box(&footprint, &x);
        log.min_distance = metrics::agent_boxes(&scenario.agents, &states)
            .iter()
            .map(|(_, b)| contact::distance(&eb, b))
            .fold(f64::INFINITY, f64::min);
        trace.plans.push(pl.states.iter().skip(since).map(|s| footprint.center(s[0], s[1], s[2])).collect());
        trace.agents.push(states.clone());
        if !last {
            let u = pl.inputs.get(since).map_or(Input::zeros(), |u| Input::new(u[0], u[1]));
            let u = applicable(&u, &x, &vehicle, dt);
            (log.accel, log.steer_rate) = (u[0], u[1]);
            if let Some(tr) = &mut traffic {
                let mut others: Vec<(Vec2, f64, f64, f64)> = states
                    .iter()
                    .zip(&scenario.agents)
                    .map(|(s, a)| {
                        s.map_or((Vec2::new(1e9, 1e9), 0.0, 0.0, a.length), |s| (s.pos, s.v, s.yaw, a.length))
                    })
                    .collect();
                others.push((c, x[3], x[2], ego.length));
                tr.advance(&scenario.agents, &others, dt);
            }
            x = model.step(&x, &u, dt);
            u_prev = u;
            since += 1;
        }
        trace.steps.push(log);
        if last {
            break;
        }
    }
    let report = metrics::report(scenario, &trace, started.elapsed().as_secs_f64() * 1e3);
    Ok((report, trace))
}

/// The input the vehicle can apply: acceleration and steering rate within their limits, no
/// reversing (the speed stops at 0 within the step) and the steering angle kept within its bound.
/// The driven trajectory is then exactly the model's, which a solution checker re-simulates.
fn applicable(u: &Input, x: &State, v: &crate::config::VehicleParams, dt: f64) -> Input {
    let accel = u[0].clamp(v.min_accel, v.max_accel).max(-x[3] / dt);
    let rate = u[1].clamp((-v.max_steer - x[4]) / dt, (v.max_steer - x[4]) / dt);
    let rate = rate.clamp(-v.max_steer_rate, v.max_steer_rate);
    Input::new(accel, rate)
}

/// A plan's inputs shifted by `k` steps (the last repeated): the warm start after `k` applied inputs.
fn shifted(p: &Plan, k: usize) -> Vec<Input> {
    let n = p.inputs.len();
    (0..n).map(|i| p.inputs[(i + k).min(n - 1)]).map(|u| Input::new(u[0], u[1])).collect()
}
