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

/// How MC-Risk predicts an actor's motion relative to the ego on RiskBench states.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RelativeMotion {
    /// One mode: constant relative velocity.
    Cv,
    /// One mode: the relative velocity turning at the track's turn rate.
    Ctrv,
    /// One mode: the relative velocity changing at the track's acceleration along it.
    Ca,
    /// Three equally likely modes from the physics predictors, on the relative track: constant
    /// velocity, constant turn rate of the relative velocity (CTRV) and constant acceleration (CA).
    Physics,
}

/// How a RiskBench track's relative velocity is estimated (MC-Risk and Range).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Tracker {
    /// Least-squares slope over `velocity_window`.
    LeastSquares,
    /// A constant-velocity Kalman filter, the baseline's, with MC-Risk's own noise
    /// (`tracker_accel_noise`, `tracker_position_noise`): filtered position and velocity.
    Kalman,
}

/// How MC-Risk's field on RiskBench states attenuates along a predicted mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Attenuation {
    /// The paper's height `q (s - s_pt)^2` with the path-aggregated virtual mass.
    Path,
    /// Time to conflict instead: the virtual mass times exp(-t / `conflict_time`), t the time
    /// the mode reaches the point; the field also covers the actor's current position (a disc of
    /// the start width), so an actor that does not move relative to the ego still has one.
    Time,
}

/// What MC-Risk's RiskBench score reads from an actor's field over the (grown) ego footprint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum McValue {
    /// The field value itself (the paper's r_{i,t}): height, virtual mass and cross-section.
    Field,
    /// How deep the ego lies in the field, in [0, 1]: the Gaussian cross-section
    /// exp(-z^2 / 2) (z = distance from the mode's path in sigmas, 0 beyond `cutoff_sigmas`),
    /// times the height relative to the path start (1 - s / s_pt)^2 with `path` attenuation
    /// (1 with `time`), times the time-to-conflict weight, times the mode probability. No mass:
    /// the field's shape, not its magnitude, so that actors of any relative speed compare.
    Depth,
    /// The depth at the actor's box: along each mode, the Gaussian cross-section of the gap
    /// between the actor's box (a car along its relative velocity when unknown) and the ego's
    /// box grown by `score_margin`, in the MAF's width at that point of the path, times the
    /// time-to-conflict weight and the mode probability; the largest over the path. The field's
    /// width and time weighting with the actor's extent, read at the footprint's nearest point
    /// exactly instead of at samples.
    Gap,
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
    /// RiskBench tracks: relative acceleration and turn rate from the change of the fitted
    /// velocity over this much history [s]. Default 0.25.
    pub motion_window: f64,
    /// MC-Risk on RiskBench: how the relative position and velocity are estimated. Default
    /// least_squares.
    pub tracker: Tracker,
    /// MC-Risk on RiskBench: the relative-motion model. Default cv.
    pub relative_motion: RelativeMotion,
    /// MC-Risk on RiskBench: attenuation along a mode. Default path (the paper's).
    pub attenuation: Attenuation,
    /// MC-Risk on RiskBench with `path` attenuation: the field also covers the actor's current
    /// position, a disc of the start width at the start height (the paper's field is zero behind
    /// the path start). Default false.
    pub start_disc: bool,
    /// MC-Risk on RiskBench: time-to-conflict weighting, each footprint sample's field times
    /// exp(-t / this), t the time the mode reaches the sample's foot point; 0 = off [s]. Default 0.
    pub conflict_time: f64,
    /// MC-Risk on RiskBench with the gap score: time to contact, the score times
    /// exp(-t_c / this), t_c the first time the mode's box touches the ego's (ungrown) box, the
    /// prediction horizon when it never does; 0 = off [s]. Default 0.
    pub contact_time: f64,
    /// MC-Risk on RiskBench: what the score reads from the field. Default field.
    pub mc_value: McValue,
    /// Score memory [s]: an actor's score is at least its previous score decayed by
    /// exp(-dt / hold_time), so a risk once seen fades instead of flickering; 0 = off. Default 0.
    pub hold_time: f64,
    /// Frame competition, MC-Risk (Kalman: `kalman_frame_share`, Range: `range_frame_share`):
    /// each score times (score / the frame's largest score)^this, so that an actor outscored by
    /// another in the same frame is damped; 0 = off [-]. Default 0.
    pub frame_share: f64,
    /// Kalman baseline: its own frame competition exponent (as `frame_share`, which then does not
    /// apply to it), so that one config file holds each method's tuned value; 0 = off [-].
    /// Default 0.
    pub kalman_frame_share: f64,
    /// Range baseline: its own frame competition exponent (as `frame_share`, which then does not
    /// apply to it); 0 = off, the untuned baseline [-]. Default 0.
    pub range_frame_share: f64,
    /// Kalman baseline: forecast horizon [s]. Default 3.0.
    pub kalman_horizon: f64,
    /// Kalman baseline: lead-time discount [s]. Default 1.5.
    pub kalman_discount: f64,
    /// Kalman baseline: white-noise acceleration of the filter [m/s^2]. Default 2.0.
    pub kalman_accel_noise: f64,
    /// Kalman baseline: position measurement noise of the filter [m]. Default 0.3.
    pub kalman_position_noise: f64,
    /// MC-Risk with `tracker = "kalman"`: white-noise acceleration of its filter (its own, so
    /// that each method's search tunes its own filter) [m/s^2]. Default 2.0.
    pub tracker_accel_noise: f64,
    /// MC-Risk with `tracker = "kalman"`: position measurement noise of its filter [m].
    /// Default 0.3.
    pub tracker_position_noise: f64,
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
            motion_window: 0.25,
            tracker: Tracker::LeastSquares,
            relative_motion: RelativeMotion::Cv,
            attenuation: Attenuation::Path,
            start_disc: false,
            conflict_time: 0.0,
            contact_time: 0.0,
            mc_value: McValue::Field,
            hold_time: 0.0,
            frame_share: 0.0,
            kalman_frame_share: 0.0,
            range_frame_share: 0.0,
            kalman_horizon: 3.0,
            kalman_discount: 1.5,
            kalman_accel_noise: 2.0,
            kalman_position_noise: 0.3,
            tracker_accel_noise: 2.0,
            tracker_position_noise: 0.3,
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
        c.within("motion_window", self.motion_window, 1e-3, 10.0, "a window [s]")?;
        c.within("conflict_time", self.conflict_time, 0.0, 1e3, "a time [s] (0 = off)")?;
        c.within("contact_time", self.contact_time, 0.0, 1e3, "a time [s] (0 = off)")?;
        c.within("hold_time", self.hold_time, 0.0, 60.0, "a time [s] (0 = no score memory)")?;
        c.within("frame_share", self.frame_share, 0.0, 100.0, "an exponent (0 = off)")?;
        c.within("kalman_frame_share", self.kalman_frame_share, 0.0, 100.0, "an exponent (0 = off)")?;
        c.within("range_frame_share", self.range_frame_share, 0.0, 100.0, "an exponent (0 = off)")?;
        c.within("kalman_horizon", self.kalman_horizon, 1e-3, 30.0, "a horizon [s]")?;
        c.within("kalman_discount", self.kalman_discount, 1e-3, 1e3, "a discount time [s]")?;
        c.within("kalman_accel_noise", self.kalman_accel_noise, 1e-3, 100.0, "an acceleration noise [m/s^2]")?;
        c.within("kalman_position_noise", self.kalman_position_noise, 1e-4, 10.0, "a position noise [m]")?;
        c.within("tracker_accel_noise", self.tracker_accel_noise, 1e-3, 100.0, "an acceleration noise [m/s^2]")?;
        c.within("tracker_position_noise", self.tracker_position_noise, 1e-4, 10.0, "a position noise [m]")
    }
}
