//! The speed the planner aims for: the ego's desired speed (the speed limit, or what the scenario
//! says), faster where no limit is set and that would miss a timed goal, slower only to be inside
//! the goal region when its time window opens, and within the goal's speed window on arrival.

use super::profile::RouteProfile;
use crate::config::VehicleParams;
use crate::routing::{goal_entry, LANE_GOAL_DEPTH};
use crate::scene::Ego;

/// Lowest speed target towards a goal [m/s].
pub const MIN_GOAL_SPEED: f64 = 0.5;
/// Deceleration assumed when slowing into a goal's speed window [m/s^2] (comfortable).
const APPROACH_DECEL: f64 = 1.5;
/// Within this distance of the goal [m] the target is raised into a speed window's lower end.
const APPROACH_DISTANCE: f64 = 20.0;
/// Distance kept before the goal region's exit while waiting for its window to open [m].
pub const EXIT_MARGIN: f64 = 1.5;
/// A goal that cannot be waited in is aimed at this long after its window opens (at most half
/// the window) [s].
const PASS_DELAY: f64 = 0.5;
/// How far inside a goal's speed window the speed is aimed (at most a quarter of its width) [m/s].
const WINDOW_MARGIN: f64 = 0.3;
/// A goal's window end closer than this [s] is not hurried to any more.
const LATE_SLACK: f64 = 0.5;

/// The speed to drive at time `t` from station `s` along the reference: the speed limit in force
/// there, else the desired speed (see [`Ego::cruise_at`]) or, where no limit is set and that
/// arrives too late, the speed that reaches a timed goal by its window's middle; but
/// - before a goal's time window opens, no faster than reaches the goal region's far part (a
///   quarter of it, at least [`EXIT_MARGIN`], before its exit) when the window opens, down to a
///   stop there: the ego is inside the region when the window opens, however long the wait;
///   a goal whose speed window excludes stopping is aimed at through its middle, [`PASS_DELAY`]
///   into the window;
/// - on the approach, at most what decelerates comfortably into the goal's speed window and at
///   least the window's lower end near the goal.
pub fn speed_target(ego: &Ego, t: f64, s: f64) -> f64 {
    let desired = ego.cruise_at(s);
    let (Some(goal), Some(station)) = (ego.target(), ego.goal_station) else { return desired };
    let remaining = station - s;
    let window = aimed_window(goal.speed);
    let mut v = desired;
    if let Some([t0, t1]) = goal.time {
        // Where no speed limit is set the desired speed is a guess (the initial speed, or the
        // importer's default); a goal it reaches only after the window is driven to at the speed
        // that arrives by the window's middle (or, past that, by its end).
        let by = if 0.5 * (t0 + t1) > t + LATE_SLACK { 0.5 * (t0 + t1) } else { t1 };
        if ego.speed_limit_at(s).is_none() && remaining > 0.0 && by > t + LATE_SLACK {
            v = v.max(remaining / (by - t));
        }
        // A goal whose speed window excludes stopping cannot be waited in: its middle is aimed
        // at a little into the window, so that a small region is passed while the window is open.
        let pass_speed = window.map(|[lo, _]| lo).filter(|&lo| lo > MIN_GOAL_SPEED);
        let (aim, t_aim) = if pass_speed.is_some() {
            (station, t0 + (0.5 * (t1 - t0)).min(PASS_DELAY))
        } else {
            let exit = ego.goal_exit.unwrap_or(station).max(station);
            ((exit - ((exit - station) / 4.0).max(EXIT_MARGIN)).max(station), t0)
        };
        let left = t_aim - t;
        if left > 0.0 {
            let to_aim = aim - s;
            v = if to_aim <= 0.0 {
                pass_speed.unwrap_or(0.0)
            } else {
                v.min((to_aim / left).max(MIN_GOAL_SPEED.min(to_aim)))
            };
        }
    }
    if let Some([lo, hi]) = window {
        let reach = remaining.max(0.0);
        v = v.min((hi * hi + 2.0 * APPROACH_DECEL * reach).sqrt());
        if reach < APPROACH_DISTANCE {
            v = v.max(lo);
        }
    }
    v
}

/// A goal's speed window as it is aimed at: [`WINDOW_MARGIN`] inside its edges (at most a
/// quarter of its width; a lower edge at or below zero stays). The plan tracks its target within
/// a few cm/s, and an ego aimed at the window's edge misses it by that much (USA_US101-3_3
/// against reacting traffic arrived at 8.619 m/s in a window ending at 8.601).
fn aimed_window(window: Option<[f64; 2]>) -> Option<[f64; 2]> {
    window.map(|[lo, hi]| {
        let margin = WINDOW_MARGIN.min(0.25 * (hi - lo).max(0.0));
        // A window that includes standing still keeps it: the ego may wait in the region.
        [if lo > 0.0 { lo + margin } else { lo }, hi - margin]
    })
}

/// The plan's acceleration bound at time `t` from station `s` at speed `v`: the vehicle's
/// `max_accel`, or its `goal_max_accel` while a timed goal lies ahead that
/// - accelerating at `max_accel` on a straight road would not bring the footprint's centre to
///   the goal's station (its region's centre) before the window closes: the comfortable bound,
///   not the route's curves, keeps the ego from the goal, and
/// - accelerating at `goal_max_accel` along the route, within its curves' and speed limits'
///   caps (see [`reach`]), would bring it into the region (past its near end, see
///   [`goal_entry`]) before the window closes: a goal out of reach either way is not hurried to;
///
/// either within the vehicle's power over a plan step of `dt` from `v` (see
/// [`VehicleParams::power_limited`]). A goal whose time is short of what comfort allows is
/// still reached where the vehicle can: the speed target (see [`speed_target`]) asks for the
/// speed, this lets the plan take it. Judged against the window's end, not the middle the speed
/// target aims at: a long window is not hurried into (on the corpus the middle raised the bound
/// in C-DEU_MONAEast-2_1280, whose ego then braked beyond comfort behind reacting traffic).
pub fn accel_bound(ego: &Ego, veh: &VehicleParams, profile: &RouteProfile, t: f64, s: f64, v: f64, dt: f64) -> f64 {
    veh.power_limited(goal_accel(ego, veh, profile, t, s, v), v, dt)
}

/// [`accel_bound`] before the vehicle's power limit.
fn goal_accel(ego: &Ego, veh: &VehicleParams, profile: &RouteProfile, t: f64, s: f64, v: f64) -> f64 {
    let (Some(goal), Some(station)) = (ego.target(), ego.goal_station) else { return veh.max_accel };
    let Some([_, t1]) = goal.time else { return veh.max_accel };
    let left = t1 - t;
    if left <= 0.0 || station <= s {
        return veh.max_accel;
    }
    // A lane goal is entered where its lane starts, at most `LANE_GOAL_DEPTH` before its station.
    let entry = if goal.lanes.is_empty() {
        goal_entry(&ego.reference, goal).unwrap_or(station)
    } else {
        station - LANE_GOAL_DEPTH
    };
    let comfortable = s + v.max(0.0) * left + 0.5 * veh.max_accel * left * left;
    if comfortable < station && reach(veh, profile, s, v, left, veh.goal_max_accel) >= entry.min(station) {
        veh.goal_max_accel
    } else {
        veh.max_accel
    }
}

/// The station reached in `time` from station `s` at speed `v`, accelerating at `accel` (within
/// the vehicle's power) and never faster than the route's caps (curves, speed limits) and
/// `max_speed` [m].
pub fn reach(veh: &VehicleParams, profile: &RouteProfile, mut s: f64, mut v: f64, time: f64, accel: f64) -> f64 {
    const DT: f64 = 0.1;
    let steps = (time / DT).ceil() as usize;
    for k in 0..steps {
        let h = DT.min(time - k as f64 * DT);
        let cap = profile.speed_cap(s, false).min(profile.limit_cap_slope(s).0).min(veh.max_speed);
        let v1 = (v + veh.power_limited(accel, v, h) * h).min(cap);
        s += 0.5 * (v + v1) * h;
        v = v1;
    }
    s
}
