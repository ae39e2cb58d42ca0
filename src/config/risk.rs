//! Risk identification: thresholds, visibility and the baselines' settings.

use serde::{Deserialize, Serialize};

use super::Check;
use crate::error::InputError;

/// Visibility polygon built from the ray endpoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VisibilityShape {
    /// Convex hull of the endpoints (the paper's choice).
    Convex,
    /// The exact star-shaped polygon.
    Exact,
}

/// How an actor's score is read from the field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScoreVariant {
    /// (a) The largest value of actor i's own field over the ego footprint.
    Footprint,
    /// (b) The largest value over the grid of F_ego * F_i, F_ego the MAF of the ego's planned path
    /// (EDRF's interaction risk). `planner risk` only: RiskBench states carry no ego plan.
    Interaction,
}

/// Risk identification on scenarios with a map (`planner risk`) and on RiskBench.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RiskParams {
    /// An actor is flagged risky when its score exceeds this [risk]. Default 20 (our choice).
    pub threshold: f64,
    /// Visibility rays over 2 pi [-]. Default 360.
    pub rays: usize,
    /// Visibility range [m]. Default 50.
    pub max_range: f64,
    /// Visibility polygon. Default convex (the paper's).
    pub visibility: VisibilityShape,
    /// Field of view of the ego's front camera, centred ahead, for visibility-scoped RiskBench
    /// evaluation (`--visibility`) [deg]. Default 120 (the state files list actors up to about 60
    /// degrees either side).
    pub fov: f64,
    /// Scores look at the ego footprint grown by this on every side [m]. Default 0.
    pub score_margin: f64,
    /// RiskBench tracks: velocity fitted over this much history [s]. Default 0.5.
    pub velocity_window: f64,
    /// Score memory [s]: an actor's score is at least its previous score decayed by
    /// exp(-dt / hold_time), so a risk once seen fades instead of flickering; 0 = off. Default 0.
    pub hold_time: f64,
    /// Kalman baseline: forecast horizon [s]. Default 3.0.
    pub kalman_horizon: f64,
    /// Kalman baseline: lead-time discount [s]. Default 1.5.
    pub kalman_discount: f64,
    /// Seed of the random baseline [-]. Default 7.
    pub seed: u64,
    /// Score variant for `planner risk`. Default footprint.
    pub score: ScoreVariant,
}

impl Default for RiskParams {
    fn default() -> Self {
        RiskParams {
            threshold: 20.0,
            rays: 360,
            max_range: 50.0,
            visibility: VisibilityShape::Convex,
            fov: 120.0,
            score_margin: 0.0,
            velocity_window: 0.5,
            hold_time: 0.0,
            kalman_horizon: 3.0,
            kalman_discount: 1.5,
            seed: 7,
            score: ScoreVariant::Footprint,
        }
    }
}

impl RiskParams {
    pub fn validate(&self, c: &Check) -> Result<(), InputError> {
        c.within("threshold", self.threshold, -1e9, 1e9, "a threshold")?;
        c.count("rays", self.rays, 8, 100_000)?;
        c.within("max_range", self.max_range, 0.1, 2000.0, "a range [m]")?;
        c.within("fov", self.fov, 1.0, 360.0, "a field of view [deg]")?;
        c.within("score_margin", self.score_margin, 0.0, 50.0, "a margin [m]")?;
        c.within("velocity_window", self.velocity_window, 1e-3, 10.0, "a window [s]")?;
        c.within("hold_time", self.hold_time, 0.0, 60.0, "a time [s] (0 = no score memory)")?;
        c.within("kalman_horizon", self.kalman_horizon, 1e-3, 30.0, "a horizon [s]")?;
        c.within("kalman_discount", self.kalman_discount, 1e-3, 1e3, "a discount time [s]")
    }
}
