//! CommonRoad import and solution export: the ego's vehicle type and the cost function id.

use serde::{Deserialize, Serialize};

use super::Check;
use crate::error::InputError;

/// CommonRoad import and solution export.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CommonRoadParams {
    /// The ego's vehicle type, CommonRoad's numbering: 1 Ford Escort, 2 BMW 320i, 3 VW Vanagon.
    /// It sets the ego's size, wheelbase, rear-axle position and steering limits on import, and
    /// the solution's vehicle id (`KS<type>`). Default 2 (CommonRoad's usual choice).
    pub vehicle_type: u8,
    /// Cost function named in the solution's benchmark id. Default JB1.
    pub cost_function: String,
    /// Desired speed where the start lanelet has no speed limit and the ego starts slower [m/s].
    /// Default 10 (our choice: an urban 36 km/h).
    pub default_speed: f64,
    /// Longest replay of a scenario [s]: it ends at the goal, at the end of the goal's time window or
    /// of the recording, and at most after this (longer when a goal window opens later). Default 60
    /// (a run ends at its goal, so this binds only where the goal is missed or far: 30 cut
    /// ZAM_ACC-1_1's 55 s window to a goal 725 m away).
    pub max_duration: f64,
}

impl Default for CommonRoadParams {
    fn default() -> Self {
        CommonRoadParams { vehicle_type: 2, cost_function: "JB1".into(), default_speed: 10.0, max_duration: 60.0 }
    }
}

/// The cost function ids a CommonRoad solution may name.
const COST_FUNCTIONS: [&str; 9] = ["JB1", "SA1", "WX1", "SM1", "SM2", "SM3", "MW1", "TR1", "TR2"];

impl CommonRoadParams {
    pub fn validate(&self, c: &Check) -> Result<(), InputError> {
        if VehicleType::of(self.vehicle_type).is_none() {
            return Err(c.error(
                "vehicle_type",
                format!("expected 1 (Ford Escort), 2 (BMW 320i) or 3 (VW Vanagon), found {}", self.vehicle_type),
            ));
        }
        c.within("default_speed", self.default_speed, 0.5, 60.0, "a speed [m/s]")?;
        c.within("max_duration", self.max_duration, 0.1, 3600.0, "a duration [s]")?;
        if !COST_FUNCTIONS.contains(&self.cost_function.as_str()) {
            return Err(c.error(
                "cost_function",
                format!(
                    "expected a CommonRoad cost function id ({}), found `{}`",
                    COST_FUNCTIONS.join(", "),
                    self.cost_function
                ),
            ));
        }
        Ok(())
    }

    /// The configured vehicle type (validated, so always one of the three).
    pub fn vehicle(&self) -> VehicleType {
        VehicleType::of(self.vehicle_type).unwrap_or(VehicleType::BMW_320I)
    }
}

/// A CommonRoad vehicle type: the parameters of the kinematic single-track model that the
/// CommonRoad solution checker uses for it (vehicle models documentation, parameter sets 1-3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VehicleType {
    pub id: u8,
    pub length: f64,
    pub width: f64,
    /// Centre of gravity to front and rear axle [m]; the KS reference point is the rear axle.
    pub a: f64,
    pub b: f64,
    /// Steering angle and steering rate bounds [rad, rad/s].
    pub max_steer: f64,
    pub max_steer_rate: f64,
    /// Bound on acceleration times speed [m^2/s^3], `a_max v_switch` of the model's longitudinal
    /// parameters: above `v_switch` the KS model's acceleration is at most `a_max v_switch / v`.
    pub max_accel_power: f64,
}

impl VehicleType {
    /// Type 2, CommonRoad's usual choice.
    pub const BMW_320I: VehicleType = VehicleType {
        id: 2,
        length: 4.508,
        width: 1.61,
        a: 1.1561957064,
        b: 1.4227170936,
        max_steer: 1.066,
        max_steer_rate: 0.4,
        max_accel_power: 11.5 * 7.319,
    };

    pub fn of(id: u8) -> Option<VehicleType> {
        let t = |length, width, a, b, max_steer, v_switch: f64| VehicleType {
            id,
            length,
            width,
            a,
            b,
            max_steer,
            max_steer_rate: 0.4,
            max_accel_power: 11.5 * v_switch,
        };
        match id {
            1 => Some(t(4.298, 1.674, 0.88392, 1.50876, 0.91, 4.755)),
            2 => Some(VehicleType::BMW_320I),
            3 => Some(t(4.569, 1.844, 1.1507916024, 1.3211363976, 1.023, 7.824)),
            _ => None,
        }
    }

    pub fn wheelbase(&self) -> f64 {
        self.a + self.b
    }
}
