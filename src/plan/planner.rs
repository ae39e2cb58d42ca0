//! The planner: owns what stays fixed over a run (footprint, route profile, limits, the QP
//! backend) and plans from a [`Snapshot`].

use super::clarabel::Clarabel;
use super::footprint::Footprint;
use super::layout::SlackKind;
use super::model::{to_state, Bicycle, Input};
use super::placement::through_goal;
use super::problem::Problem;
use super::profile::RouteProfile;
use super::qp::QpBackend;
use super::safety::checked;
use super::scp::{optimise, Plan, PlanStatus};
use super::snapshot::Snapshot;
use super::speed::{accel_bound, speed_target};
use super::terms::slacks;
use crate::config::{Config, PlanParams, VehicleParams};
use crate::scene::{Ego, Map};

/// The risk-aware MPC of one ego vehicle.
pub struct Planner {
    ego: Ego,
    params: PlanParams,
    vehicle: VehicleParams,
    model: Bicycle,
    footprint: Footprint,
    profile: RouteProfile,
    backend: Box<dyn QpBackend>,
}

impl Planner {
    /// The planner of `ego` on `map` with the clarabel backend.
    pub fn new(ego: &Ego, map: &Map, cfg: &Config) -> Planner {
        let p = &cfg.plan;
        let b = &ego.body;
        Planner {
            ego: ego.clone(),
            params: p.clone(),
            vehicle: vehicle_limits(&cfg.vehicle, ego),
            model: Bicycle { wheelbase: b.wheelbase },
            footprint: Footprint::new(
                b.length,
                b.width,
                b.rear_offset,
                p.footprint_samples_long,
                p.footprint_samples_lat,
            ),
            profile: RouteProfile::new(
                map,
                &through_goal(
                    &ego.reference,
                    ego.target(),
                    ego.start_centre(),
                    ego.goal_station.map_or(ego.desired_speed, |s| ego.cruise_at(s)),
                ),
                &ego.speed_limits,
                ego.route.last().is_some_and(|&i| map.lanes[i].successors.is_empty()),
                cfg.vehicle.comfort_lat_accel,
                cfg.vehicle.curve_decel,
            ),
            backend: Box::new(Clarabel::new(p.qp_max_iterations)),
        }
    }

    /// The same planner solving its QPs with `backend`.
    pub fn with_backend(mut self, backend: Box<dyn QpBackend>) -> Planner {
        self.backend = backend;
        self
    }

    pub fn footprint(&self) -> &Footprint {
        &self.footprint
    }
    pub fn profile(&self) -> &RouteProfile {
        &self.profile
    }
    pub fn params(&self) -> &PlanParams {
        &self.params
    }
    /// The config's vehicle limits tightened by the ego's own.
    pub fn vehicle(&self) -> &VehicleParams {
        &self.vehicle
    }
    pub fn model(&self) -> &Bicycle {
        &self.model
    }

    /// The speed aimed for at the snapshot.
    pub fn desired_speed(&self, snap: &Snapshot) -> f64 {
        speed_target(&self.ego, snap.t, station(&self.ego, snap))
    }

    /// The planning problem of a snapshot.
    pub fn problem<'a>(&'a self, snap: &'a Snapshot) -> Problem<'a> {
        let Planner { ego, params, vehicle, model, footprint, profile, .. } = self;
        assemble(ego, params, vehicle, model, footprint, profile, snap)
    }

    /// Plans from `snap`, warm-started from `warm` inputs (else from the initial guesses).
    pub fn plan(&mut self, snap: &Snapshot, warm: Option<&[Input]>) -> Plan {
        let Planner { ego, params, vehicle, model, footprint, profile, backend } = self;
        let problem = assemble(ego, params, vehicle, model, footprint, profile, snap);
        let plan = optimise(&problem, warm, backend.as_mut());
        checked(&problem, plan, warm)
    }

    /// The planner's objective and constraint violations of given inputs from the snapshot:
    /// exactly the cost the SCP minimises (inputs beyond their hard bounds are clamped first).
    pub fn score(&self, snap: &Snapshot, inputs: &[Input]) -> Score {
        let problem = self.problem(snap);
        let t = problem.evaluate(inputs.to_vec());
        let clamped = t.us.iter().zip(inputs).any(|(a, b)| a != b);
        let per_step = slacks(&problem, &t.xs, &t.steps);
        let violations = SlackKind::ALL.iter().map(|k| (*k, per_step.iter().map(|s| s[k.index()]).collect())).collect();
        Score { plan: Plan::of(&t, PlanStatus::MaxIterations, (0, 0, 0), vec![]), violations, clamped }
    }
}

/// The planner's verdict on given inputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Score {
    /// The trajectory and its cost, term by term, reported like a plan (no SCP iterations).
    pub plan: Plan,
    /// Each soft constraint's violation per state (0 ..= N; 0 = satisfied).
    pub violations: Vec<(SlackKind, Vec<f64>)>,
    /// Whether an input lay beyond its hard bounds.
    pub clamped: bool,
}

/// The config's vehicle limits, tightened by the ego vehicle's own steering and power limits.
pub fn vehicle_limits(cfg: &VehicleParams, ego: &Ego) -> VehicleParams {
    VehicleParams {
        max_steer: ego.max_steer.map_or(cfg.max_steer, |m| m.min(cfg.max_steer)),
        max_steer_rate: ego.max_steer_rate.map_or(cfg.max_steer_rate, |m| m.min(cfg.max_steer_rate)),
        max_accel_power: ego.max_accel_power.map_or(cfg.max_accel_power, |m| m.min(cfg.max_accel_power)),
        ..cfg.clone()
    }
}

/// The planning problem of `snap` for the planner's parts (the one place a [`Problem`] is put
/// together; the planner's QP backend stays free to be borrowed mutably beside it).
fn assemble<'a>(
    ego: &'a Ego,
    params: &'a PlanParams,
    vehicle: &'a VehicleParams,
    model: &Bicycle,
    footprint: &'a Footprint,
    profile: &'a RouteProfile,
    snap: &'a Snapshot,
) -> Problem<'a> {
    let x0 = to_state(&snap.state);
    let field = snap.perception.field.as_ref();
    let station = station(ego, snap);
    let (ahead, followers) = Problem::ahead_and_followers(field, footprint, &x0, |a| snap.perception.position(a));
    let cost_weights = field
        .agents
        .iter()
        .map(|a| if followers.binary_search(&a.agent).is_ok() { params.follower_risk_weight } else { 1.0 })
        .collect();
    Problem {
        x0,
        u_prev: snap.u_prev,
        model: *model,
        footprint,
        profile,
        desired_speed: speed_target(ego, snap.t, station),
        field,
        obstacles: &snap.perception.obstacles,
        ahead,
        followers,
        cost_weights,
        vehicle: VehicleParams {
            max_accel: accel_bound(ego, vehicle, profile, snap.t, station, snap.state.v, params.dt),
            ..vehicle.clone()
        },
        params,
        goal_window: ego
            .target()
            .filter(|g| !g.shapes.is_empty())
            .and_then(|g| g.time)
            .map(|[t0, t1]| [t0 - snap.t, t1 - snap.t]),
        road_closed: profile.road_ends && !ego.goal_ahead(station),
        field_at_start: Default::default(),
        attainable_budget: Default::default(),
    }
}

/// The station of `ego`'s footprint centre along its reference at the snapshot (the speed policy
/// and the road's end read it).
fn station(ego: &Ego, snap: &Snapshot) -> f64 {
    ego.reference.project(snap.state.pose.centre(&ego.body)).s
}
