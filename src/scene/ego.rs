//! The ego vehicle: its physical state, dimensions, limits and task.

use serde::{Deserialize, Serialize};

use super::Goal;
use crate::geometry::{heading, Polyline, Vec2};

/// The ego's physical state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EgoState {
    /// Centre of the footprint [m] (the planner converts to its own reference point).
    pub x: f64,
    pub y: f64,
    /// Heading [rad].
    pub yaw: f64,
    /// Speed [m/s].
    pub v: f64,
    /// Front-wheel steering angle [rad].
    pub steer: f64,
}

impl EgoState {
    pub fn pos(&self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }
    pub fn heading(&self) -> Vec2 {
        heading(self.yaw)
    }
}

/// The ego vehicle with its task.
#[derive(Debug, Clone, PartialEq)]
pub struct Ego {
    pub state: EgoState,
    pub length: f64,
    pub width: f64,
    pub wheelbase: f64,
    /// Distance from the footprint centre back to the rear axle, the model's reference point [m]
    /// (half the wheelbase unless the vehicle says otherwise, e.g. CommonRoad's parameter b).
    pub rear_offset: f64,
    /// The vehicle's own steering-angle and steering-rate limits [rad, rad/s]; the planner uses
    /// the smaller of these and the config's.
    pub max_steer: Option<f64>,
    pub max_steer_rate: Option<f64>,
    /// Desired cruise speed [m/s].
    pub desired_speed: f64,
    /// Route as lane indices, in order (empty when the scenario has no map).
    pub route: Vec<usize>,
    /// Reference path along the route (or straight ahead without a map).
    pub reference: Polyline,
    pub goal: Option<Goal>,
    /// Where along `reference` the goal is [m] (see [`crate::routing::goal_station`]).
    pub goal_station: Option<f64>,
}

impl Ego {
    /// The speed to drive at time `t` from station `s` along the reference: for a goal with a
    /// place and a time window, the speed that arrives at the goal in the middle of the window
    /// (at least [`Ego::MIN_GOAL_SPEED`]); otherwise, or once at the goal, the desired speed.
    pub fn speed_target(&self, t: f64, s: f64) -> f64 {
        let (Some(station), Some([t0, t1])) = (self.goal_station, self.goal.as_ref().and_then(|g| g.time)) else {
            return self.desired_speed;
        };
        let remaining = station - s;
        if remaining <= 0.0 {
            return self.desired_speed;
        }
        // Late (or nearly): as fast as the planner allows.
        let left = ((t0 + t1) / 2.0 - t).max(0.5);
        (remaining / left).max(Self::MIN_GOAL_SPEED)
    }

    /// Lowest speed target towards a goal [m/s].
    pub const MIN_GOAL_SPEED: f64 = 0.5;
}
