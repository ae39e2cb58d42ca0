//! The closed loop: receding horizon over a scenario's duration at the scenario's own time step.
//! At each replanning instant (every `plan.dt` by default, or the replay options' cadence) the
//! ego perceives the other agents from what is known then (their tracks up to now; the logged
//! future only under the explicitly chosen oracle predictor), plans, and then applies the plan's
//! input, held constant over each scenario step (the plan's inputs averaged over the step), so the
//! driven trajectory is exactly the kinematic model integrated step by step, as a solution checker
//! re-simulates it. Other agents follow their logs or, reactive, drive their lanes under IDM.

use std::sync::Arc;
use std::time::Instant;

use super::idm::{Mover, Traffic};
use super::metrics::{self, agent_boxes, contact_with, ego_box};
use super::trace::{StepLog, Trace};
use crate::config::{Config, VehicleParams};
use crate::error::InputError;
use crate::field::Road;
use crate::geometry::Vec2;
use crate::plan::model::{to_state, vehicle_state, Bicycle, Input, State, STEER, V, YAW};
use crate::plan::{Perception, Plan, Planner, Snapshot};
use crate::scene::{Agent, AgentClass, AgentState, Ego, Scenario, Track};

/// An ego standing within this of where its road ends [m] (its footprint's front) has driven as
/// far as the map goes: its run ends there.
const ROAD_END_REACH: f64 = 2.0;

/// How to replay.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReplayOptions {
    /// Replan every this many scenario steps (overrides `replan_period`).
    pub replan_every: Option<usize>,
    /// Replan every this many seconds; None = every `plan.dt`.
    pub replan_period: Option<f64>,
    /// Agents react (IDM along their lanes) instead of following their logs.
    pub reactive: bool,
    /// Keep every perception in the trace (for risk identification along the run).
    pub keep_perceptions: bool,
}

/// The plan in force.
struct Current {
    plan: Plan,
    /// When it was made [s].
    t: f64,
    perception: Arc<Perception>,
    index: Option<usize>,
}

/// A closed-loop run of one ego: owns the ego state, the previous input, the plan in force and
/// the traffic. Other egos of the scenario (its further planning problems) can be handed in as
/// companions before each step: they are traffic like any agent.
pub struct ClosedLoop<'a> {
    scenario: &'a Scenario,
    ego: &'a Ego,
    /// The other egos as agents, with their driven tracks so far.
    companions: Vec<Agent>,
    cfg: &'a Config,
    opts: ReplayOptions,
    planner: Planner,
    /// The road term of this ego's fields, built once.
    road: Road,
    model: Bicycle,
    vehicle: VehicleParams,
    x: State,
    u_prev: Input,
    current: Option<Current>,
    traffic: Option<Traffic>,
    step: usize,
    n_steps: usize,
    period: f64,
    trace: Trace,
    done: bool,
}

impl<'a> ClosedLoop<'a> {
    /// A run of `scenario`'s ego from its start (`source` names the scenario in errors).
    pub fn new(scenario: &'a Scenario, cfg: &'a Config, opts: ReplayOptions, source: &str) -> Result<Self, InputError> {
        ClosedLoop::for_ego(scenario, &scenario.ego, cfg, opts, source)
    }

    /// A run of `ego` (the scenario's or one of its other egos) from its start time.
    pub fn for_ego(
        scenario: &'a Scenario,
        ego: &'a Ego,
        cfg: &'a Config,
        opts: ReplayOptions,
        source: &str,
    ) -> Result<Self, InputError> {
        let dt = scenario.dt;
        let period = match (opts.replan_every, opts.replan_period) {
            (Some(0), _) => return Err(InputError::new(source, "--replan-every", "expected at least 1 step")),
            (Some(k), _) => k as f64 * dt,
            (None, Some(p)) if !(p > 0.0 && p <= 10.0) => {
                return Err(InputError::new(
                    source,
                    "--replan-period",
                    format!("expected 0 < period <= 10 s, found {p}"),
                ))
            }
            (None, Some(p)) => p,
            (None, None) => cfg.plan.dt,
        };
        let planner = Planner::new(ego, &scenario.map, cfg);
        let trace = Trace {
            dt,
            body: ego.body,
            footprint: planner.footprint().clone(),
            steps: Vec::new(),
            agents: Vec::new(),
            plans: Vec::new(),
            perceptions: Vec::new(),
            companions: Vec::new(),
            goal_reached: None,
        };
        Ok(ClosedLoop {
            scenario,
            ego,
            companions: Vec::new(),
            cfg,
            opts,
            model: *planner.model(),
            // Whatever a plan may ask for, the vehicle applies: its acceleration up to the bound
            // a timed goal out of reach raises the plan's to.
            vehicle: VehicleParams { max_accel: planner.vehicle().goal_max_accel, ..planner.vehicle().clone() },
            planner,
            road: Perception::road(&scenario.map, ego, cfg),
            x: to_state(&ego.start),
            u_prev: Input::zeros(),
            current: None,
            traffic: opts.reactive.then(|| Traffic::new(&scenario.map, &scenario.agents)),
            step: (ego.start_time / dt).round() as usize,
            n_steps: (scenario.duration / dt).round() as usize,
            period,
            trace,
            done: false,
        })
    }

    /// Replaces the planner (e.g. one with another QP backend).
    pub fn with_planner(mut self, planner: Planner) -> Self {
        self.planner = planner;
        self
    }

    /// Whether the run has ended (goal reached or scenario over).
    pub fn is_done(&self) -> bool {
        self.done
    }

    /// The scenario step the next [`ClosedLoop::step`] simulates.
    pub fn next_step(&self) -> usize {
        self.step
    }

    /// The other egos, as agents whose tracks hold their driven states so far.
    pub fn set_companions(&mut self, companions: Vec<Agent>) {
        self.companions = companions;
    }

    /// This ego as an agent for the others: its driven states so far and its current one
    /// (footprint centre); no states before it starts.
    pub fn as_agent(&self, id: &str) -> Agent {
        let body = &self.ego.body;
        let of = |t: f64, s: &crate::scene::VehicleState, acc: f64| {
            let h = s.pose.heading();
            AgentState { t, pos: s.pose.centre(body), yaw: s.pose.yaw, v: s.v, vel: h * s.v, acc }
        };
        let mut states: Vec<AgentState> = self.trace.steps.iter().map(|l| of(l.t, &l.state, l.accel)).collect();
        if !self.done {
            let t = self.step as f64 * self.scenario.dt;
            if t + 1e-9 >= self.ego.start_time && states.last().is_none_or(|l| l.t < t - 1e-9) {
                states.push(of(t, &vehicle_state(&self.x), self.u_prev[0]));
            }
        }
        Agent {
            id: id.to_string(),
            class: AgentClass::Car,
            length: body.length,
            width: body.width,
            track: Track { states },
            sizes: Vec::new(),
            shapes: Vec::new(),
        }
    }

    /// Simulates one scenario step (replanning when due); does nothing once done.
    pub fn step(&mut self) {
        if self.done {
            return;
        }
        let (scenario, p) = (self.scenario, &self.cfg.plan);
        let dt = scenario.dt;
        let t = self.step as f64 * dt;
        let states: Vec<Option<AgentState>> = match &mut self.traffic {
            Some(tr) => tr.states(&scenario.agents, t),
            None => scenario.agents.iter().map(|a| a.track.state_at(t)).collect(),
        };
        let state = vehicle_state(&self.x);
        let c = state.pose.centre(&self.ego.body);
        let at_goal = self.ego.goal.as_ref().is_some_and(|g| g.reached(t, c, self.x[YAW], self.x[V]));
        if at_goal && self.trace.goal_reached.is_none() {
            self.trace.goal_reached = Some(t);
        }
        // The run ends at the goal or at the end of the scenario, but not at its first state: a
        // trajectory has at least one transition (CommonRoad's feasibility check needs one, also
        // from a start inside the goal or at the scenario's last step).
        let first = self.trace.steps.is_empty();
        // Or once the ego stands where its road ends with no goal ahead: the map goes no further
        // (a recording's edge), and the recorded traffic that drove on beyond it would only pass
        // through a standing ego.
        let at_road_end = self.at_road_end(c);
        let last = !first && (self.step >= self.n_steps || at_goal || at_road_end);
        let mut log = StepLog {
            t,
            state,
            accel: 0.0,
            steer_rate: 0.0,
            risk: 0.0,
            agent_risk: 0.0,
            min_distance: f64::INFINITY,
            replanned: false,
            plan_status: None,
            scp_iterations: 0,
            plan_notes: Vec::new(),
            perception: None,
            since_plan: 0.0,
            compute_ms: 0.0,
        };
        if last && at_road_end {
            log.plan_notes.push("the ego stands where its road ends, with no goal ahead: the run ends".into());
        }
        let due = self.current.as_ref().is_none_or(|cur| t - cur.t >= self.period - 1e-9);
        if !last && due {
            let mut agents = match &self.traffic {
                Some(tr) => tr.as_agents(&scenario.agents),
                None => scenario.agents.clone(),
            };
            agents.extend(self.companions.iter().filter(|a| !a.track.states.is_empty()).cloned());
            let clock = Instant::now();
            let near = Perception::reach(&state, self.ego, self.cfg);
            let perception =
                Arc::new(Perception::observe_for(&scenario.map, &self.road, &agents, t, self.cfg, None, Some(near)));
            let snap = Snapshot { t, state, u_prev: self.u_prev, perception: &perception };
            let warm = self.current.as_ref().map(|cur| shifted(&cur.plan, t - cur.t, p.dt));
            let mut plan = self.planner.plan(&snap, warm.as_deref());
            log.compute_ms = clock.elapsed().as_secs_f64() * 1e3;
            log.replanned = true;
            log.plan_status = Some(plan.status);
            log.scp_iterations = plan.iterations;
            log.plan_notes = std::mem::take(&mut plan.notes);
            let index = self.opts.keep_perceptions.then(|| {
                self.trace.perceptions.push(perception.clone());
                self.trace.perceptions.len() - 1
            });
            self.current = Some(Current { plan, t, perception, index });
        }
        let fp = self.planner.footprint();
        match &self.current {
            Some(cur) => {
                let since = t - cur.t;
                (log.perception, log.since_plan) = (cur.index, since);
                let tau = p.time_indexed_field.then_some(since);
                let r = fp.risk(
                    &cur.perception.field,
                    self.x[0],
                    self.x[1],
                    self.x[YAW],
                    tau,
                    p.footprint_aggregation,
                    p.smooth_max_sharpness,
                );
                (log.risk, log.agent_risk) = (r.total.value, r.agents.value);
                let skip = ((since / p.dt) + 1e-6).floor() as usize;
                self.trace
                    .plans
                    .push(cur.plan.states.iter().skip(skip).map(|s| s.pose.centre(&scenario.ego.body)).collect());
            }
            None => self.trace.plans.push(Vec::new()),
        }
        let eb = ego_box(&self.trace.body, &state.pose);
        let companions: Vec<Option<AgentState>> = self.companions.iter().map(|a| a.track.state_at(t)).collect();
        let own = agent_boxes(&scenario.agents, &states);
        let others = agent_boxes(&self.companions, &companions);
        log.min_distance = own
            .iter()
            .map(|(i, b)| contact_with(&eb, &scenario.agents[*i], states[*i], b, t).0)
            .chain(others.iter().map(|(i, b)| contact_with(&eb, &self.companions[*i], companions[*i], b, t).0))
            .fold(f64::INFINITY, f64::min);
        if !last {
            let u = match &self.current {
                Some(cur) => held_input(&cur.plan, t - cur.t, dt, p.dt),
                None => Input::zeros(),
            };
            let u = applicable(&u, &self.x, &self.vehicle, self.model.wheelbase, dt);
            (log.accel, log.steer_rate) = (u[0], u[1]);
            if let Some(tr) = &mut self.traffic {
                let mut others: Vec<Option<Mover>> = states
                    .iter()
                    .zip(&scenario.agents)
                    .map(|(s, a)| s.map(|s| (s.pos, s.v, s.yaw, a.length, a.width)))
                    .collect();
                others.push(Some((c, self.x[V], self.x[YAW], self.ego.body.length, self.ego.body.width)));
                tr.advance(&scenario.agents, &others, dt);
            }
            self.x = integrate(&self.model, &self.x, &u, dt);
            self.u_prev = u;
            self.step += 1;
        } else {
            self.done = true;
        }
        self.trace.agents.push(states);
        self.trace.steps.push(log);
    }

    /// Whether the ego, its footprint centre at `c`, stands within [`ROAD_END_REACH`] of where
    /// its road ends (the route's profile ends with the road) and no goal lies ahead of it.
    fn at_road_end(&self, c: Vec2) -> bool {
        let profile = self.planner.profile();
        if !profile.road_ends || self.x[V] >= 0.1 {
            return false;
        }
        let s = profile.project(c).s;
        let end = profile.reference.length() - 0.5 * self.ego.body.length - ROAD_END_REACH;
        !self.ego.goal_ahead(s) && s >= end
    }

    /// Runs to the end and reports.
    pub fn run(mut self) -> (metrics::Report, Trace) {
        while !self.done {
            self.step();
        }
        self.finish()
    }

    /// The report and trace of a run that has ended.
    pub fn finish(mut self) -> (metrics::Report, Trace) {
        self.trace.companions = std::mem::take(&mut self.companions);
        (metrics::report(self.scenario, self.ego, &self.trace), self.trace)
    }
}

/// The input the vehicle can apply over a step of `dt`: acceleration and steering rate within
/// their limits (the acceleration within the vehicle's power, see
/// [`VehicleParams::power_limited`]), no reversing (the speed stops at 0 within the step), the steering angle kept
/// within its bound, and the friction circle `a^2 + (v^2 tan(steer) / L)^2 <= max_total_accel^2`
/// kept at the start of the step (the acceleration yields to the cornering) and, as far as the
/// steering rate allows, at the end (the steering opens). The driven trajectory is then exactly
/// the model's, and within the limits CommonRoad's KS check tests.
pub fn applicable(u: &Input, x: &State, v: &VehicleParams, wheelbase: f64, dt: f64) -> Input {
    let lateral = |speed: f64, steer: f64| speed * speed * steer.tan().abs() / wheelbase;
    let mut accel = v.power_limited(u[0].clamp(v.min_accel, v.max_accel), x[V], dt).max(-x[V] / dt);
    let room = (v.max_total_accel.powi(2) - lateral(x[V], x[STEER]).powi(2)).max(0.0).sqrt();
    if accel.abs() > room {
        accel = accel.signum() * room;
    }
    let mut rate = u[1].clamp((-v.max_steer - x[STEER]) / dt, (v.max_steer - x[STEER]) / dt);
    let v1 = (x[V] + accel * dt).max(0.0);
    // Steering within which the end of the step keeps 90 % of the circle for the next acceleration.
    let bound = if v1 > 1e-6 { (0.9 * v.max_total_accel * wheelbase / (v1 * v1)).atan() } else { f64::INFINITY };
    rate = rate.clamp((-bound - x[STEER]) / dt, (bound - x[STEER]) / dt);
    let rate = rate.clamp(-v.max_steer_rate, v.max_steer_rate);
    Input::new(accel, rate)
}

/// The plan's inputs averaged over `[tau, tau + dt]` (its inputs are held over steps of
/// `plan_dt`; the last is held beyond the horizon).
pub fn held_input(plan: &Plan, tau: f64, dt: f64, plan_dt: f64) -> Input {
    let n = plan.inputs.len();
    if n == 0 {
        return Input::zeros();
    }
    let (a, b) = (tau, tau + dt);
    let mut sum = Input::zeros();
    let mut k = ((a / plan_dt) + 1e-9).floor().max(0.0) as usize;
    loop {
        let (lo, hi) = ((k as f64 * plan_dt).max(a), ((k + 1) as f64 * plan_dt).min(b));
        if hi > lo {
            let u = plan.inputs[k.min(n - 1)];
            sum += Input::new(u[0], u[1]) * (hi - lo);
        }
        if (k + 1) as f64 * plan_dt >= b - 1e-12 {
            break;
        }
        k += 1;
    }
    sum / dt
}

/// A plan's inputs from `tau` seconds after it was made, every `plan_dt` (the last repeated): the
/// warm start of the next plan.
fn shifted(plan: &Plan, tau: f64, plan_dt: f64) -> Vec<Input> {
    let n = plan.inputs.len();
    (0..n)
        .map(|i| {
            let k = ((tau / plan_dt + i as f64) + 1e-6).floor() as usize;
            let u = plan.inputs[k.min(n.saturating_sub(1))];
            Input::new(u[0], u[1])
        })
        .collect()
}

/// The model integrated over `dt` with the input held: RK4 in steps of at most 0.1 s.
pub fn integrate(model: &Bicycle, x: &State, u: &Input, dt: f64) -> State {
    let n = (dt / 0.1 - 1e-9).ceil().max(1.0) as usize;
    let h = dt / n as f64;
    (0..n).fold(*x, |x, _| model.step(&x, u, h))
}
