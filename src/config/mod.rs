//! Every tunable parameter, in one documented struct of sections. `configs/default.toml` states the
//! same values with units and sources; tests check that file, the doc comments' "Default" values
//! and [`Config::default`] against each other. Partial config files are allowed: missing keys take
//! the defaults, unknown keys are errors. Each section validates itself next to its defaults.

mod check;
pub mod commonroad;
pub mod field;
pub mod grid;
pub mod plan;
pub mod prediction;
pub mod risk;
pub mod vehicle;

use serde::{Deserialize, Serialize};

pub use check::Check;
pub use commonroad::{CommonRoadParams, VehicleType};
pub use field::{Ablation, FieldParams, MafParams, PerClass, RpfParams, SpeedUnit, VrfParams, VrfShape};
pub use grid::GridParams;
pub use plan::{CorridorPoints, FootprintAggregation, PlanParams};
pub use prediction::{PredictionParams, PredictorKind};
pub use risk::{Attenuation, McValue, RelativeMotion, RiskParams, ScoreVariant, Tracker, VisibilityShape};
pub use vehicle::VehicleParams;

use crate::error::InputError;
use crate::source::Source;

/// The shipped default config, with comments (what `planner config` prints).
pub const DEFAULT_TOML: &str = include_str!("../../configs/default.toml");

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

    /// Checks every section; errors name the field.
    pub fn validate(&self, src: &Source) -> Result<(), InputError> {
        let c = Check::new(src, "");
        self.field.validate(&c)?;
        self.prediction.validate(&c.section("prediction"))?;
        self.grid.validate(&c.section("grid"))?;
        self.vehicle.validate(&c.section("vehicle"))?;
        self.plan.validate(&c.section("plan"))?;
        self.risk.validate(&c.section("risk"))?;
        self.commonroad.validate(&c.section("commonroad"))
    }
}
