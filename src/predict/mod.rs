//! Prediction, the paper's "black-box multimodal predictor": every predictor returns, per agent,
//! up to M modes, each a timed polyline (t, x, y, speed) with a probability; probabilities sum to 1.

pub mod file;
pub mod lane_graph;
pub mod oracle;
pub mod physics;

use crate::config::{PredictionParams, PredictorKind};
use crate::geometry::Vec2;
use crate::scene::{Agent, AgentState, Map};

pub use file::FilePredictions;

/// One point of a predicted mode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModePoint {
    /// Time since the prediction start [s].
    pub t: f64,
    pub pos: Vec2,
    /// Predicted speed [m/s].
    pub v: f64,
}

/// One predicted hypothesis.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    pub probability: f64,
    pub points: Vec<ModePoint>,
}

/// The prediction of one agent.
#[derive(Debug, Clone, PartialEq)]
pub struct Prediction {
    /// Index of the agent in the scenario.
    pub agent: usize,
    /// The agent's observed state at the prediction time.
    pub state: AgentState,
    /// Which predictor produced it (`"oracle"` marks the logged future).
    pub source: String,
    pub modes: Vec<Mode>,
}

/// What a predictor may look at: the map, the current time and the settings. Agents are passed
/// one at a time with their track; predictors must not read the track beyond `t0` (except the oracle).
pub struct Context<'a> {
    pub map: &'a Map,
    pub t0: f64,
    pub params: &'a PredictionParams,
}

impl Context<'_> {
    /// Number of prediction steps after the current one.
    pub fn steps(&self) -> usize {
        (self.params.horizon / self.params.dt).round().max(1.0) as usize
    }
}

/// Causal estimates from an agent's track up to `t0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    pub state: AgentState,
    /// Longitudinal acceleration [m/s^2].
    pub acc: f64,
    /// Yaw rate [rad/s].
    pub yaw_rate: f64,
}

impl Kinematics {
    /// Estimates acceleration and yaw rate over the history window; `None` if the agent is absent at `t0`.
    pub fn estimate(agent: &Agent, t0: f64, history: f64) -> Option<Kinematics> {
        let now = agent.track.state_at(t0)?;
        let t_past = (t0 - history).max(agent.track.start());
        let dt = t0 - t_past;
        if dt < 1e-6 || agent.track.states.len() == 1 {
            return Some(Kinematics {
                state: now,
                acc: if agent.track.states.len() == 1 { 0.0 } else { now.acc },
                yaw_rate: 0.0,
            });
        }
        let past = agent.track.state_at(t_past)?;
        Some(Kinematics {
            state: now,
            acc: (now.v - past.v) / dt,
            yaw_rate: crate::geometry::wrap_angle(now.yaw - past.yaw) / dt,
        })
    }
}

/// A prediction model.
pub trait Predictor {
    /// Short name recorded in [`Prediction::source`].
    fn name(&self) -> &'static str;
    /// Modes for `agent` at `ctx.t0`; empty if the agent is not present then.
    fn predict(&self, ctx: &Context<'_>, agent: &Agent) -> Vec<Mode>;
}

/// The built-in predictor for a kind.
pub fn builtin(kind: PredictorKind) -> Box<dyn Predictor + Send + Sync> {
    match kind {
        PredictorKind::LaneGraph => Box::new(lane_graph::LaneGraph),
        PredictorKind::Cv => Box::new(physics::Physics::single(physics::Model::Cv)),
        PredictorKind::Ctrv => Box::new(physics::Physics::single(physics::Model::Ctrv)),
        PredictorKind::Ca => Box::new(physics::Physics::single(physics::Model::Ca)),
        PredictorKind::Physics => Box::new(physics::Physics::all()),
        PredictorKind::Oracle => Box::new(oracle::Oracle),
    }
}

/// Predicts every agent present at `t0`: motorized agents with `params.motorized`, VRUs with
/// `params.vru`; an external prediction file, when given, takes precedence for the agents it lists.
/// An agent whose box changes along its track (per-state `length`/`width`, which the CommonRoad
/// importer writes for an occupancy set: the scenario's own set-based prediction of where the
/// obstacle may be) is predicted by that set (source `occupancy_set`), as the scenario's checker
/// judges the plan against it; the mode ends with the set, as the agent does.
pub fn predict_all(
    map: &Map,
    agents: &[Agent],
    t0: f64,
    params: &PredictionParams,
    file: Option<&FilePredictions>,
) -> Vec<Prediction> {
    let ctx = Context { map, t0, params };
    let (mot, vru) = (builtin(params.motorized), builtin(params.vru));
    agents
        .iter()
        .enumerate()
        .filter_map(|(i, a)| {
            let state = a.track.state_at(t0)?;
            let (source, modes) = match file.and_then(|f| f.modes_for(&a.id, &ctx, &state)) {
                Some(modes) => ("file".to_string(), modes),
                None if !a.sizes.is_empty() => ("occupancy_set".to_string(), oracle::Oracle.predict(&ctx, a)),
                None => {
                    let p = if a.class.is_vru() { &vru } else { &mot };
                    (p.name().to_string(), p.predict(&ctx, a))
                }
            };
            (!modes.is_empty()).then_some(Prediction { agent: i, state, source, modes })
        })
        .collect()
}

/// Keeps the `k` most probable modes (stable on ties) and renormalises their probabilities.
pub fn top_k(mut modes: Vec<Mode>, k: usize) -> Vec<Mode> {
    modes.sort_by(|a, b| b.probability.total_cmp(&a.probability));
    modes.truncate(k);
    let total: f64 = modes.iter().map(|m| m.probability).sum();
    if total > 0.0 {
        modes.iter_mut().for_each(|m| m.probability /= total);
    } else {
        let n = modes.len() as f64;
        modes.iter_mut().for_each(|m| m.probability = 1.0 / n);
    }
    modes
}

/// Distance travelled and speed after time `t` from speed `v` under constant acceleration `a`,
/// stopping at zero and capped at `v_max`.
pub fn travel(v: f64, a: f64, v_max: f64, t: f64) -> (f64, f64) {
    if a < 0.0 {
        let t_stop = v / -a;
        let tt = t.min(t_stop);
        (v * tt + 0.5 * a * tt * tt, (v + a * tt).max(0.0))
    } else if a > 0.0 && v < v_max {
        let t_cap = (v_max - v) / a;
        let tt = t.min(t_cap);
        // (no cruise term before the cap: v_max may be infinite)
        let s = v * tt + 0.5 * a * tt * tt + if t > tt { v_max * (t - tt) } else { 0.0 };
        (s, if t < t_cap { v + a * t } else { v_max })
    } else {
        (v * t, v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn travel_profiles() {
        assert_relative_eq!(travel(10.0, 0.0, 20.0, 2.0).0, 20.0);
        // Braking at 5 m/s^2 stops after 2 s and 10 m.
        assert_relative_eq!(travel(10.0, -5.0, 20.0, 3.0).0, 10.0);
        assert_relative_eq!(travel(10.0, -5.0, 20.0, 3.0).1, 0.0);
        // Accelerating 1 m/s^2 from 10 to the cap 12 takes 2 s (22 m), then 12 m/s.
        assert_relative_eq!(travel(10.0, 1.0, 12.0, 3.0).0, 34.0);
    }

    #[test]
    fn top_k_renormalises() {
        let m = |p| Mode { probability: p, points: vec![] };
        let out = top_k(vec![m(0.1), m(0.5), m(0.2), m(0.2)], 2);
        assert_eq!(out.len(), 2);
        assert_relative_eq!(out[0].probability, 0.5 / 0.7);
    }
}
