//! The physical bounds of [`crate::bounds`] applied to a scenario document, TOML or imported
//! from CommonRoad, before anything is built from it: every coordinate, size, speed, angle, time
//! and count, each error naming the field (`agents[2].track[3].x`).

use super::raw::{RawAgent, RawEgo, RawGoal, RawMap, RawScenario, RawState};
use crate::bounds::{self as b, coordinate, count, within};
use crate::error::InputError;
use crate::source::Source;

type Res = Result<(), InputError>;

/// Checks one value; `check` returns the error message.
fn at<T>(src: &Source, path: &str, r: Result<T, String>) -> Result<T, InputError> {
    r.map_err(|m| src.error(path, m))
}

/// `v <= hi`, for values whose lower bound the builder checks with its own message.
fn at_most(v: f64, hi: f64, what: &str) -> Result<f64, String> {
    if v <= hi {
        Ok(v)
    } else {
        Err(format!("expected {what} of at most {}, found {}", b::show(hi), b::show(v)))
    }
}

fn magnitude(v: f64, hi: f64, what: &str) -> Result<f64, String> {
    within(v, -hi, hi, what)
}

/// Points of a polyline or polygon: a bounded count of coordinates within the scene.
fn points(src: &Source, path: &str, pts: &[[f64; 2]], total: &mut usize) -> Res {
    at(src, path, count(pts.len(), b::MAX_POINTS, "points"))?;
    *total += pts.len();
    for (k, p) in pts.iter().enumerate() {
        at(src, &format!("{path}[{k}]"), coordinate(p[0]).and(coordinate(p[1])))?;
    }
    Ok(())
}

/// The map alone (the CommonRoad importer builds it before the rest of the document).
pub(crate) fn check_map(map: &RawMap, src: &Source) -> Res {
    check_map_counting(map, src, &mut 0)
}

fn check_map_counting(map: &RawMap, src: &Source, total: &mut usize) -> Res {
    at(src, "map.lanes", count(map.lanes.len(), b::MAX_ITEMS, "lanes"))?;
    for (i, l) in map.lanes.iter().enumerate() {
        let path = format!("map.lanes[{i}]");
        for (name, line) in
            [("centerline", &l.centerline), ("left_boundary", &l.left_boundary), ("right_boundary", &l.right_boundary)]
        {
            if let Some(pts) = line {
                points(src, &format!("{path}.{name}"), pts, total)?;
            }
        }
        if let Some(w) = l.width {
            at(src, &format!("{path}.width"), at_most(w, b::MAX_LANE_WIDTH, "a lane width [m]"))?;
        }
        if let Some(v) = l.speed_limit {
            at(src, &format!("{path}.speed_limit"), within(v, 0.1, b::MAX_SPEED, "a speed limit [m/s]"))?;
        }
    }
    for (name, list) in [("drivable", &map.drivable), ("crosswalks", &map.crosswalks), ("blocked", &map.blocked)] {
        at(src, &format!("map.{name}"), count(list.len(), b::MAX_ITEMS, "polygons"))?;
        for (i, p) in list.iter().enumerate() {
            points(src, &format!("map.{name}[{i}].points"), &p.points, total)?;
        }
    }
    Ok(())
}

fn state(s: &RawState, path: &str, src: &Source) -> Res {
    let f = |name: &str| format!("{path}.{name}");
    at(src, &f("t"), magnitude(s.t, b::MAX_TIME, "a time [s]"))?;
    at(src, &f("x"), coordinate(s.x))?;
    at(src, &f("y"), coordinate(s.y))?;
    if let Some(y) = s.yaw {
        at(src, &f("yaw"), magnitude(y, b::MAX_ANGLE, "a heading [rad]"))?;
    }
    if let Some(v) = s.v {
        at(src, &f("v"), at_most(v, b::MAX_SPEED, "a speed [m/s]"))?;
    }
    for (name, v) in [("vx", s.vx), ("vy", s.vy)] {
        if let Some(v) = v {
            at(src, &f(name), magnitude(v, b::MAX_SPEED, "a velocity component [m/s]"))?;
        }
    }
    if let Some(a) = s.a {
        at(src, &f("a"), magnitude(a, b::MAX_ACCEL, "an acceleration [m/s^2]"))?;
    }
    Ok(())
}

fn agent(a: &RawAgent, path: &str, src: &Source, total: &mut usize) -> Res {
    for (name, v) in [("length", a.length), ("width", a.width)] {
        if let Some(v) = v.filter(|v| *v > 0.0) {
            at(src, &format!("{path}.{name}"), within(v, b::MIN_SIZE, b::MAX_OBSTACLE_SIZE, "an obstacle size [m]"))?;
        }
    }
    at(src, &format!("{path}.track"), count(a.track.len(), b::MAX_POINTS, "states"))?;
    *total += a.track.len();
    for (k, s) in a.track.iter().enumerate() {
        state(s, &format!("{path}.track[{k}]"), src)?;
        at(src, &format!("{path}.track[{k}].shapes"), count(s.shapes.len(), b::MAX_ITEMS, "shapes"))?;
        for (j, shape) in s.shapes.iter().enumerate() {
            points(src, &format!("{path}.track[{k}].shapes[{j}]"), shape, total)?;
        }
    }
    // The speed the keyframes imply, when none is given: positions far apart at close times.
    for (k, w) in a.track.windows(2).enumerate() {
        let (dx, dy, dt) = (w[1].x - w[0].x, w[1].y - w[0].y, w[1].t - w[0].t);
        if dt > 0.0 && (w[0].v.is_none() || w[1].v.is_none()) && dx.hypot(dy) > b::MAX_SPEED * dt {
            return Err(src.error(
                &format!("{path}.track[{}]", k + 1),
                format!(
                    "expected a motion of at most {} m/s from the previous state, found {} m/s",
                    b::MAX_SPEED,
                    b::show(dx.hypot(dy) / dt)
                ),
            ));
        }
    }
    Ok(())
}

fn window(w: Option<[f64; 2]>, path: &str, src: &Source, hi: f64, what: &str) -> Res {
    if let Some([lo, up]) = w {
        at(src, path, magnitude(lo, hi, what).and(magnitude(up, hi, what)))?;
    }
    Ok(())
}

fn goal(g: &RawGoal, path: &str, src: &Source, total: &mut usize) -> Res {
    let f = |name: &str| format!("{path}.{name}");
    if let Some(x) = g.x {
        at(src, &f("x"), coordinate(x))?;
    }
    if let Some(y) = g.y {
        at(src, &f("y"), coordinate(y))?;
    }
    if let Some(r) = g.radius {
        at(src, &f("radius"), at_most(r, b::MAX_RADIUS, "a radius [m]"))?;
    }
    at(src, &f("polygons"), count(g.polygons.len(), b::MAX_ITEMS, "polygons"))?;
    for (k, p) in g.polygons.iter().enumerate() {
        points(src, &format!("{path}.polygons[{k}]"), p, total)?;
    }
    at(src, &f("lanes"), count(g.lanes.len(), b::MAX_ITEMS, "lanes"))?;
    window(g.time, &f("time"), src, b::MAX_TIME, "a time [s]")?;
    window(g.yaw, &f("yaw"), src, b::MAX_ANGLE, "a heading [rad]")
}

fn ego(e: &RawEgo, path: &str, src: &Source, total: &mut usize) -> Res {
    let f = |name: &str| format!("{path}.{name}");
    at(src, &f("x"), coordinate(e.x))?;
    at(src, &f("y"), coordinate(e.y))?;
    at(src, &f("yaw"), magnitude(e.yaw, b::MAX_ANGLE, "a heading [rad]"))?;
    at(src, &f("v"), at_most(e.v, b::MAX_SPEED, "a speed [m/s]"))?;
    at(src, &f("steer"), magnitude(e.steer, b::MAX_STEER, "a steering angle [rad]"))?;
    for (name, v) in [("length", e.length), ("width", e.width)] {
        if v > 0.0 {
            at(src, &f(name), within(v, b::MIN_EGO_SIZE, b::MAX_SIZE, "an ego size [m]"))?;
        }
    }
    at(src, &f("wheelbase"), at_most(e.wheelbase, b::MAX_SIZE, "a wheelbase [m]"))?;
    if let Some(s) = e.max_steer {
        at(src, &f("max_steer"), at_most(s, b::MAX_STEER, "a steering angle [rad]"))?;
    }
    if let Some(s) = e.max_steer_rate {
        at(src, &f("max_steer_rate"), at_most(s, b::MAX_STEER_RATE, "a steering rate [rad/s]"))?;
    }
    if let Some(s) = e.max_accel_power {
        at(src, &f("max_accel_power"), at_most(s, b::MAX_ACCEL_POWER, "an acceleration times speed [m^2/s^3]"))?;
    }
    at(src, &f("desired_speed"), at_most(e.desired_speed, b::MAX_SPEED, "a speed [m/s]"))?;
    if let Some(s) = e.start {
        at(src, &f("start"), at_most(s, b::MAX_TIME, "a start time [s]"))?;
    }
    if let Some(r) = &e.route {
        at(src, &f("route"), count(r.len(), b::MAX_ITEMS, "lanes"))?;
    }
    if let Some(g) = &e.goal {
        goal(g, &f("goal"), src, total)?;
    }
    at(src, &f("goals"), count(e.goals.len(), b::MAX_ITEMS, "goal states"))?;
    for (k, g) in e.goals.iter().enumerate() {
        goal(g, &format!("{path}.goals[{k}]"), src, total)?;
    }
    Ok(())
}

/// Checks the whole document.
pub(crate) fn check_scenario(raw: &RawScenario, src: &Source) -> Res {
    if raw.dt > 0.0 {
        at(src, "dt", within(raw.dt, b::MIN_DT, b::MAX_DT, "a time step [s]"))?;
    }
    if raw.duration > 0.0 {
        at(src, "duration", at_most(raw.duration, b::MAX_DURATION, "a duration [s]"))?;
        if raw.dt > 0.0 && raw.duration / raw.dt > b::MAX_STEPS {
            return Err(src.error(
                "duration",
                format!("expected at most {} steps of dt, found {:.0}", b::MAX_STEPS, raw.duration / raw.dt),
            ));
        }
    }
    let mut total = 0;
    check_map_counting(&raw.map, src, &mut total)?;
    at(src, "agents", count(raw.agents.len(), b::MAX_ITEMS, "agents"))?;
    for (i, a) in raw.agents.iter().enumerate() {
        agent(a, &format!("agents[{i}]"), src, &mut total)?;
    }
    if let Some(a) = &raw.logged_ego {
        agent(a, "logged_ego", src, &mut total)?;
    }
    ego(&raw.ego, "ego", src, &mut total)?;
    at(src, "others", count(raw.others.len(), b::MAX_ITEMS, "egos"))?;
    for (i, o) in raw.others.iter().enumerate() {
        ego(&o.ego, &format!("others[{i}].ego"), src, &mut total)?;
        if let Some(a) = &o.logged_ego {
            agent(a, &format!("others[{i}].logged_ego"), src, &mut total)?;
        }
    }
    if total > b::MAX_TOTAL_POINTS {
        return Err(src.error("", format!("expected at most {} points in all, found {total}", b::MAX_TOTAL_POINTS)));
    }
    Ok(())
}
