//! The risk-aware MPC: horizon, cost weights, soft-constraint penalties, trust region and budgets.

use serde::{Deserialize, Serialize};

use super::Check;
use crate::error::InputError;

/// How the field is sampled over the ego footprint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FootprintAggregation {
    /// Log-sum-exp over the sample points.
    SmoothMax,
    /// Mean over the sample points.
    Average,
}

/// Which points of the footprint the drivable corridor keeps inside the road.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CorridorPoints {
    /// The four corners, each against the drivable extents at its own station along the route
    /// (what CommonRoad's road-boundary check tests: the whole box).
    Corners,
    /// The footprint centre, half the width inside the extents at its station (the corners
    /// leave the road at a heading error, in curves and where the road narrows).
    Centre,
}

/// The risk-aware MPC.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanParams {
    /// Horizon steps N [-]. Default 50.
    pub steps: usize,
    /// Step [s]. Default 0.1 (5 s horizon).
    pub dt: f64,
    /// Weight alpha of the footprint risk per step [1/risk]. Default 0.02.
    pub w_risk: f64,
    /// Weight of the squared acceleration [s^4/m^2]. Default 0.05.
    pub w_accel: f64,
    /// Weight of the squared steering rate [s^2/rad^2]. Default 2.0.
    pub w_steer_rate: f64,
    /// Weight of the squared change of acceleration between steps [s^4/m^2]. Default 0.2.
    pub w_jerk: f64,
    /// Weight of the squared change of steering rate between steps [s^2/rad^2]. Default 5.0.
    pub w_steer_rate_change: f64,
    /// Route tracking: lateral offset of the footprint centre [1/m^2]. Default 0.5.
    pub w_lateral: f64,
    /// Route tracking: heading error [1/rad^2]. Default 2.0.
    pub w_heading: f64,
    /// Route tracking: deviation from the desired speed [s^2/m^2]. Default 0.3.
    pub w_speed: f64,
    /// Within a timed goal's window (the steps whose time lies in it), the lateral and heading
    /// tracking weights are multiplied by this [-]: the route is bent through the goal region
    /// (see `plan::placement`), and there it matters more than a little risk. Default 10.0.
    pub goal_factor: f64,
    /// Steering angle, to keep it centred [1/rad^2]. Default 1.0.
    pub w_steer: f64,
    /// Terminal weights are the tracking weights times this [-]. Default 5.0.
    pub terminal_factor: f64,
    /// Linear penalty on the speed and steering slack [per m/s or rad]. Default 200.
    pub slack_linear: f64,
    /// Quadratic penalty on the speed and steering slack [per unit^2]. Default 50.
    pub slack_quadratic: f64,
    /// Linear penalty on leaving the drivable corridor [per m]. Default 1e5 (staying on the road
    /// outweighs any risk, the risk budget and the keep-out: a driver brakes before leaving the
    /// road; at 5000 their penalties pushed the ego off the road in 9 of the 126 corpus files).
    pub road_slack_linear: f64,
    /// Quadratic penalty on leaving the drivable corridor [per m^2]. Default 1e5.
    pub road_slack_quadratic: f64,
    /// Evaluate step k against the field k * dt into the prediction (each MAF starting where its
    /// mode has brought the agent, each VRF moved along its velocity); false uses the paper's
    /// field at the planning time for every step. Default true (our choice: a static field makes
    /// the ego yield to where an agent was, not to where it will be).
    pub time_indexed_field: bool,
    /// Risk budget: the footprint risk of the agents' part of the field (MAF + VRF) of the agents
    /// not more than one and a half ego lengths behind it is kept at or below this, softly
    /// [risk]. Risk from traffic behind does not push the ego (it would otherwise speed away
    /// from a follower); `follower_risk_weight` says how much of the followers' risk the cost keeps. Default 60 (our choice: about a walking pedestrian's VRF 2 m ahead of it,
    /// or a car's MAF a third of the way along a 9 m/s path).
    pub risk_budget: f64,
    /// Deceleration of the comfortable braking that sets the attainable risk budget [m/s^2]:
    /// where braking along the route at this rate from the planning instant still leaves more
    /// risk than `risk_budget` at a step, that risk is the step's budget, so that an excess no
    /// comfortable braking avoids is not bought with braking at the cap (the budget is the
    /// smaller of that and following the route at the desired speed). 0 keeps the budget
    /// fixed, as does an ego slower than 0.5 m/s. Default 0 (off). At 3 (`vehicle.comfort_decel`)
    /// the corpus gains a file and a goal, but three steps brake below -4.05 m/s^2 where no
    /// contact forced them, and against reacting traffic one more collision is the ego's
    /// (docs/corpus-history.md).
    pub risk_budget_decel: f64,
    /// Weight in the cost of the footprint risk of the followers: agents behind the ego's rear,
    /// in its lane (beside it by less than its width) at the planning instant [-]. Default 0. A
    /// follower predicted at its own speed drives through an ego that brakes, so its field
    /// rewards braking in front of it (recorded followers then ran into the ego); the risk
    /// budget leaves followers out, and the keep-out covers them only where they are not
    /// predicted ahead of the ego. 1 is the whole field.
    pub follower_risk_weight: f64,
    /// Clearance kept between the ego's covering circles and the predicted agents' [m]. Default 0.3.
    pub collision_margin: f64,
    /// Agent modes at least this likely are kept out of (each agent's most likely mode always) [-].
    /// Default 0.3 (above the 0.2 prior of the predictor's braking and accelerating speed
    /// profiles, so that the keep-out holds each likely path at the agent's own speed and the
    /// field alone weighs the speed alternatives; at 0.2 the keep-out of a lead car's braking
    /// profile and of an overtaking car's accelerating one made the ego brake hard. On the 126
    /// corpus files: checker 107 -> 109, goals 101 -> 105 of 157, collisions in 14 -> 10 files,
    /// braking below -4 m/s^2 in 896 -> 846 steps; 0.5 gave the same).
    pub collision_min_probability: f64,
    /// Linear penalty on intruding into a predicted agent [per m] (this and the quadratic one
    /// both 0 switch the keep-out constraints off). Default 2e4.
    pub collision_slack_linear: f64,
    /// Quadratic penalty on intruding into a predicted agent [per m^2]. Default 2e4.
    pub collision_slack_quadratic: f64,
    /// Linear penalty on exceeding the risk budget [per risk unit] (this and the quadratic one
    /// both 0 switch the budget off). Default 20.
    pub risk_slack_linear: f64,
    /// Quadratic penalty on exceeding the risk budget [per risk unit^2]. Default 0.5.
    pub risk_slack_quadratic: f64,
    /// Footprint sampling: points along the length [-]. Default 5.
    pub footprint_samples_long: usize,
    /// Footprint sampling: points across the width [-]. Default 3.
    pub footprint_samples_lat: usize,
    /// How the samples are combined. Default smooth_max.
    pub footprint_aggregation: FootprintAggregation,
    /// Sharpness of the smooth max [1/risk]. Default 0.5 (within ln(samples)/0.5 = 5.4 of the max).
    pub smooth_max_sharpness: f64,
    /// The footprint points the corridor keeps on the road. Default corners.
    pub corridor_points: CorridorPoints,
    /// Margin kept from the drivable-area edge by those points [m] (with `centre`, beyond half
    /// the width). Default 0.4 (on the 126 corpus files with corners: 98 accepted by CommonRoad's
    /// checker and 12 off the road at 0.4 m, 96 and 16 at 0.2 m; it covers the corners'
    /// linearisation error over a cycle at speed).
    pub road_margin: f64,
    /// Initial trust-region radius on acceleration [m/s^2]. Default 3.0.
    pub trust_accel: f64,
    /// Initial trust-region radius on steering rate [rad/s]. Default 0.4.
    pub trust_steer_rate: f64,
    /// A step is accepted when the actual cost decrease is at least this fraction of the
    /// predicted one [-]. Default 0.1.
    pub trust_accept: f64,
    /// ... and the trust region grows when the fraction is at least this [-]. Default 0.75.
    pub trust_expand: f64,
    /// Growth factor of the trust region after a good step [-]. Default 2.0.
    pub trust_growth: f64,
    /// Shrink factor after a rejected step or a failed QP [-]. Default 0.5.
    pub trust_shrink: f64,
    /// The trust region grows to at most this multiple of its initial radius [-]. Default 4.0.
    pub trust_max_factor: f64,
    /// Below this multiple of its initial radius the trust region counts as collapsed [-]. Default 1e-4.
    pub trust_min_factor: f64,
    /// SCP iterations per cold plan [-]. Default 12 (measured: every one of the 13 reference
    /// problems converges or stalls within 10).
    pub max_iterations: usize,
    /// SCP iterations when warm-started from the previous cycle, as in the closed loop [-]. Default 1
    /// (a real-time iteration: one convexified step per cycle from the shifted previous plan).
    pub max_iterations_warm: usize,
    /// Initial guesses a cold plan descends from [-]: the SCP runs from each of this many of the
    /// cheapest ([`crate::plan::Problem::initial_guesses`]) and keeps the cheapest result, since
    /// the risk field is not convex and a local method keeps the basin it starts in. Default 1.
    pub cold_starts: usize,
    /// Further initial guesses a single cold start descends from when it stalls [-] (the
    /// cheapest plan is kept). Default 1. A stall is a step of the cost the local method did not
    /// get past, where another basin is worth one more descent; converged cold plans cost
    /// nothing more. On USA_Lanker-1_3's reference problem the cold plan stalled after three
    /// iterations 1.5 % above IPOPT's cost; the next guess's plan lies 1.3 % below it.
    pub stall_restarts: usize,
    /// First-order optimality: the SCP has converged when, within a trust region at least as
    /// large as the initial one, its convex model predicts a cost decrease below this times the
    /// cost (at least 1) [-]. Default 1e-3 (measured: costs within 0.1 % of those at 1e-4).
    pub tolerance: f64,
    /// The same for warm-started cycles [-]. Default 1e-6 (measured: skipping the small corrections
    /// a looser tolerance allows makes the closed loop's inputs alternate between cycles).
    pub tolerance_warm: f64,
    /// ... or after this much wall-clock time [ms]; 0 disables it. Default 0 (a wall-clock budget
    /// makes the result depend on the machine, so it is off unless hard real time is wanted).
    pub time_budget_ms: f64,
    /// Failed QPs tolerated (each shrinks the trust region) before the braking fallback [-]. Default 3.
    pub max_failures: usize,
    /// Interior-point iterations allowed per QP; a QP that needs more counts as failed [-]. Default 100.
    pub qp_max_iterations: u32,
    /// Each QP of a cold plan is solved to this duality gap, absolute and relative (on the
    /// equilibrated QP; feasibility is always solved to 1e-5) [-]. Default 1e-5.
    pub qp_gap: f64,
    /// The same for the QPs of warm-started cycles [-]. Default 1e-5. Measured: 1e-4 takes the
    /// plan bench's warm cycle from 11 to 10 interior-point iterations (no gap up to 1e-3 fewer),
    /// but in two corpus replays it reached 3 goals fewer than 1e-5 (99 / 157 against 102, with
    /// 975 steps below -4 m/s^2 against 878), so the warm cycles keep the cold plans' gap.
    pub qp_gap_warm: f64,
    /// A QP of a warm-started cycle also counts as solved once its duality gap is below this
    /// fraction of the decrease its iterate predicts from the linearisation point (feasible by
    /// construction; the gap bounds the iterate's distance from the QP's optimum, so the
    /// predicted decrease that the cycle's one step is accepted or refused by is then known to
    /// this fraction); 0 = off [-]. Default 0.01. Cold plans iterate to an optimum and solve
    /// every QP to `qp_gap`. Measured: the plan bench's warm cycle 11 -> 8 interior-point
    /// iterations (0.001: 9); applied to cold plans too, it changed US101-4_1's first plan and
    /// the ego then ran into an agent there.
    pub qp_gap_of_decrease: f64,
    /// Deceleration of the braking fallback [m/s^2]. Default 4.0.
    pub fallback_decel: f64,
    /// The optimiser brakes at most this hard [m/s^2]; harder braking, down to
    /// `vehicle.min_accel`, is left to the checked safety filter, which brakes hard (or swerves
    /// while braking) only where a plan would touch an agent within `safety_horizon`; 0 =
    /// `vehicle.min_accel` binds. Default 4.0 (a driver's firm braking; on the 126 corpus files
    /// against 0: steps braking below -4.05 m/s^2 709 -> 11, checker 110 and collision files 10
    /// either way, goals 115 -> 114 of 157; against reacting traffic 563 -> 15 steps, goals 104 ->
    /// 103, collision files 8 -> 7; NGSIM 7 -> 0 steps, goals 7/8 either way. Before the filter
    /// could swerve, the cap cost 2 checker files and 3 collision files.)
    pub max_planned_decel: f64,
    /// The checked safety filter's horizon [s]: a plan whose footprint box touches the box of a
    /// likely predicted mode of an agent that is not a follower within this time is replaced by
    /// the checked alternative that touches latest (see `plan::safety`); 0 = off. Default 2.0
    /// (braking at 6 m/s^2 from 12 m/s, a speed of urban traffic, takes that long).
    pub safety_horizon: f64,
    /// The agents' boxes are grown by this on every side for the safety filter's check [m].
    /// Default 0.1.
    pub safety_margin: f64,
}

impl Default for PlanParams {
    fn default() -> Self {
        Self {
            steps: 50,
            dt: 0.1,
            w_risk: 0.02,
            w_accel: 0.05,
            w_steer_rate: 2.0,
            w_jerk: 0.2,
            w_steer_rate_change: 5.0,
            w_lateral: 0.5,
            w_heading: 2.0,
            w_speed: 0.3,
            goal_factor: 10.0,
            w_steer: 1.0,
            terminal_factor: 5.0,
            slack_linear: 200.0,
            slack_quadratic: 50.0,
            road_slack_linear: 1e5,
            road_slack_quadratic: 1e5,
            time_indexed_field: true,
            risk_budget: 60.0,
            risk_budget_decel: 0.0,
            follower_risk_weight: 0.0,
            collision_margin: 0.3,
            collision_min_probability: 0.3,
            collision_slack_linear: 2e4,
            collision_slack_quadratic: 2e4,
            risk_slack_linear: 20.0,
            risk_slack_quadratic: 0.5,
            footprint_samples_long: 5,
            footprint_samples_lat: 3,
            footprint_aggregation: FootprintAggregation::SmoothMax,
            smooth_max_sharpness: 0.5,
            corridor_points: CorridorPoints::Corners,
            road_margin: 0.4,
            trust_accel: 3.0,
            trust_steer_rate: 0.4,
            trust_accept: 0.1,
            trust_expand: 0.75,
            trust_growth: 2.0,
            trust_shrink: 0.5,
            trust_max_factor: 4.0,
            trust_min_factor: 1e-4,
            max_iterations: 12,
            max_iterations_warm: 1,
            cold_starts: 1,
            stall_restarts: 1,
            tolerance: 1e-3,
            tolerance_warm: 1e-6,
            time_budget_ms: 0.0,
            max_failures: 3,
            qp_max_iterations: 100,
            qp_gap: 1e-5,
            qp_gap_warm: 1e-5,
            qp_gap_of_decrease: 0.01,
            fallback_decel: 4.0,
            max_planned_decel: 4.0,
            safety_horizon: 2.0,
            safety_margin: 0.1,
        }
    }
}

/// Most horizon steps [-].
pub const MAX_STEPS: usize = 400;
/// Longest horizon steps * dt [s].
pub const MAX_HORIZON: f64 = 30.0;

impl PlanParams {
    /// The horizon N * dt [s].
    pub fn horizon(&self) -> f64 {
        self.steps as f64 * self.dt
    }

    pub fn validate(&self, c: &Check) -> Result<(), InputError> {
        c.count("steps", self.steps, 1, MAX_STEPS)?;
        c.within("dt", self.dt, 0.01, 1.0, "a planning step [s]")?;
        c.require(
            self.horizon() <= MAX_HORIZON,
            "steps",
            &format!("expected a horizon steps * dt of at most {MAX_HORIZON} s, found {} s", self.horizon()),
        )?;
        let w = "a weight";
        for (name, v) in [
            ("w_risk", self.w_risk),
            ("w_accel", self.w_accel),
            ("w_steer_rate", self.w_steer_rate),
            ("w_jerk", self.w_jerk),
            ("w_steer_rate_change", self.w_steer_rate_change),
            ("w_lateral", self.w_lateral),
            ("w_heading", self.w_heading),
            ("w_speed", self.w_speed),
            ("goal_factor", self.goal_factor),
            ("w_steer", self.w_steer),
            ("terminal_factor", self.terminal_factor),
            ("risk_slack_linear", self.risk_slack_linear),
            ("risk_slack_quadratic", self.risk_slack_quadratic),
            ("collision_slack_linear", self.collision_slack_linear),
            ("collision_slack_quadratic", self.collision_slack_quadratic),
        ] {
            // Both penalties of a soft constraint at 0 switch it off.
            c.within(name, v, 0.0, 1e9, w)?;
        }
        for (name, v) in [
            ("slack_linear", self.slack_linear),
            ("slack_quadratic", self.slack_quadratic),
            ("road_slack_linear", self.road_slack_linear),
            ("road_slack_quadratic", self.road_slack_quadratic),
        ] {
            c.within(name, v, 1e-12, 1e9, "a positive penalty")?;
        }
        c.within("risk_budget", self.risk_budget, 1e-9, 1e9, "a positive risk budget")?;
        c.within("risk_budget_decel", self.risk_budget_decel, 0.0, 20.0, "a deceleration [m/s^2] (0: off)")?;
        c.within("follower_risk_weight", self.follower_risk_weight, 0.0, 1.0, "a weight in [0, 1]")?;
        c.within("collision_margin", self.collision_margin, 0.0, 10.0, "a clearance [m]")?;
        c.within("collision_min_probability", self.collision_min_probability, 0.0, 1.0, "a probability")?;
        c.count("footprint_samples_long", self.footprint_samples_long, 1, 32)?;
        c.count("footprint_samples_lat", self.footprint_samples_lat, 1, 32)?;
        c.within("smooth_max_sharpness", self.smooth_max_sharpness, 1e-3, 100.0, "a sharpness [1/risk]")?;
        c.within("road_margin", self.road_margin, 0.0, 5.0, "a margin [m]")?;
        c.within("trust_accel", self.trust_accel, 1e-12, 100.0, "a trust radius [m/s^2]")?;
        c.within("trust_steer_rate", self.trust_steer_rate, 1e-12, 10.0, "a trust radius [rad/s]")?;
        c.within("trust_accept", self.trust_accept, 0.0, 0.99, "a ratio")?;
        c.within("trust_expand", self.trust_expand, self.trust_accept, 1.0, "a ratio at least trust_accept")?;
        c.within("trust_growth", self.trust_growth, 1.0, 100.0, "a factor")?;
        c.within("trust_shrink", self.trust_shrink, 0.01, 0.99, "a factor")?;
        c.within("trust_max_factor", self.trust_max_factor, 1.0, 1e6, "a factor")?;
        c.within("trust_min_factor", self.trust_min_factor, 1e-12, 1.0, "a factor")?;
        c.count("max_iterations", self.max_iterations, 1, 1000)?;
        c.count("max_iterations_warm", self.max_iterations_warm, 1, 1000)?;
        c.count("cold_starts", self.cold_starts, 1, 16)?;
        c.count("stall_restarts", self.stall_restarts, 0, 16)?;
        c.within("tolerance", self.tolerance, 0.0, 1.0, "a relative tolerance")?;
        c.within("tolerance_warm", self.tolerance_warm, 0.0, 1.0, "a relative tolerance")?;
        c.within("time_budget_ms", self.time_budget_ms, 0.0, 1e6, "a budget [ms]")?;
        c.count("max_failures", self.max_failures, 1, 100)?;
        c.count("qp_max_iterations", self.qp_max_iterations as usize, 1, 10_000)?;
        c.within("qp_gap", self.qp_gap, 1e-12, 1e-1, "a duality gap tolerance")?;
        c.within("qp_gap_warm", self.qp_gap_warm, 1e-12, 1e-1, "a duality gap tolerance")?;
        c.within("qp_gap_of_decrease", self.qp_gap_of_decrease, 0.0, 0.5, "a fraction of the predicted decrease")?;
        c.within("fallback_decel", self.fallback_decel, 0.1, 30.0, "a deceleration [m/s^2]")?;
        c.within("max_planned_decel", self.max_planned_decel, 0.0, 30.0, "a deceleration [m/s^2] (0: the vehicle's)")?;
        c.within("safety_horizon", self.safety_horizon, 0.0, MAX_HORIZON, "a horizon [s]")?;
        c.within("safety_margin", self.safety_margin, 0.0, 5.0, "a margin [m]")
    }
}
