//! Limits of the ego vehicle (its size and wheelbase come from the scenario).

use serde::{Deserialize, Serialize};

use super::Check;
use crate::error::InputError;

/// Limits of the ego vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Lowest speed [m/s]. Default 0 (no reversing).
    pub min_speed: f64,
    /// Highest speed [m/s]. Default 45 (a car's, 162 km/h: speed limits and the scenario's desired
    /// speed bound the planned speed below it; at 20 the highway files of the CommonRoad corpus,
    /// which start at up to 42 m/s, braked out of their goals' speed windows: on the 126 corpus
    /// files 20 -> 45 gave files with every goal reached 86 -> 90, the checker's acceptance 109
    /// unchanged).
    pub max_speed: f64,
    /// Lowest acceleration [m/s^2]. Default -6 (hard braking).
    pub min_accel: f64,
    /// Highest acceleration [m/s^2]. Default 2.5.
    pub max_accel: f64,
    /// Highest acceleration while a timed goal is out of reach at `max_accel` [m/s^2]: in a
    /// cycle where accelerating at `max_accel` until the goal window's end would still leave the
    /// goal's centre ahead, and accelerating at this along the route would reach the goal region
    /// in time, the plan may accelerate up to this (see [`crate::plan::speed::accel_bound`]).
    /// Default 6.0 (as hard as the hardest braking; a strong car's full throttle; on the corpus
    /// DEU_A9-1_1 reaches its goal with it); equal to `max_accel` turns it off.
    pub goal_max_accel: f64,
    /// Bound on acceleration times speed [m^2/s^3]: the acceleration held over a step is at most
    /// this over the speed at the step's end (an engine's power per mass; see
    /// [`VehicleParams::power_limited`]). Default 84.1685 (CommonRoad's BMW 320i, `a_max v_switch`
    /// = 11.5 x 7.319: above 7.3 m/s its KS model accelerates at most at 84.17 / v, 2.5 m/s^2 at
    /// 34 m/s; an imported ego takes its vehicle type's).
    pub max_accel_power: f64,
    /// Steering-angle bound [rad]. Default 0.6.
    pub max_steer: f64,
    /// Steering-rate bound [rad/s]. Default 0.6.
    pub max_steer_rate: f64,
    /// Lateral acceleration used to cap the desired speed on curves [m/s^2]. Default 2.5.
    pub comfort_lat_accel: f64,
    /// Lateral-acceleration limit of the plan, `v^2 tan(steer) / L` (soft, as the steering
    /// bound) [m/s^2]. Default 4.0 (below nuPlan's comfort bound 4.89 and well inside tyre limits).
    pub max_lat_accel: f64,
    /// Deceleration with which the desired speed falls towards a curve's cap ahead [m/s^2].
    /// Default 1.5 (a gentle, early slow-down, as a driver brakes before a bend).
    pub curve_decel: f64,
    /// Deceleration with which a desired speed or a speed limit below the start speed is
    /// approached [m/s^2]. Default 3.0 (firm but inside nuPlan's comfort bound of 4.05; harder
    /// braking is left to the risk and the keep-out rows, which ask for it only near an agent).
    pub comfort_decel: f64,
    /// Friction circle of the applied inputs: `sqrt(a^2 + (v^2 tan(steer) / L)^2)` at most this
    /// [m/s^2]; the steering rate (then the acceleration) is limited to keep it. Default 10.0
    /// (inside CommonRoad's 11.5 for its vehicle types, whose KS check tests the same circle).
    pub max_total_accel: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            min_speed: 0.0,
            max_speed: 45.0,
            min_accel: -6.0,
            max_accel: 2.5,
            goal_max_accel: 6.0,
            max_accel_power: 84.1685,
            max_steer: 0.6,
            max_steer_rate: 0.6,
            comfort_lat_accel: 2.5,
            max_lat_accel: 4.0,
            curve_decel: 1.5,
            comfort_decel: 3.0,
            max_total_accel: 10.0,
        }
    }
}

impl VehicleParams {
    /// The highest acceleration up to `accel` that, held for `dt` from speed `v`, keeps the
    /// acceleration times the speed at the step's end within `max_accel_power`.
    pub fn power_limited(&self, accel: f64, v: f64, dt: f64) -> f64 {
        let v = v.max(0.0);
        // a (v + a dt) = P, the positive root.
        let a = 2.0 * self.max_accel_power / (v + (v * v + 4.0 * dt * self.max_accel_power).sqrt());
        accel.min(a)
    }

    pub fn validate(&self, c: &Check) -> Result<(), InputError> {
        c.within("min_speed", self.min_speed, 0.0, 100.0, "a speed [m/s] (no reversing)")?;
        c.within("max_speed", self.max_speed, 0.1, 100.0, "a speed [m/s]")?;
        c.require(self.min_speed < self.max_speed, "min_speed", "expected min_speed < max_speed")?;
        if self.min_accel >= 0.0 {
            return Err(
                c.error("min_accel", format!("expected a negative deceleration limit, found {}", self.min_accel))
            );
        }
        c.within("min_accel", self.min_accel, -30.0, 0.0, "a deceleration limit [m/s^2]")?;
        c.within("max_accel", self.max_accel, 0.01, 30.0, "an acceleration limit [m/s^2]")?;
        c.within("goal_max_accel", self.goal_max_accel, 0.01, 30.0, "an acceleration limit [m/s^2]")?;
        c.require(
            self.goal_max_accel >= self.max_accel,
            "goal_max_accel",
            "expected goal_max_accel >= max_accel (equal: off)",
        )?;
        c.within("max_accel_power", self.max_accel_power, 0.1, 1000.0, "an acceleration times speed [m^2/s^3]")?;
        c.within("max_steer", self.max_steer, 1e-3, 1.5, "a steering angle [rad]")?;
        c.within("max_steer_rate", self.max_steer_rate, 1e-3, 10.0, "a steering rate [rad/s]")?;
        c.within("comfort_lat_accel", self.comfort_lat_accel, 0.01, 30.0, "a lateral acceleration [m/s^2]")?;
        c.within("max_lat_accel", self.max_lat_accel, 0.01, 30.0, "a lateral acceleration [m/s^2]")?;
        c.within("curve_decel", self.curve_decel, 0.01, 30.0, "a deceleration [m/s^2]")?;
        c.within("comfort_decel", self.comfort_decel, 0.01, 30.0, "a deceleration [m/s^2]")?;
        c.within("max_total_accel", self.max_total_accel, 0.1, 50.0, "an acceleration [m/s^2]")
    }
}

#[cfg(test)]
mod tests {
    use super::VehicleParams;

    #[test]
    fn the_power_limit_bounds_the_acceleration_times_the_speed_at_the_steps_end() {
        let v = VehicleParams::default();
        // Below the power: unchanged (2.5 x 5.25 < 84.17); braking is never limited.
        assert_eq!(v.power_limited(2.5, 5.0, 0.1), 2.5);
        assert_eq!(v.power_limited(-3.0, 40.0, 0.1), -3.0);
        // At 20 m/s, 6 m/s^2 would need 6 x 20.6 = 124 m^2/s^3: the root of a (20 + 0.1 a) = P.
        let a = v.power_limited(6.0, 20.0, 0.1);
        assert!(a < 6.0 && (a * (20.0 + 0.1 * a) - v.max_accel_power).abs() < 1e-9, "{a}");
        // Over a vanishing step the bound is P / v.
        assert!((v.power_limited(10.0, 30.0, 1e-9) - v.max_accel_power / 30.0).abs() < 1e-6);
    }
}
