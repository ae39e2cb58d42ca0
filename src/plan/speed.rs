//! The speed the planner aims for: the ego's desired speed (the speed limit, or what the scenario
//! says), slower only to be inside the goal region when its time window opens, and within the
//! goal's speed window on arrival.

use crate::scene::Ego;

/// Lowest speed target towards a goal [m/s].
pub const MIN_GOAL_SPEED: f64 = 0.5;
/// Deceleration assumed when slowing into a goal's speed window [m/s^2] (comfortable).
const APPROACH_DECEL: f64 = 1.5;
/// Within this distance of the goal [m] the target is raised into a speed window's lower end.
const APPROACH_DISTANCE: f64 = 20.0;
/// Distance kept before the goal region's exit while waiting for its window to open [m].
pub const EXIT_MARGIN: f64 = 1.5;

/// The speed to drive at time `t` from station `s` along the reference: the desired speed, but
/// - before a goal's time window opens, no faster than reaches the goal region's far part (a
///   quarter of it, at least [`EXIT_MARGIN`], before its exit) when the window opens, down to a
///   stop there: the ego is inside the region when the window opens, however long the wait;
/// - on the approach, at most what decelerates comfortably into the goal's speed window and at
///   least the window's lower end near the goal.
pub fn speed_target(ego: &Ego, t: f64, s: f64) -> f64 {
    let desired = ego.desired_speed;
    let (Some(goal), Some(station)) = (ego.target(), ego.goal_station) else { return desired };
    let remaining = station - s;
    let mut v = desired;
    if let Some([t0, _]) = goal.time {
        let left = t0 - t;
        let exit = ego.goal_exit.unwrap_or(station).max(station);
        let aim = exit - ((exit - station) / 4.0).max(EXIT_MARGIN);
        let aim = aim.max(station);
        if left > 0.0 {
            let to_aim = aim - s;
            v = if to_aim <= 0.0 { 0.0 } else { v.min((to_aim / left).max(MIN_GOAL_SPEED.min(to_aim))) };
        }
    }
    if let Some([lo, hi]) = goal.speed {
        let reach = remaining.max(0.0);
        v = v.min((hi * hi + 2.0 * APPROACH_DECEL * reach).sqrt());
        if reach < APPROACH_DISTANCE {
            v = v.max(lo);
        }
    }
    v
}
