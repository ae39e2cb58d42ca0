//! Prediction settings: which predictor serves which agents, horizon and the lane-graph model.

use serde::{Deserialize, Serialize};

use super::Check;
use crate::error::InputError;

/// Which predictor serves a group of agents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PredictorKind {
    /// Multimodal lane-graph predictor (falls back to physics off the map).
    LaneGraph,
    /// Constant velocity.
    Cv,
    /// Constant turn rate and velocity.
    Ctrv,
    /// Constant acceleration.
    Ca,
    /// The three physics models as three modes.
    Physics,
    /// The agent's logged future (analysis only).
    Oracle,
}

/// Prediction settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PredictionParams {
    /// Prediction horizon [s]. Default 6.0.
    pub horizon: f64,
    /// Prediction step [s]. Default 0.1 (60 steps).
    pub dt: f64,
    /// Maximum number of modes per agent [-]. Default 6.
    pub modes: usize,
    /// Predictor for cars, trucks, buses and motorcycles. Default lane_graph.
    pub motorized: PredictorKind,
    /// Predictor for pedestrians and bicycles. Default cv.
    pub vru: PredictorKind,
    /// Time window used to estimate speed, acceleration and yaw rate from a track [s]. Default 0.5.
    pub history: f64,
    /// Braking profile deceleration [m/s^2]. Default 3.0.
    pub brake: f64,
    /// Accelerating profile acceleration [m/s^2]. Default 1.5.
    pub accelerate: f64,
    /// Probabilities of the keep / brake / accelerate speed profiles [-]. Default [0.6, 0.2, 0.2].
    pub profile_probabilities: [f64; 3],
    /// Time to complete a lane change [s]; no faster than the distance 1 m/s covers in it (a
    /// vehicle moves sideways only as it moves on). Default 3.0.
    pub lane_change_time: f64,
    /// Time to converge from an off-centre position onto a lane [s]; no faster than the distance
    /// 1 m/s covers in it. Default 2.0.
    pub merge_time: f64,
    /// A lane is a candidate when the agent's heading differs by less than this [rad]. Default 0.8.
    pub max_heading_error: f64,
    /// ... and its centre is within half the lane width plus this margin [m]. Default 1.0.
    pub lateral_margin: f64,
    /// Scale of the lateral-offset likelihood [m]. Default 1.0.
    pub lateral_scale: f64,
    /// Scale of the heading-alignment likelihood [rad]. Default 0.3.
    pub heading_scale: f64,
    /// Lateral speed toward a neighbour lane that doubles its lane-change odds [m/s]. Default 0.5.
    pub lateral_speed_scale: f64,
    /// Prior probability weight of a lane change against keeping the lane [-]. Default 0.15.
    pub lane_change_prior: f64,
}

impl Default for PredictionParams {
    fn default() -> Self {
        Self {
            horizon: 6.0,
            dt: 0.1,
            modes: 6,
            motorized: PredictorKind::LaneGraph,
            vru: PredictorKind::Cv,
            history: 0.5,
            brake: 3.0,
            accelerate: 1.5,
            profile_probabilities: [0.6, 0.2, 0.2],
            lane_change_time: 3.0,
            merge_time: 2.0,
            max_heading_error: 0.8,
            lateral_margin: 1.0,
            lateral_scale: 1.0,
            heading_scale: 0.3,
            lateral_speed_scale: 0.5,
            lane_change_prior: 0.15,
        }
    }
}

/// Most prediction steps per mode (horizon / dt) [-]: 30 s at 0.01 s.
pub const MAX_PREDICTION_STEPS: f64 = 3000.0;

impl PredictionParams {
    pub fn validate(&self, c: &Check) -> Result<(), InputError> {
        c.within("horizon", self.horizon, 0.1, 30.0, "a prediction horizon [s]")?;
        c.within("dt", self.dt, 0.01, 1.0, "a prediction step [s]")?;
        c.require(self.dt <= self.horizon, "dt", "expected dt <= horizon")?;
        c.count("modes", self.modes, 1, 64)?;
        c.within("history", self.history, 1e-3, 10.0, "a history window [s]")?;
        c.within("brake", self.brake, 0.0, 20.0, "a deceleration [m/s^2]")?;
        c.within("accelerate", self.accelerate, 0.0, 20.0, "an acceleration [m/s^2]")?;
        let w = self.profile_probabilities;
        c.require(
            w.iter().all(|&x| (0.0..=1e6).contains(&x)) && w.iter().sum::<f64>() > 0.0,
            "profile_probabilities",
            "expected three weights >= 0 with a positive sum",
        )?;
        c.within("lane_change_time", self.lane_change_time, 0.1, 30.0, "a duration [s]")?;
        c.within("merge_time", self.merge_time, 0.1, 30.0, "a duration [s]")?;
        c.within("max_heading_error", self.max_heading_error, 1e-3, std::f64::consts::PI, "an angle [rad]")?;
        c.within("lateral_margin", self.lateral_margin, 0.0, 50.0, "a margin [m]")?;
        c.within("lateral_scale", self.lateral_scale, 1e-3, 50.0, "a scale [m]")?;
        c.within("heading_scale", self.heading_scale, 1e-3, 10.0, "a scale [rad]")?;
        c.within("lateral_speed_scale", self.lateral_speed_scale, 1e-3, 50.0, "a speed [m/s]")?;
        c.within("lane_change_prior", self.lane_change_prior, 0.0, 1e3, "a weight")
    }
}
