//! A trajectory on a problem: the rollout of inputs through the bicycle model, its per-state
//! data and its cost (a loop over the cost terms).

use super::model::{Input, State};
use super::problem::{Problem, StepData};
use super::terms::{CostBreakdown, Term};

/// A trajectory with its per-state data and cost.
#[derive(Debug, Clone)]
pub struct Trajectory {
    pub xs: Vec<State>,
    pub us: Vec<Input>,
    pub steps: Vec<StepData>,
    pub cost: CostBreakdown,
}

impl Problem<'_> {
    /// The trajectory of given states and inputs (no rollout; for tests of the cost terms).
    pub fn trajectory_of(&self, xs: Vec<State>, us: Vec<Input>) -> Trajectory {
        let steps: Vec<StepData> = xs.iter().enumerate().map(|(k, x)| self.step_data(k, x)).collect();
        let cost = self.cost(&xs, &us, &steps);
        Trajectory { xs, us, steps, cost }
    }

    /// The trajectory of `us` from the initial state (inputs clamped to their hard bounds).
    pub fn evaluate(&self, us: Vec<Input>) -> Trajectory {
        let v = self.vehicle;
        let us: Vec<Input> = us
            .into_iter()
            .map(|u| Input::new(u[0].clamp(v.min_accel, v.max_accel), u[1].clamp(-v.max_steer_rate, v.max_steer_rate)))
            .collect();
        let xs = self.model.rollout(&self.x0, &us, self.params.dt);
        self.trajectory_of(xs, us)
    }

    /// The cost of states, inputs and their data, term by term (a loop over [`Term::ALL`]).
    pub fn cost(&self, xs: &[State], us: &[Input], steps: &[StepData]) -> CostBreakdown {
        let mut c = CostBreakdown::default();
        for term in Term::ALL {
            c.set(term, term.value(self, xs, us, steps));
        }
        c
    }

    /// Whether `t` keeps clear of every agent and within the risk budget at every step. Clear
    /// means at least half the keep-out margin: a plan whose keep-out row was active (at the
    /// margin) and is shifted by a cycle comes a little inside it, and is still a plan that
    /// passes the agent, not one that needs the alternatives.
    pub fn is_clean(&self, t: &Trajectory) -> bool {
        let tolerance = 0.5 * self.params.collision_margin;
        t.steps.iter().all(|d| d.intrusion <= tolerance && d.risk.agents.value <= self.params.risk_budget)
    }
}
