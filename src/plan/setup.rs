//! Everything one plan needs, built from a scenario at time 0: predictions, the field, the route
//! profile and the footprint; shared by the command line, the tests and the benches.

use crate::config::{Config, VehicleParams};
use crate::field::Field;
use crate::predict::{predict_all, Prediction};
use crate::scene::Scenario;

use super::footprint::Footprint;
use super::model::Bicycle;
use super::obstacles::Obstacles;
use super::profile::RouteProfile;
use super::scp::rear_axle_state;
use super::Problem;

/// The inputs of one plan.
pub struct Setup {
    pub scenario: Scenario,
    pub cfg: Config,
    pub predictions: Vec<Prediction>,
    pub field: Field,
    pub route: RouteProfile,
    pub footprint: Footprint,
    pub obstacles: Obstacles,
    pub agent_positions: Vec<crate::geometry::Vec2>,
    /// The config's vehicle limits tightened by the ego's own.
    pub vehicle: VehicleParams,
}

impl Setup {
    pub fn new(scenario: Scenario, cfg: Config) -> Setup {
        let predictions = predict_all(&scenario.map, &scenario.agents, 0.0, &cfg.prediction, None);
        let ego = &scenario.ego;
        let field = Field::of_scenario(&scenario, &scenario.agents, &predictions, &cfg);
        field.prepare_point_queries();
        let route = RouteProfile::new(&scenario.map, &ego.reference, cfg.vehicle.comfort_lat_accel);
        let p = &cfg.plan;
        let footprint =
            Footprint::new(ego.length, ego.width, ego.rear_offset, p.footprint_samples_long, p.footprint_samples_lat);
        let obstacles =
            Obstacles::from_predictions(&scenario.agents, &predictions, p.steps, p.dt, p.collision_min_probability);
        let agent_positions = positions(&scenario.agents, &predictions);
        let vehicle = vehicle_limits(&cfg.vehicle, ego);
        Setup { scenario, cfg, predictions, field, route, footprint, obstacles, agent_positions, vehicle }
    }

    pub fn problem(&self) -> Problem<'_> {
        let e = &self.scenario.ego;
        Problem {
            x0: rear_axle_state(
                e.state.x,
                e.state.y,
                e.state.yaw,
                e.state.v,
                e.state.steer,
                self.footprint.center_offset,
            ),
            u_prev: Default::default(),
            model: Bicycle { wheelbase: e.wheelbase },
            footprint: &self.footprint,
            route: &self.route,
            desired_speed: e.desired_speed,
            field: &self.field,
            obstacles: &self.obstacles,
            agent_positions: &self.agent_positions,
            vehicle: &self.vehicle,
            params: &self.cfg.plan,
        }
    }
}

/// Positions of the scenario's agents from their predictions (absent agents far away).
pub fn positions(agents: &[crate::scene::Agent], predictions: &[Prediction]) -> Vec<crate::geometry::Vec2> {
    let mut out = vec![crate::geometry::Vec2::new(1e9, 1e9); agents.len()];
    for p in predictions {
        out[p.agent] = p.state.pos;
    }
    out
}

/// The config's vehicle limits, tightened by the ego vehicle's own steering limits.
pub fn vehicle_limits(cfg: &VehicleParams, ego: &crate::scene::Ego) -> VehicleParams {
    VehicleParams {
        max_steer: ego.max_steer.map_or(cfg.max_steer, |m| m.min(cfg.max_steer)),
        max_steer_rate: ego.max_steer_rate.map_or(cfg.max_steer_rate, |m| m.min(cfg.max_steer_rate)),
        ..cfg.clone()
    }
}
