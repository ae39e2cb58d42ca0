//! The validated scene: map with lane graph, agents with timed tracks, and the ego.
//! Built from a scenario file by [`crate::io`]; everything here is already checked.

mod agent;
mod ego;
mod goal;
mod map;

use serde::{Deserialize, Serialize};

pub use agent::{default_size, Agent, AgentClass, AgentState, Track};
pub use ego::{limit_at, Body, Ego, Pose, VehicleState};
pub use goal::{Goal, GoalGap, GoalShape, GoalState};
pub use map::{Lane, Map, Neighbour};

/// A complete, validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// Time step of simulation and planning [s].
    pub dt: f64,
    /// Duration of the scenario [s].
    pub duration: f64,
    pub map: Map,
    pub agents: Vec<Agent>,
    pub ego: Ego,
    /// The recorded vehicle the task was cut from, when the scenario keeps it (not traffic; the
    /// progress reference).
    pub logged_ego: Option<Agent>,
    /// Further egos, each with its own task (CommonRoad files with several planning problems):
    /// they drive at the same time, and each is traffic for the others.
    pub others: Vec<OtherEgo>,
    /// Where the scenario came from, when it came from CommonRoad (for solution export).
    pub commonroad: Option<CommonRoadInfo>,
}

/// The CommonRoad identity of a scenario: what a solution file must name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommonRoadInfo {
    /// Scenario id, e.g. `USA_US101-3_1_T-1`.
    pub benchmark_id: String,
    /// Format version, `2018b` or `2020a`.
    pub version: String,
    pub planning_problem_id: i64,
    /// The time step that scenario time 0 corresponds to.
    pub initial_time_step: i64,
}

/// A further ego of a scenario with several planning problems.
#[derive(Debug, Clone, PartialEq)]
pub struct OtherEgo {
    pub ego: Ego,
    /// Its planning problem's id (for the solution file).
    pub planning_problem_id: i64,
    /// The recorded vehicle its task was cut from, if the scenario keeps it.
    pub logged_ego: Option<Agent>,
}

impl Scenario {
    /// Every ego with its planning problem id (the main one first) and its logged vehicle.
    pub fn egos(&self) -> Vec<(&Ego, Option<i64>, Option<&Agent>)> {
        let main = (&self.ego, self.commonroad.as_ref().map(|c| c.planning_problem_id), self.logged_ego.as_ref());
        std::iter::once(main)
            .chain(self.others.iter().map(|o| (&o.ego, Some(o.planning_problem_id), o.logged_ego.as_ref())))
            .collect()
    }
}
