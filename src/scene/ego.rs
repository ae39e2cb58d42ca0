//! The ego vehicle: pose and kinematic state (named by their reference point), body, limits and task.

use serde::Serialize;

use super::Goal;
use crate::geometry::{box_corners, heading, left_normal, Polyline, Vec2};

/// A pose of the ego: its rear axle (the kinematic bicycle's reference point) and heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Pose {
    /// Rear-axle midpoint in the world [m].
    pub rear_axle: Vec2,
    /// Heading [rad], counter-clockwise from +x.
    pub yaw: f64,
}

impl Pose {
    /// The pose whose footprint centre is `centre`.
    pub fn of_centre(centre: Vec2, yaw: f64, body: &Body) -> Pose {
        Pose { rear_axle: centre - heading(yaw) * body.rear_offset, yaw }
    }

    /// Unit vector along the heading.
    pub fn heading(&self) -> Vec2 {
        heading(self.yaw)
    }

    /// A point of the ego frame (x forward from the rear axle, y to the left) in the world.
    pub fn world_from_ego(&self, p_in_ego: Vec2) -> Vec2 {
        let h = self.heading();
        self.rear_axle + h * p_in_ego.x + left_normal(h) * p_in_ego.y
    }

    /// The footprint centre.
    pub fn centre(&self, body: &Body) -> Vec2 {
        self.rear_axle + self.heading() * body.rear_offset
    }

    /// The footprint corners.
    pub fn corners(&self, body: &Body) -> [Vec2; 4] {
        box_corners(self.centre(body), self.yaw, body.length, body.width)
    }
}

/// The ego's kinematic state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VehicleState {
    pub pose: Pose,
    /// Speed [m/s].
    pub v: f64,
    /// Front-wheel steering angle [rad].
    pub steer: f64,
}

/// The ego's dimensions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Body {
    /// Footprint length and width [m].
    pub length: f64,
    pub width: f64,
    pub wheelbase: f64,
    /// Distance from the footprint centre back to the rear axle [m] (half the wheelbase unless
    /// the vehicle says otherwise, e.g. CommonRoad's parameter b).
    pub rear_offset: f64,
}

/// The ego vehicle with its task.
#[derive(Debug, Clone, PartialEq)]
pub struct Ego {
    /// The state at `start_time`.
    pub start: VehicleState,
    /// When its task starts [s] (0 but for egos of multi-problem scenarios that start later).
    pub start_time: f64,
    pub body: Body,
    /// The vehicle's own steering-angle and steering-rate limits [rad, rad/s]; the planner uses
    /// the smaller of these and the config's.
    pub max_steer: Option<f64>,
    pub max_steer_rate: Option<f64>,
    /// The vehicle's own bound on acceleration times speed [m^2/s^3] (its engine's power per
    /// mass; see [`crate::config::VehicleParams::max_accel_power`]); the planner uses the smaller
    /// of this and the config's.
    pub max_accel_power: Option<f64>,
    /// Desired cruise speed [m/s], where no speed limit is set (see `speed_limits`).
    pub desired_speed: f64,
    /// The speed limits along `reference`: (station from which it holds [m], limit [m/s]),
    /// stations increasing; where one holds, the ego drives at it instead of `desired_speed`.
    pub speed_limits: Vec<(f64, f64)>,
    /// Route as lane indices, in order (empty when the scenario has no map).
    pub route: Vec<usize>,
    /// Reference path along the route (or straight ahead without a map).
    pub reference: Polyline,
    pub goal: Option<Goal>,
    /// The goal state the route leads to (index into the goal's states).
    pub goal_target: usize,
    /// Where along `reference` that goal state is [m] (see [`crate::routing::goal_station`]).
    pub goal_station: Option<f64>,
    /// Where along `reference` the ego leaves that goal state's region [m] (see
    /// [`crate::routing::goal_exit`]).
    pub goal_exit: Option<f64>,
}

impl Ego {
    /// The goal state the route leads to.
    pub fn target(&self) -> Option<&super::GoalState> {
        self.goal.as_ref().and_then(|g| g.states.get(self.goal_target))
    }

    /// Whether a goal with a place lies ahead of station `s` of the reference: its region's exit
    /// (else its station) is beyond `s`.
    pub fn goal_ahead(&self, s: f64) -> bool {
        self.goal_exit.or(self.goal_station).is_some_and(|g| s <= g)
    }

    /// The speed limit in force at station `s` of the reference (None: none set there).
    pub fn speed_limit_at(&self, s: f64) -> Option<f64> {
        limit_at(&self.speed_limits, s)
    }

    /// The speed to drive at station `s`: the speed limit in force, else the desired speed.
    pub fn cruise_at(&self, s: f64) -> f64 {
        self.speed_limit_at(s).unwrap_or(self.desired_speed)
    }

    /// The footprint centre at the start.
    pub fn start_centre(&self) -> Vec2 {
        self.start.pose.centre(&self.body)
    }
}

/// The limit in force at station `s` of `limits` ((station from which it holds, limit), stations
/// increasing, as [`Ego::speed_limits`] holds them): None before the first.
pub fn limit_at(limits: &[(f64, f64)], s: f64) -> Option<f64> {
    limits.iter().take_while(|(from, _)| *from <= s).last().map(|&(_, v)| v)
}
