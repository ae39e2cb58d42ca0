//! Validation of a scenario document into a [`Scenario`]: agents and their tracks, the goal, the
//! ego with its route (given, or routed to the goal on the lane graph).

use std::collections::BTreeMap;

use super::map::build_map;
use super::raw::{points, positive, RawAgent, RawEgo, RawGoal, RawScenario};
use crate::error::InputError;
use crate::geometry::{heading, v2, Polygon, Polyline, Vec2};
use crate::routing::{
    extended, goal_exit, goal_lanes, goal_station, route_reference, route_to_goal, run_reach, speed_limit_stations,
    straightest, ROUTE_BEYOND_GOAL,
};
use crate::scene::{
    default_size, Agent, AgentState, Body, Ego, Goal, GoalShape, GoalState, Lane, Map, OtherEgo, Pose, Scenario, Track,
    VehicleState,
};
use crate::source::Source;

pub(crate) fn build(raw: RawScenario, src: &Source) -> Result<Scenario, InputError> {
    super::limits::check_scenario(&raw, src)?;
    positive(src, "dt", raw.dt)?;
    positive(src, "duration", raw.duration)?;
    if raw.duration < raw.dt {
        return Err(src.error("duration", "expected a duration of at least one time step dt"));
    }
    let map = build_map(&raw.map, src)?;
    let mut agents = Vec::with_capacity(raw.agents.len());
    let mut seen = BTreeMap::new();
    for (i, a) in raw.agents.iter().enumerate() {
        let path = format!("agents[{i}]");
        if let Some(j) = seen.insert(a.id.clone(), i) {
            return Err(src.error(&format!("{path}.id"), format!("duplicate agent id `{}` (also agents[{j}])", a.id)));
        }
        agents.push(build_agent(a, &path, src)?);
    }
    let ego = build_ego(&raw.ego, "ego", &map, raw.duration, src)?;
    let logged_ego = raw.logged_ego.as_ref().map(|a| build_agent(a, "logged_ego", src)).transpose()?;
    let mut others = Vec::with_capacity(raw.others.len());
    for (i, o) in raw.others.iter().enumerate() {
        let path = format!("others[{i}]");
        others.push(OtherEgo {
            ego: build_ego(&o.ego, &format!("{path}.ego"), &map, raw.duration, src)?,
            planning_problem_id: o.planning_problem_id,
            logged_ego: o
                .logged_ego
                .as_ref()
                .map(|a| build_agent(a, &format!("{path}.logged_ego"), src))
                .transpose()?,
        });
    }
    Ok(Scenario {
        name: raw.name,
        description: raw.description,
        dt: raw.dt,
        duration: raw.duration,
        map,
        agents,
        ego,
        logged_ego,
        others,
        commonroad: raw.commonroad,
    })
}

fn build_agent(a: &RawAgent, path: &str, src: &Source) -> Result<Agent, InputError> {
    let (dl, dw) = default_size(a.class);
    let length = positive(src, &format!("{path}.length"), a.length.unwrap_or(dl))?;
    let width = positive(src, &format!("{path}.width"), a.width.unwrap_or(dw))?;
    if a.track.is_empty() {
        return Err(src.error(&format!("{path}.track"), "expected at least one state"));
    }
    for (k, w) in a.track.windows(2).enumerate() {
        if w[1].t <= w[0].t {
            return Err(src.error(
                &format!("{path}.track[{}].t", k + 1),
                format!("expected increasing timestamps, found {} after {}", w[1].t, w[0].t),
            ));
        }
    }
    let n = a.track.len();
    let pos: Vec<Vec2> = a.track.iter().map(|s| v2(s.x, s.y)).collect();
    // Finite-difference velocity at each keyframe (one-sided at the ends).
    let fd_vel = |k: usize| -> Vec2 {
        if n == 1 {
            return Vec2::zeros();
        }
        let (i, j) = (k.saturating_sub(1), (k + 1).min(n - 1));
        (pos[j] - pos[i]) / (a.track[j].t - a.track[i].t)
    };
    let mut states = Vec::with_capacity(n);
    for (k, s) in a.track.iter().enumerate() {
        let sp = format!("{path}.track[{k}]");
        let fd = fd_vel(k);
        let vel_given = match (s.vx, s.vy) {
            (Some(vx), Some(vy)) => Some(v2(vx, vy)),
            (None, None) => None,
            _ => return Err(src.error(&sp, "expected both vx and vy, or neither")),
        };
        let motion = vel_given.unwrap_or(fd);
        let yaw = match s.yaw {
            Some(y) => y,
            None if motion.norm() > 1e-6 => motion.y.atan2(motion.x),
            None => {
                return Err(src.error(
                    &format!("{sp}.yaw"),
                    "expected a yaw: the agent does not move here, so none can be derived",
                ))
            }
        };
        let v = match s.v {
            Some(v) => v,
            None => motion.dot(&heading(yaw)).max(0.0),
        };
        if v < 0.0 {
            return Err(src.error(&format!("{sp}.v"), format!("expected a speed >= 0, found {v}")));
        }
        let vel = vel_given.unwrap_or(heading(yaw) * v);
        states.push(AgentState { t: s.t, pos: pos[k], yaw, v, vel, acc: s.a.unwrap_or(f64::NAN) });
    }
    // Derive missing accelerations from the speeds.
    for k in 0..n {
        if states[k].acc.is_nan() {
            states[k].acc = if n == 1 {
                0.0
            } else {
                let (i, j) = (k.saturating_sub(1), (k + 1).min(n - 1));
                (states[j].v - states[i].v) / (states[j].t - states[i].t)
            };
        }
    }
    let mut sizes = Vec::new();
    if a.track.iter().any(|s| s.length.is_some() || s.width.is_some()) {
        for (k, s) in a.track.iter().enumerate() {
            let sp = format!("{path}.track[{k}]");
            sizes.push([
                positive(src, &format!("{sp}.length"), s.length.unwrap_or(length))?,
                positive(src, &format!("{sp}.width"), s.width.unwrap_or(width))?,
            ]);
        }
    }
    let mut shapes = Vec::new();
    if a.track.iter().any(|s| !s.shapes.is_empty()) {
        for (k, s) in a.track.iter().enumerate() {
            let mut polygons = Vec::with_capacity(s.shapes.len());
            for (j, poly) in s.shapes.iter().enumerate() {
                if poly.len() < 3 {
                    let field = format!("{path}.track[{k}].shapes[{j}]");
                    return Err(
                        src.error(&field, format!("expected a polygon of 3 points or more, found {}", poly.len()))
                    );
                }
                polygons.push(poly.iter().map(|p| v2(p[0], p[1])).collect());
            }
            shapes.push(polygons);
        }
    }
    Ok(Agent { id: a.id.clone(), class: a.class, length, width, track: Track { states }, sizes, shapes })
}

fn window(src: &Source, path: &str, w: Option<[f64; 2]>) -> Result<Option<[f64; 2]>, InputError> {
    match w {
        Some([a, b]) if a > b => Err(src.error(path, format!("expected [min, max] with min <= max, found [{a}, {b}]"))),
        _ => Ok(w),
    }
}

/// One goal state of `g` (`path` names it in errors).
pub(crate) fn build_goal_state(g: &RawGoal, path: &str, map: &Map, src: &Source) -> Result<GoalState, InputError> {
    let mut shapes = Vec::new();
    match (g.x, g.y, g.radius) {
        (Some(x), Some(y), Some(r)) => {
            shapes.push(GoalShape::Circle { center: v2(x, y), radius: positive(src, &format!("{path}.radius"), r)? })
        }
        (None, None, None) => {}
        _ => return Err(src.error(path, "expected x, y and radius together for a circular goal")),
    }
    for (k, pts) in g.polygons.iter().enumerate() {
        let poly = Polygon::new(points(pts));
        if pts.len() < 3 || poly.area() < 1e-9 {
            return Err(src
                .error(&format!("{path}.polygons[{k}]"), "expected a polygon of at least 3 points enclosing an area"));
        }
        shapes.push(GoalShape::Polygon(poly));
    }
    let mut lanes = Vec::new();
    for (k, id) in g.lanes.iter().enumerate() {
        let i = map
            .lane_index(id)
            .ok_or_else(|| src.error(&format!("{path}.lanes[{k}]"), format!("unknown lane id `{id}`")))?;
        lanes.push(i);
        shapes.push(GoalShape::Polygon(map.lanes[i].polygon.clone()));
    }
    if shapes.is_empty() && g.time.is_none() && g.speed.is_none() && g.yaw.is_none() {
        return Err(src.error(path, "expected a place (x/y/radius, polygons or lanes) or a time, speed or yaw window"));
    }
    Ok(GoalState {
        shapes,
        lanes,
        time: window(src, &format!("{path}.time"), g.time)?,
        speed: window(src, &format!("{path}.speed"), g.speed)?,
        yaw: window(src, &format!("{path}.yaw"), g.yaw)?,
    })
}

/// The goal of an ego document: `goal`, or the alternatives in `goals`.
pub(crate) fn build_goal(e: &RawEgo, path: &str, map: &Map, src: &Source) -> Result<Option<Goal>, InputError> {
    match (&e.goal, e.goals.as_slice()) {
        (Some(_), [_, ..]) => Err(src.error(&format!("{path}.goals"), "expected either goal or goals, not both")),
        (Some(g), []) => Ok(Some(Goal { states: vec![build_goal_state(g, &format!("{path}.goal"), map, src)?] })),
        (None, []) => Ok(None),
        (None, gs) => Ok(Some(Goal {
            states: gs
                .iter()
                .enumerate()
                .map(|(k, g)| build_goal_state(g, &format!("{path}.goals[{k}]"), map, src))
                .collect::<Result<_, _>>()?,
        })),
    }
}

/// The goal state a route leads to: the first whose goal lanes the route reaches (else the first).
pub(crate) fn goal_target(map: &Map, route: &[usize], goal: &Goal) -> usize {
    goal.states.iter().position(|g| goal_lanes(map, g).iter().any(|l| route.contains(l))).unwrap_or(0)
}

/// The ego's reference path is profiled every metre: it has a bounded length.
fn route_length(src: &Source, path: &str, reference: &Polyline) -> Result<(), InputError> {
    let (len, max) = (reference.length(), crate::bounds::MAX_ROUTE_LENGTH);
    if len > max {
        return Err(src.error(path, format!("expected a route of at most {} km, found {:.0} km", max / 1e3, len / 1e3)));
    }
    Ok(())
}

fn build_ego(e: &RawEgo, path: &str, map: &Map, duration: f64, src: &Source) -> Result<Ego, InputError> {
    let f = |name: &str| format!("{path}.{name}");
    for (name, v) in [("length", e.length), ("width", e.width), ("wheelbase", e.wheelbase)] {
        positive(src, &f(name), v)?;
    }
    if e.wheelbase > e.length {
        return Err(src.error(&f("wheelbase"), "expected a wheelbase no longer than the vehicle"));
    }
    if e.v < 0.0 {
        return Err(src.error(&f("v"), format!("expected a speed >= 0, found {}", e.v)));
    }
    positive(src, &f("desired_speed"), e.desired_speed)?;
    let start_time = e.start.unwrap_or(0.0);
    if start_time < 0.0 {
        return Err(src.error(&f("start"), format!("expected a start time >= 0, found {start_time}")));
    }
    let rear_offset = match e.rear_axle_offset {
        Some(b) if !(0.0..=e.length / 2.0).contains(&b) => {
            return Err(src.error(
                &f("rear_axle_offset"),
                format!("expected a distance from the centre to the rear axle in [0, length/2], found {b}"),
            ))
        }
        Some(b) => b,
        None => e.wheelbase / 2.0,
    };
    let max_steer = e.max_steer.map(|v| positive(src, &f("max_steer"), v)).transpose()?;
    let max_steer_rate = e.max_steer_rate.map(|v| positive(src, &f("max_steer_rate"), v)).transpose()?;
    let max_accel_power = e.max_accel_power.map(|v| positive(src, &f("max_accel_power"), v)).transpose()?;
    let body = Body { length: e.length, width: e.width, wheelbase: e.wheelbase, rear_offset };
    // The file gives the footprint centre; the scene keeps the rear axle, the model's reference point.
    let pos = v2(e.x, e.y);
    let start = VehicleState { pose: Pose::of_centre(pos, e.yaw, &body), v: e.v, steer: e.steer };
    let goal = build_goal(e, path, map, src)?;
    let ego = |route: Vec<usize>, reference: Polyline, goal_target: usize, goal_station: Option<f64>| Ego {
        start,
        start_time,
        body,
        max_steer,
        max_steer_rate,
        max_accel_power,
        desired_speed: e.desired_speed,
        speed_limits: speed_limit_stations(map, &route, &reference),
        route,
        goal: goal.clone(),
        goal_target,
        goal_station,
        goal_exit: goal.as_ref().and_then(|g| g.states.get(goal_target)).and_then(|g| goal_exit(&reference, g)),
        reference,
    };
    if map.lanes.is_empty() {
        if e.route.as_ref().is_some_and(|r| !r.is_empty()) {
            return Err(src.error(&f("route"), "a route needs map lanes"));
        }
        let target = goal.as_ref().and_then(|g| g.states.iter().find(|s| !s.shapes.is_empty()));
        let end = target.map(|g| g.center()).unwrap_or(pos + heading(e.yaw) * 500.0);
        let reference =
            Polyline::new([pos, end]).ok_or_else(|| src.error(&f("goal"), "the goal is at the ego's position"))?;
        route_length(src, &f("goal"), &reference)?;
        return Ok(ego(vec![], reference, 0, None));
    }
    let route = if let Some(ids) = &e.route {
        if ids.is_empty() {
            return Err(src.error(&f("route"), "expected at least one lane id"));
        }
        let mut route = Vec::new();
        for (k, id) in ids.iter().enumerate() {
            let i = map
                .lane_index(id)
                .ok_or_else(|| src.error(&format!("{path}.route[{k}]"), format!("unknown lane id `{id}`")))?;
            if let Some(&prev) = route.last() {
                let l: &Lane = &map.lanes[prev];
                let linked = l.successors.contains(&i)
                    || [l.left, l.right].iter().flatten().any(|n| n.lane == i && n.same_direction);
                if !linked {
                    return Err(src.error(
                        &format!("{path}.route[{k}]"),
                        format!("lane `{id}` is neither a successor nor a same-direction neighbour of `{}`", l.id),
                    ));
                }
            }
            route.push(i);
        }
        route
    } else {
        let start = map
            .match_lane(pos, e.yaw)
            .ok_or_else(|| src.error(path, "the ego is on no lane aligned with its heading; give ego.route"))?;
        let reach = run_reach(map, e.v.max(e.desired_speed), duration);
        match &goal {
            Some(g) if g.states.iter().any(|s| !s.shapes.is_empty()) => {
                let route = route_to_goal(map, start, g).ok_or_else(|| {
                    src.error(&f("goal"), "the goal is not reachable from the ego's lane along the lane graph")
                })?;
                extended(map, route, ROUTE_BEYOND_GOAL.max(reach))
            }
            _ => straightest(map, start, reach.max(300.0)),
        }
    };
    let reference = route_reference(map, &route, pos, e.v.max(e.desired_speed));
    route_length(src, &f("route"), &reference)?;
    let target = goal.as_ref().map_or(0, |g| goal_target(map, &route, g));
    let station = goal.as_ref().and_then(|g| goal_station(map, &route, &reference, &g.states[target]));
    Ok(ego(route, reference, target, station))
}
