//! Every tunable parameter, in one documented struct. `configs/default.toml` states the same
//! values with units and sources; a test checks that file equals [`Config::default`].
//! Partial config files are allowed: missing keys take the defaults, unknown keys are errors.

use serde::{Deserialize, Serialize};

use crate::error::InputError;
use crate::io::source::Source;

/// The shipped default config, with comments (what `planner config` prints).
pub const DEFAULT_TOML: &str = include_str!("../configs/default.toml");

/// All parameters of the planner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub field: FieldParams,
    pub prediction: PredictionParams,
    pub grid: GridParams,
    pub vehicle: VehicleParams,
    pub plan: PlanParams,
    pub risk: RiskParams,
    pub commonroad: CommonRoadParams,
}

/// CommonRoad import and solution export.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommonRoadParams {
    /// The ego's vehicle type, CommonRoad's numbering: 1 Ford Escort, 2 BMW 320i, 3 VW Vanagon.
    /// It sets the ego's size, wheelbase, rear-axle position and steering limits on import, and
    /// the solution's vehicle id (`KS<type>`). Default 2 (CommonRoad's usual choice).
    pub vehicle_type: u8,
    /// Cost function named in the solution's benchmark id. Default `JB1`.
    pub cost_function: String,
}

impl Default for CommonRoadParams {
    fn default() -> Self {
        CommonRoadParams { vehicle_type: 2, cost_function: "JB1".into() }
    }
}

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
    /// (a) The largest value of actor i's own field over the ego footprint (default).
    Footprint,
    /// (b) The largest value over the grid of F_ego * F_i, F_ego the MAF of the ego's planned path
    /// (EDRF's interaction risk). `planner risk` only: RiskBench states carry no ego plan.
    Interaction,
}

/// Risk identification on scenarios with a map (`planner risk`).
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
    /// Scores look at the ego footprint grown by this on every side [m]. Default 0.
    pub score_margin: f64,
    /// RiskBench tracks: velocity fitted over this much history [s]. Default 0.5.
    pub velocity_window: f64,
    /// Score memory [s]: an actor's score is at least its previous score decayed by
    /// exp(-dt / hold_time), so a risk once seen fades instead of flickering. 0 = off (default).
    pub hold_time: f64,
    /// Kalman baseline: forecast horizon and lead-time discount [s]. Default 3.0 and 1.5.
    pub kalman_horizon: f64,
    pub kalman_discount: f64,
    /// Seed of the random baseline. Default 7.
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

/// A value per agent class.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerClass {
    pub car: f64,
    pub truck: f64,
    pub bus: f64,
    pub motorcycle: f64,
    pub bicycle: f64,
    pub pedestrian: f64,
}

impl PerClass {
    pub fn get(&self, class: crate::scene::AgentClass) -> f64 {
        use crate::scene::AgentClass::*;
        match class {
            Car => self.car,
            Truck => self.truck,
            Bus => self.bus,
            Motorcycle => self.motorcycle,
            Bicycle => self.bicycle,
            Pedestrian => self.pedestrian,
        }
    }
    fn values(&self) -> [(&'static str, f64); 6] {
        [
            ("car", self.car),
            ("truck", self.truck),
            ("bus", self.bus),
            ("motorcycle", self.motorcycle),
            ("bicycle", self.bicycle),
            ("pedestrian", self.pedestrian),
        ]
    }
}

/// Parameters of the three field components and the ablation switches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct FieldParams {
    pub maf: MafParams,
    pub vrf: VrfParams,
    pub rpf: RpfParams,
    pub ablation: Ablation,
}

/// Unit in which speed enters the virtual-mass fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpeedUnit {
    /// km/h, as in Wang et al.'s driving safety field fit (default).
    Kmh,
    /// m/s.
    Ms,
}

/// Motorized-agent field (MAF).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MafParams {
    /// Height attenuation `a(s) = q (s - s_pt)^2` [1/m^2]. Default 1e-4 (EDRF).
    pub q: f64,
    /// Width growth with arc length [m/m]. Default 0.04 (EDRF).
    pub b: f64,
    /// Width growth with mean |curvature| [m]. Default 1.0 (EDRF).
    pub k: f64,
    /// Initial width [m]. Default 0.5 (EDRF).
    pub c: f64,
    /// Velocity-variant width gain [s]. Default 0.05 (our choice; MC-Risk gives no value).
    pub k_v: f64,
    /// Lower bound on sigma [m]. Default 0.1 (EDRF code).
    pub sigma_min: f64,
    /// Upper bound on sigma [m]. Default 4.0 (about one lane).
    pub sigma_max: f64,
    /// Virtual-mass fit `alpha` [-]. Default 1.566e-14 (Wang et al. 2015).
    pub alpha: f64,
    /// Virtual-mass fit `beta` [-]. Default 6.687 (Wang et al. 2015).
    pub beta: f64,
    /// Virtual-mass fit `gamma` [-]. Default 0.3345 (Wang et al. 2015).
    pub gamma: f64,
    /// Unit of speed inside the virtual-mass fit. Default km/h (the fit's own unit).
    pub speed_unit: SpeedUnit,
    /// Vehicle mass m_v per class [kg] (public EDRF re-implementation).
    pub mass: PerClass,
    /// Type factor T per class [-] (public EDRF re-implementations).
    pub type_factor: PerClass,
    /// The Gaussian cross-section is truncated beyond this many sigmas [-]. Default 5.3
    /// (exp(-5.3^2/2) < 1e-6 of the ridge height): makes rasterisation local and fast.
    pub cutoff_sigmas: f64,
}

impl Default for MafParams {
    fn default() -> Self {
        Self {
            q: 1e-4,
            b: 0.04,
            k: 1.0,
            c: 0.5,
            k_v: 0.05,
            sigma_min: 0.1,
            sigma_max: 4.0,
            alpha: 1.566e-14,
            beta: 6.687,
            gamma: 0.3345,
            speed_unit: SpeedUnit::Kmh,
            mass: PerClass {
                car: 1500.0,
                truck: 8000.0,
                bus: 12000.0,
                motorcycle: 250.0,
                bicycle: 90.0,
                pedestrian: 70.0,
            },
            type_factor: PerClass { car: 1.0, truck: 1.5, bus: 1.5, motorcycle: 1.0, bicycle: 1.0, pedestrian: 1.0 },
            cutoff_sigmas: 5.3,
        }
    }
}

/// Shape of the VRF kernel for one VRU class.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VrfShape {
    /// Longitudinal base extent gamma_v [m].
    pub gamma_v: f64,
    /// Lateral base extent delta_v [m]; must be below gamma_v.
    pub delta_v: f64,
}

/// Vulnerable-road-user field (VRF).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VrfParams {
    /// Peak height H [-]. Default 150 (about a car's MAF peak at 9 m/s; our choice).
    pub h: f64,
    /// Pedestrian kernel. Default gamma_v 1.0 m, delta_v 0.8 m (our choice).
    pub pedestrian: VrfShape,
    /// Bicycle kernel. Default gamma_v 1.5 m, delta_v 0.6 m (our choice).
    pub bicycle: VrfShape,
    /// Longitudinal growth with |v_par| [s]. Default 1.0 (our choice).
    pub k_pl: f64,
    /// Lateral growth with |v_perp| [s]. Default 0.3 (our choice).
    pub k_pw: f64,
    /// Forward shift of the centre per |v_par| [s]. Default 0.5 (our choice).
    pub lambda_f: f64,
}

impl Default for VrfParams {
    fn default() -> Self {
        Self {
            h: 150.0,
            pedestrian: VrfShape { gamma_v: 1.0, delta_v: 0.8 },
            bicycle: VrfShape { gamma_v: 1.5, delta_v: 0.6 },
            k_pl: 1.0,
            k_pw: 0.3,
            lambda_f: 0.5,
        }
    }
}

/// Road penalty field (RPF).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RpfParams {
    /// Penalty outside the drivable area [-]. Default 150 (our choice).
    pub lambda_off: f64,
    /// Height on opposite-direction lane centerlines [-]. Default 75 (our choice).
    pub lambda_opp: f64,
    /// Height on same-direction lane centerlines [-]. Default 30 (our choice; ratio lane/obstacle
    /// after Wolf & Burdick).
    pub lambda_same: f64,
    /// Spread around same-direction centerlines [m]. Default 0.6 (our choice).
    pub sigma_same: f64,
    /// Spread around opposite-direction centerlines [m]. Default 0.9 (our choice).
    pub sigma_opp: f64,
    /// Lane terms are truncated beyond this many sigmas [-]. Default 5.3 (below 1e-6 of the peak).
    pub cutoff_sigmas: f64,
}

impl Default for RpfParams {
    fn default() -> Self {
        Self {
            lambda_off: 150.0,
            lambda_opp: 75.0,
            lambda_same: 30.0,
            sigma_same: 0.6,
            sigma_opp: 0.9,
            cutoff_sigmas: 5.3,
        }
    }
}

/// The paper's ablations. All `false` is the full method.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ablation {
    /// Without velocity-variant width: k_v is taken as 0.
    pub no_velocity_width: bool,
    /// Without VRF: VRUs get an MAF like motorized agents.
    pub no_vrf: bool,
    /// Without RPF: the road term is left out.
    pub no_rpf: bool,
}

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
    /// Probabilities of the keep / brake / accelerate speed profiles [-]. Default 0.6, 0.2, 0.2.
    pub profile_probabilities: [f64; 3],
    /// Time to complete a lane change [s]. Default 3.0.
    pub lane_change_time: f64,
    /// Time to converge from an off-centre position onto a lane [s]. Default 2.0.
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

/// The bird's-eye-view grid, centred on the ego.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GridParams {
    /// Extent along x [m]. Default 100.
    pub size_x: f64,
    /// Extent along y [m]. Default 100.
    pub size_y: f64,
    /// Cell size [m]. Default 0.5.
    pub resolution: f64,
}

impl Default for GridParams {
    fn default() -> Self {
        Self { size_x: 100.0, size_y: 100.0, resolution: 0.5 }
    }
}

/// Limits of the ego vehicle (its size and wheelbase come from the scenario).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Speed limits [m/s]. Default 0 and 20 (no reversing).
    pub min_speed: f64,
    pub max_speed: f64,
    /// Acceleration limits [m/s^2]. Default -6 (hard braking) and 2.5.
    pub min_accel: f64,
    pub max_accel: f64,
    /// Steering-angle bound [rad]. Default 0.6.
    pub max_steer: f64,
    /// Steering-rate bound [rad/s]. Default 0.6.
    pub max_steer_rate: f64,
    /// Lateral acceleration used to cap the desired speed on curves [m/s^2]. Default 2.5.
    pub comfort_lat_accel: f64,
    /// Lateral-acceleration limit of the plan, `v^2 tan(steer) / L` (soft, as the steering
    /// bound) [m/s^2]. Default 4.0, below nuPlan's comfort bound 4.89 and well inside tyre limits.
    pub max_lat_accel: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            min_speed: 0.0,
            max_speed: 20.0,
            min_accel: -6.0,
            max_accel: 2.5,
            max_steer: 0.6,
            max_steer_rate: 0.6,
            comfort_lat_accel: 2.5,
            max_lat_accel: 4.0,
        }
    }
}

/// How the field is sampled over the ego footprint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FootprintAggregation {
    /// Log-sum-exp over the sample points (default).
    SmoothMax,
    /// Mean over the sample points.
    Average,
}

/// The risk-aware MPC: horizon, cost weights, trust region and budgets.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanParams {
    /// Horizon steps N [-]. Default 50.
    pub steps: usize,
    /// Step [s]. Default 0.1 (5 s horizon).
    pub dt: f64,
    /// Weight alpha of the footprint risk per step [1/risk]. Default 0.02.
    pub w_risk: f64,
    /// Weights beta of the input effort: acceleration [s^4/m^2], steering rate [s^2/rad^2]. Default 0.05, 2.0.
    pub w_accel: f64,
    pub w_steer_rate: f64,
    /// Weights gamma of input changes between steps (same units). Default 0.2, 5.0.
    pub w_jerk: f64,
    pub w_steer_rate_change: f64,
    /// Route tracking: lateral offset [1/m^2], heading [1/rad^2], speed [s^2/m^2]. Default 0.5, 2.0, 0.3.
    pub w_lateral: f64,
    pub w_heading: f64,
    pub w_speed: f64,
    /// Steering angle, to keep it centred [1/rad^2]. Default 1.0.
    pub w_steer: f64,
    /// Terminal weights are the tracking weights times this [-]. Default 5.
    pub terminal_factor: f64,
    /// Linear and quadratic penalties on the speed and steering slack [per m/s or rad, per unit^2]. Default 200, 50.
    pub slack_linear: f64,
    pub slack_quadratic: f64,
    /// Linear and quadratic penalties on leaving the drivable corridor [per m, per m^2]. Default 5000, 5000:
    /// staying on the road outweighs any risk the budget can price.
    pub road_slack_linear: f64,
    pub road_slack_quadratic: f64,
    /// Evaluate step k against the field k * dt into the prediction (each MAF starting where its
    /// mode has brought the agent, each VRF moved along its velocity); false uses the paper's
    /// field at the planning time for every step. Default true (our choice: a static field makes
    /// the ego yield to where an agent was, not to where it will be).
    pub time_indexed_field: bool,
    /// Risk budget: the footprint risk of the agents' part of the field (MAF + VRF) of the agents
    /// not more than one ego length behind it is kept at or below this, softly [risk]. Risk from traffic behind stays in
    /// the cost but does not push the ego (it would otherwise speed away from a follower). Default 60 (our choice: about a walking pedestrian's VRF 2 m
    /// ahead of it, or a car's MAF a third of the way along a 9 m/s path).
    pub risk_budget: f64,
    /// Clearance kept between the ego's covering circles and the predicted agents' [m]. Default 0.3.
    pub collision_margin: f64,
    /// Agent modes at least this likely are kept out of (each agent's most likely mode always) [-]. Default 0.2.
    pub collision_min_probability: f64,
    /// Linear and quadratic penalties on intruding into a predicted agent [per m, per m^2]. Default 2e4, 2e4.
    pub collision_slack_linear: f64,
    pub collision_slack_quadratic: f64,
    /// Linear and quadratic penalties on exceeding the risk budget [per risk unit, per unit^2]. Default 20, 0.5.
    pub risk_slack_linear: f64,
    pub risk_slack_quadratic: f64,
    /// Footprint sampling: points along the length and across the width [-]. Default 5 and 3.
    pub footprint_samples_long: usize,
    pub footprint_samples_lat: usize,
    /// How the samples are combined. Default smooth_max.
    pub footprint_aggregation: FootprintAggregation,
    /// Sharpness of the smooth max [1/risk]. Default 0.5 (within ln(samples)/0.5 = 5.4 of the max).
    pub smooth_max_sharpness: f64,
    /// Margin kept from the drivable-area edge by the footprint centre's corridor, beyond half the
    /// width [m]. Default 0.4 (covers the corners at heading errors up to about 10 degrees).
    pub road_margin: f64,
    /// Initial trust-region radii on acceleration [m/s^2] and steering rate [rad/s]. Default 3.0, 0.4.
    pub trust_accel: f64,
    pub trust_steer_rate: f64,
    /// SCP stops after this many iterations [-]. Default 6.
    pub max_iterations: usize,
    /// ... or this many when warm-started from the previous cycle, as in the closed loop [-]. Default 1
    /// (a real-time iteration: one convexified step per cycle from the shifted previous plan).
    pub max_iterations_warm: usize,
    /// ... or when the relative cost decrease falls below this [-]. Default 1e-2.
    pub tolerance: f64,
    /// ... or after this much wall-clock time [ms]; 0 disables it. Default 0: a wall-clock budget
    /// makes the result depend on the machine, so it is off unless hard real time is wanted.
    pub time_budget_ms: f64,
    /// Failed QPs tolerated (each shrinks the trust region) before the braking fallback [-]. Default 3.
    pub max_failures: usize,
    /// Interior-point iterations allowed per QP; a QP that needs more counts as failed [-]. Default 100.
    pub qp_max_iterations: u32,
    /// Deceleration of the braking fallback [m/s^2]. Default 4.0.
    pub fallback_decel: f64,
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
            w_steer: 1.0,
            terminal_factor: 5.0,
            slack_linear: 200.0,
            slack_quadratic: 50.0,
            road_slack_linear: 5000.0,
            road_slack_quadratic: 5000.0,
            time_indexed_field: true,
            risk_budget: 60.0,
            collision_margin: 0.3,
            collision_min_probability: 0.2,
            collision_slack_linear: 2e4,
            collision_slack_quadratic: 2e4,
            risk_slack_linear: 20.0,
            risk_slack_quadratic: 0.5,
            footprint_samples_long: 5,
            footprint_samples_lat: 3,
            footprint_aggregation: FootprintAggregation::SmoothMax,
            smooth_max_sharpness: 0.5,
            road_margin: 0.4,
            trust_accel: 3.0,
            trust_steer_rate: 0.4,
            max_iterations: 6,
            max_iterations_warm: 1,
            tolerance: 1e-2,
            time_budget_ms: 0.0,
            max_failures: 3,
            qp_max_iterations: 100,
            fallback_decel: 4.0,
        }
    }
}

impl Config {
    /// Loads a config file: missing keys take their defaults, unknown keys and bad values are errors.
    pub fn load(path: &std::path::Path) -> Result<Config, InputError> {
        let (cfg, src): (Config, Source) = Source::load(path)?;
        cfg.validate(&src)?;
        Ok(cfg)
    }

    /// Parses config text (for tests and embedded defaults).
    pub fn parse(file: &str, text: &str) -> Result<Config, InputError> {
        let (cfg, src): (Config, Source) = Source::parse(file, text)?;
        cfg.validate(&src)?;
        Ok(cfg)
    }

    /// MAF parameters with the ablation applied.
    pub fn effective_maf(&self) -> MafParams {
        let mut m = self.field.maf.clone();
        if self.field.ablation.no_velocity_width {
            m.k_v = 0.0;
        }
        m
    }

    /// Checks ranges and relations; errors name the field.
    pub fn validate(&self, src: &Source) -> Result<(), InputError> {
        let m = &self.field.maf;
        let positive = [
            ("field.maf.q", m.q),
            ("field.maf.c", m.c),
            ("field.maf.sigma_min", m.sigma_min),
            ("field.maf.sigma_max", m.sigma_max),
            ("field.maf.cutoff_sigmas", m.cutoff_sigmas),
            ("field.vrf.h", self.field.vrf.h),
            ("field.vrf.pedestrian.gamma_v", self.field.vrf.pedestrian.gamma_v),
            ("field.vrf.pedestrian.delta_v", self.field.vrf.pedestrian.delta_v),
            ("field.vrf.bicycle.gamma_v", self.field.vrf.bicycle.gamma_v),
            ("field.vrf.bicycle.delta_v", self.field.vrf.bicycle.delta_v),
            ("field.rpf.sigma_same", self.field.rpf.sigma_same),
            ("field.rpf.sigma_opp", self.field.rpf.sigma_opp),
            ("field.rpf.cutoff_sigmas", self.field.rpf.cutoff_sigmas),
            ("prediction.horizon", self.prediction.horizon),
            ("prediction.dt", self.prediction.dt),
            ("prediction.history", self.prediction.history),
            ("prediction.lane_change_time", self.prediction.lane_change_time),
            ("prediction.merge_time", self.prediction.merge_time),
            ("prediction.max_heading_error", self.prediction.max_heading_error),
            ("prediction.lateral_scale", self.prediction.lateral_scale),
            ("prediction.heading_scale", self.prediction.heading_scale),
            ("prediction.lateral_speed_scale", self.prediction.lateral_speed_scale),
            ("grid.size_x", self.grid.size_x),
            ("grid.size_y", self.grid.size_y),
            ("grid.resolution", self.grid.resolution),
            ("vehicle.max_lat_accel", self.vehicle.max_lat_accel),
        ];
        for (name, v) in positive {
            if v <= 0.0 {
                return Err(src.error(name, format!("expected a positive number, found {v}")));
            }
        }
        let non_negative = [
            ("field.maf.b", m.b),
            ("field.maf.k", m.k),
            ("field.maf.k_v", m.k_v),
            ("field.maf.alpha", m.alpha),
            ("field.maf.beta", m.beta),
            ("field.maf.gamma", m.gamma),
            ("field.vrf.k_pl", self.field.vrf.k_pl),
            ("field.vrf.k_pw", self.field.vrf.k_pw),
            ("field.vrf.lambda_f", self.field.vrf.lambda_f),
            ("field.rpf.lambda_off", self.field.rpf.lambda_off),
            ("field.rpf.lambda_opp", self.field.rpf.lambda_opp),
            ("field.rpf.lambda_same", self.field.rpf.lambda_same),
            ("prediction.brake", self.prediction.brake),
            ("prediction.accelerate", self.prediction.accelerate),
            ("prediction.lateral_margin", self.prediction.lateral_margin),
            ("prediction.lane_change_prior", self.prediction.lane_change_prior),
        ];
        for (name, v) in non_negative {
            if v < 0.0 {
                return Err(src.error(name, format!("expected a number >= 0, found {v}")));
            }
        }
        for (table, name) in [(&m.mass, "field.maf.mass"), (&m.type_factor, "field.maf.type_factor")] {
            for (class, v) in table.values() {
                if v <= 0.0 {
                    return Err(src.error(&format!("{name}.{class}"), format!("expected a positive number, found {v}")));
                }
            }
        }
        if m.sigma_min > m.sigma_max {
            return Err(src.error("field.maf.sigma_min", "expected sigma_min <= sigma_max"));
        }
        if crate::io::commonroad::VehicleType::of(self.commonroad.vehicle_type).is_none() {
            return Err(src.error(
                "commonroad.vehicle_type",
                format!(
                    "expected 1 (Ford Escort), 2 (BMW 320i) or 3 (VW Vanagon), found {}",
                    self.commonroad.vehicle_type
                ),
            ));
        }
        if !["JB1", "SA1", "WX1", "SM1", "SM2", "SM3", "MW1", "TR1", "TR2"]
            .contains(&self.commonroad.cost_function.as_str())
        {
            return Err(src.error(
                "commonroad.cost_function",
                format!(
                    "expected a CommonRoad cost function id (JB1, SA1, WX1, SM1, SM2, SM3, MW1, TR1, TR2), found `{}`",
                    self.commonroad.cost_function
                ),
            ));
        }
        for (name, s) in [("pedestrian", self.field.vrf.pedestrian), ("bicycle", self.field.vrf.bicycle)] {
            if s.gamma_v <= s.delta_v {
                return Err(src.error(
                    &format!("field.vrf.{name}.gamma_v"),
                    format!(
                        "expected gamma_v > delta_v (forward extent wider than sideways), found {} <= {}",
                        s.gamma_v, s.delta_v
                    ),
                ));
            }
        }
        let v = &self.vehicle;
        let pl = &self.plan;
        for (name, x) in [
            ("vehicle.max_speed", v.max_speed),
            ("vehicle.max_accel", v.max_accel),
            ("vehicle.max_steer", v.max_steer),
            ("vehicle.max_steer_rate", v.max_steer_rate),
            ("vehicle.comfort_lat_accel", v.comfort_lat_accel),
            ("plan.dt", pl.dt),
            ("plan.smooth_max_sharpness", pl.smooth_max_sharpness),
            ("plan.trust_accel", pl.trust_accel),
            ("plan.trust_steer_rate", pl.trust_steer_rate),
            ("plan.fallback_decel", pl.fallback_decel),
            ("plan.slack_linear", pl.slack_linear),
            ("plan.slack_quadratic", pl.slack_quadratic),
            ("plan.road_slack_linear", pl.road_slack_linear),
            ("plan.road_slack_quadratic", pl.road_slack_quadratic),
            ("plan.risk_budget", pl.risk_budget),
            ("plan.collision_slack_linear", pl.collision_slack_linear),
            ("plan.collision_slack_quadratic", pl.collision_slack_quadratic),
        ] {
            if x <= 0.0 {
                return Err(src.error(name, format!("expected a positive number, found {x}")));
            }
        }
        for (name, x) in [
            ("vehicle.min_speed", v.min_speed),
            ("plan.w_risk", pl.w_risk),
            ("plan.w_accel", pl.w_accel),
            ("plan.w_steer_rate", pl.w_steer_rate),
            ("plan.w_jerk", pl.w_jerk),
            ("plan.w_steer_rate_change", pl.w_steer_rate_change),
            ("plan.w_lateral", pl.w_lateral),
            ("plan.w_heading", pl.w_heading),
            ("plan.w_speed", pl.w_speed),
            ("plan.w_steer", pl.w_steer),
            ("plan.terminal_factor", pl.terminal_factor),
            ("plan.road_margin", pl.road_margin),
            ("plan.tolerance", pl.tolerance),
            ("plan.time_budget_ms", pl.time_budget_ms),
            ("plan.collision_margin", pl.collision_margin),
            ("plan.collision_min_probability", pl.collision_min_probability),
            ("plan.risk_slack_linear", pl.risk_slack_linear),
            ("plan.risk_slack_quadratic", pl.risk_slack_quadratic),
        ] {
            if x < 0.0 {
                return Err(src.error(name, format!("expected a number >= 0, found {x}")));
            }
        }
        if v.min_accel >= 0.0 {
            return Err(src
                .error("vehicle.min_accel", format!("expected a negative deceleration limit, found {}", v.min_accel)));
        }
        if v.min_speed >= v.max_speed {
            return Err(src.error("vehicle.min_speed", "expected min_speed < max_speed"));
        }
        if pl.steps == 0 {
            return Err(src.error("plan.steps", "expected a horizon of at least 1 step"));
        }
        if pl.footprint_samples_long == 0 || pl.footprint_samples_lat == 0 {
            return Err(src.error("plan.footprint_samples_long", "expected at least one sample along and across"));
        }
        if pl.qp_max_iterations == 0 {
            return Err(src.error("plan.qp_max_iterations", "expected at least 1 interior-point iteration"));
        }
        if pl.max_iterations_warm == 0 {
            return Err(src.error("plan.max_iterations_warm", "expected at least 1 iteration"));
        }
        if pl.max_iterations == 0 {
            return Err(src.error("plan.max_iterations", "expected at least 1 iteration"));
        }
        if self.risk.rays < 8 {
            return Err(src.error("risk.rays", "expected at least 8 rays"));
        }
        for (name, v) in [
            ("risk.velocity_window", self.risk.velocity_window),
            ("risk.kalman_horizon", self.risk.kalman_horizon),
            ("risk.kalman_discount", self.risk.kalman_discount),
        ] {
            if v <= 0.0 {
                return Err(src.error(name, format!("expected a positive number, found {v}")));
            }
        }
        if self.risk.score_margin < 0.0 {
            return Err(src.error("risk.score_margin", "expected a margin >= 0"));
        }
        if self.risk.hold_time < 0.0 {
            return Err(src.error("risk.hold_time", "expected a time >= 0 (0 = no score memory)"));
        }
        if self.risk.max_range <= 0.0 {
            return Err(src.error("risk.max_range", "expected a positive range"));
        }
        let p = &self.prediction;
        if p.modes == 0 {
            return Err(src.error("prediction.modes", "expected at least 1 mode"));
        }
        if p.dt > p.horizon {
            return Err(src.error("prediction.dt", "expected dt <= horizon"));
        }
        if p.profile_probabilities.iter().any(|&x| x < 0.0) || p.profile_probabilities.iter().sum::<f64>() <= 0.0 {
            return Err(
                src.error("prediction.profile_probabilities", "expected three weights >= 0 with a positive sum")
            );
        }
        if self.grid.resolution > self.grid.size_x.min(self.grid.size_y) {
            return Err(src.error("grid.resolution", "expected a cell smaller than the grid"));
        }
        Ok(())
    }
}
