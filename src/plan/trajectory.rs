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
        let us = self.clamped(us);
        let xs = self.model.rollout(&self.x0, &us, self.params.dt);
        self.trajectory_of(xs, us)
    }

    /// As [`Problem::evaluate`], but gives up (`None`) as soon as the cost is sure to exceed
    /// `bound`: every state term is a sum of non-negative parts, one per state (see
    /// [`Term::at_state`]), so the input terms plus any of the states' parts bound the cost from
    /// below. The parts that need no field query come first, for every state (a guess that
    /// tracks the route badly is dropped before any query), then the field's, state by state. A
    /// trajectory that is returned has the cost `evaluate` gives; one that is not costs more
    /// than `bound` (by more than a relative 1e-9, which covers the different order of
    /// summation). Choosing the cheapest of several candidates, each evaluated against the
    /// cheapest so far, skips most of the losers' field queries.
    pub fn evaluate_within(&self, us: Vec<Input>, bound: f64) -> Option<Trajectory> {
        let us = self.clamped(us);
        let xs = self.model.rollout(&self.x0, &us, self.params.dt);
        let limit = bound + 1e-9 * bound.abs().max(1.0);
        let mut lower: f64 = Term::ALL.iter().map(|t| t.of_inputs(self, &us)).sum();
        let parts = |k: usize, x: &State, d: &StepData, field: bool| -> f64 {
            Term::ALL.iter().filter(|t| t.reads_field() == field).map(|t| t.at_state(self, k, x, d)).sum()
        };
        let mut steps = Vec::with_capacity(xs.len());
        for (k, x) in xs.iter().enumerate() {
            let d = self.step_data_without_field(k, x);
            lower += parts(k, x, &d, false);
            if lower > limit {
                return None;
            }
            steps.push(d);
        }
        for (k, (x, d)) in xs.iter().zip(steps.iter_mut()).enumerate() {
            self.add_field(k, x, d);
            lower += parts(k, x, d, true);
            if lower > limit {
                return None;
            }
        }
        let cost = self.cost(&xs, &us, &steps);
        Some(Trajectory { xs, us, steps, cost })
    }

    /// Inputs clamped to their hard bounds.
    fn clamped(&self, us: Vec<Input>) -> Vec<Input> {
        let v = &self.vehicle;
        us.into_iter()
            .map(|u| Input::new(u[0].clamp(v.min_accel, v.max_accel), u[1].clamp(-v.max_steer_rate, v.max_steer_rate)))
            .collect()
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
        t.steps.iter().all(|d| d.intrusion <= tolerance && d.risk.agents.value <= d.budget)
    }
}
