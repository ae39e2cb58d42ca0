//! What the ego knows at one planning instant: the other agents' predictions from their tracks up
//! to now, the field they make, and the circles to keep out of; with the ego's own state.

use std::sync::Arc;

use super::model::Input;
use super::obstacles::Obstacles;
use crate::config::Config;
use crate::field::{Field, Road};
use crate::geometry::{Aabb, Vec2};
use crate::predict::{predict_all, FilePredictions, Prediction};
use crate::scene::{Agent, Ego, Map, Scenario, VehicleState};

/// Room beyond the ego's reach where the field is still indexed [m].
const REACH_MARGIN: f64 = 10.0;

/// The perceived world at one instant.
#[derive(Debug, Clone)]
pub struct Perception {
    /// Time of the observation [s].
    pub t: f64,
    pub predictions: Vec<Prediction>,
    /// The field of the predictions, with the road seen from the ego's route.
    pub field: Arc<Field>,
    /// Keep-out circles of the likely modes, per plan step.
    pub obstacles: Obstacles,
}

impl Perception {
    /// Predicts `agents` (the scenario's own, or a simulated version of them) from what is known
    /// at `t` and builds the field (the road seen from the scenario's ego) and the keep-out circles.
    pub fn observe(
        scenario: &Scenario,
        agents: &[Agent],
        t: f64,
        cfg: &Config,
        file: Option<&FilePredictions>,
    ) -> Perception {
        let road = Perception::road(&scenario.map, &scenario.ego, cfg);
        Perception::observe_for(&scenario.map, &road, agents, t, cfg, file, None)
    }

    /// The road term of the fields `ego` observes on `map` (see [`Field::road_for`]): built once
    /// per ego and passed to each [`Perception::observe_for`].
    pub fn road(map: &Map, ego: &Ego, cfg: &Config) -> Road {
        Field::road_for(map, Some(crate::field::EgoRoute { route: &ego.route, reference: &ego.reference }), cfg)
    }

    /// As [`Perception::observe`], on `map` with the observing ego's road term `road`
    /// ([`Perception::road`]); `near`, when given, is where the ego can
    /// be within the horizon, and the field's point queries are indexed over it only (the same
    /// values, faster to build on a large scene; see [`Field::prepare_point_queries_within`]).
    pub fn observe_for(
        map: &Map,
        road: &Road,
        agents: &[Agent],
        t: f64,
        cfg: &Config,
        file: Option<&FilePredictions>,
        near: Option<Aabb>,
    ) -> Perception {
        // An agent whose box changes along its track (an occupancy set, the file's prediction)
        // is predicted by its set, and seen with the box covering its boxes over the horizon.
        let predictions = predict_all(map, agents, t, &cfg.prediction, file);
        let own = agents;
        let sized: Vec<Agent>;
        let agents = if agents.iter().any(|a| !a.sizes.is_empty()) {
            let h = cfg.plan.horizon();
            sized =
                agents.iter().map(|a| if a.sizes.is_empty() { a.clone() } else { a.sized_over(t, t + h) }).collect();
            &sized[..]
        } else {
            agents
        };
        let mut field = Field::build_on(road.clone(), agents, &predictions, cfg);
        // Only agents that can matter within the horizon enter the field and the constraints:
        // where the ego cannot be, a field term is zero and a keep-out circle never binds, so
        // leaving out the agents that reach nowhere near it changes no value.
        let near_ego = |pr: &&Prediction| near.is_none_or(|w| Perception::predicted_near(pr, &agents[pr.agent], &w));
        if let Some(w) = near {
            field.agents.retain(|a| a.reaches(&w));
        }
        match near {
            Some(w) => field.prepare_point_queries_within(w),
            None => field.prepare_point_queries(),
        }
        let p = &cfg.plan;
        let relevant = predictions.iter().filter(near_ego);
        // The boxes to keep out of are each step's own (an occupancy set's grow with the time ahead).
        let obstacles = Obstacles::from_predictions(own, relevant, p.steps, p.dt, p.collision_min_probability);
        Perception { t, predictions, field: Arc::new(field), obstacles }
    }

    /// Whether prediction `pr` of `agent` comes near `area`: the box around all its modes'
    /// points, grown by the agent's length plus width (its own extent and the interpolation
    /// between points), meets it.
    fn predicted_near(pr: &Prediction, agent: &Agent, area: &Aabb) -> bool {
        let points = pr.modes.iter().flat_map(|m| m.points.iter().map(|q| q.pos)).chain([pr.state.pos]);
        Aabb::of(points).expanded(agent.length + agent.width).meets(area)
    }

    /// Where `ego`'s footprint can be within the planning horizon from `state`, with room to
    /// spare: a square around its centre, half side the distance it covers accelerating at
    /// `max_accel` over the horizon (the hard bound of the plan's inputs) plus its length and
    /// [`REACH_MARGIN`]. The closed loop indexes the field's point queries over it (a plan that
    /// leaves it is still evaluated exactly, only slower).
    pub fn reach(state: &VehicleState, ego: &Ego, cfg: &Config) -> Aabb {
        let c = state.pose.centre(&ego.body);
        let h = cfg.plan.horizon();
        let r = state.v.abs() * h + 0.5 * cfg.vehicle.max_accel * h * h + ego.body.length + REACH_MARGIN;
        Aabb { min: c, max: c }.expanded(r)
    }

    /// Where agent `i` (scenario index) was observed, if it was.
    pub fn position(&self, agent: usize) -> Option<Vec2> {
        self.predictions.iter().find(|p| p.agent == agent).map(|p| p.state.pos)
    }
}

/// Fresh perceptions of a scenario's own agents from its ego, for the steps of a trace that kept
/// none: the road term is built at the first and shared by the others.
pub struct Observer<'a> {
    scenario: &'a Scenario,
    cfg: &'a Config,
    road: std::cell::OnceCell<Road>,
}

impl<'a> Observer<'a> {
    pub fn new(scenario: &'a Scenario, cfg: &'a Config) -> Self {
        Observer { scenario, cfg, road: std::cell::OnceCell::new() }
    }

    /// The perception at `t` (as [`Perception::observe`] of the scenario's agents).
    pub fn at(&self, t: f64) -> Perception {
        let sc = self.scenario;
        let road = self.road.get_or_init(|| Perception::road(&sc.map, &sc.ego, self.cfg));
        Perception::observe_for(&sc.map, road, &sc.agents, t, self.cfg, None, None)
    }
}

/// One planning instant: the perception and the ego's own state.
#[derive(Debug, Clone, Copy)]
pub struct Snapshot<'a> {
    pub t: f64,
    pub state: VehicleState,
    /// The input applied in the previous cycle (for the smoothness term).
    pub u_prev: Input,
    pub perception: &'a Perception,
}
