//! What a closed-loop run produced: the per-step log, the agents' states, the plan in force at
//! every step and, on request, what the ego perceived at each replan.

use std::sync::Arc;

use serde::Serialize;

use crate::geometry::Vec2;
use crate::plan::footprint::Footprint;
use crate::plan::{Perception, PlanStatus};
use crate::scene::{AgentState, Body, VehicleState};

/// One simulated step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepLog {
    pub t: f64,
    /// The ego's state (pose at the rear axle).
    pub state: VehicleState,
    /// Input applied from this step to the next (constant over the step).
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
    /// What the planner noted about this step's plan (QP failures, fallbacks, the safety
    /// filter); empty when not replanning. In `report.json` as `plan_notes`.
    #[serde(skip)]
    pub plan_notes: Vec<String>,
    /// Which perception the plan in force was made from (index into [`Trace::perceptions`] when
    /// they are kept) and how long ago [s].
    #[serde(skip)]
    pub perception: Option<usize>,
    #[serde(skip)]
    pub since_plan: f64,
    /// Wall-clock time of this step's plan [ms] (0 when not replanning); timing only, never in
    /// the deterministic outputs.
    #[serde(skip)]
    pub compute_ms: f64,
}

/// Everything a replay produced.
#[derive(Debug, Clone)]
pub struct Trace {
    /// Scenario step [s].
    pub dt: f64,
    pub body: Body,
    pub footprint: Footprint,
    pub steps: Vec<StepLog>,
    /// Every agent's state at every step (None when absent).
    pub agents: Vec<Vec<Option<AgentState>>>,
    /// Footprint centres of the plan in force at each step, from that step on.
    pub plans: Vec<Vec<Vec2>>,
    /// What the ego perceived at each replan (kept when the replay options ask for it).
    pub perceptions: Vec<Arc<Perception>>,
    /// The scenario's other egos as agents, with the tracks they drove.
    pub companions: Vec<crate::scene::Agent>,
    /// When the ego first satisfied its goal region [s].
    pub goal_reached: Option<f64>,
}

impl Trace {
    /// The footprint centre at step `k`.
    pub fn centre(&self, k: usize) -> Vec2 {
        self.steps[k].state.pose.centre(&self.body)
    }

    /// Footprint centres of every step.
    pub fn centres(&self) -> Vec<Vec2> {
        self.steps.iter().map(|s| s.state.pose.centre(&self.body)).collect()
    }

    /// The perception behind the plan in force at step `k`, when kept.
    pub fn perception_at(&self, k: usize) -> Option<&Perception> {
        self.steps[k].perception.and_then(|i| self.perceptions.get(i)).map(|p| p.as_ref())
    }
}
