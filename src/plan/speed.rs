//! The speed the planner aims for: the ego's desired speed, or, on the way to a timed goal, the
//! speed that reaches it in time.

use crate::scene::Ego;

/// Lowest speed target towards a goal [m/s].
pub const MIN_GOAL_SPEED: f64 = 0.5;

/// The speed to drive at time `t` from station `s` along the reference: for a goal with a place
/// and a time window, the speed that arrives at the goal in the middle of the window (at least
/// [`MIN_GOAL_SPEED`]); otherwise, or once at the goal, the desired speed.
pub fn speed_target(ego: &Ego, t: f64, s: f64) -> f64 {
    let (Some(station), Some([t0, t1])) = (ego.goal_station, ego.goal.as_ref().and_then(|g| g.time)) else {
        return ego.desired_speed;
    };
    let remaining = station - s;
    if remaining <= 0.0 {
        return ego.desired_speed;
    }
    // Late (or nearly): as fast as the planner allows.
    let left = ((t0 + t1) / 2.0 - t).max(0.5);
    (remaining / left).max(MIN_GOAL_SPEED)
}
