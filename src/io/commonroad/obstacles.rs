//! Obstacles: every kind and type a file holds becomes an agent (a traffic participant with a
//! timed track, static ones a single state) or a non-drivable area (buildings, pillars, medians,
//! construction zones, road boundaries); nothing is dropped without a note. Tracks come from a
//! trajectory, from an occupancy set (a shape per time step, as an oriented box covering it), or,
//! for a dynamic obstacle with neither, from its initial state held for one step. Shapes may be
//! rectangles, circles, polygons or groups of them, offset and turned within the obstacle frame.

use roxmltree::Node;

use super::xml::{Res, Xml};
use crate::geometry::{heading, left_normal, v2, wrap_angle, Vec2};
use crate::io::raw::{RawAgent, RawState};
use crate::scene::AgentClass;

/// What the document's obstacles became.
#[derive(Debug, Default)]
pub(super) struct Obstacles {
    pub agents: Vec<RawAgent>,
    /// Non-drivable areas (world polygons).
    pub areas: Vec<Vec<[f64; 2]>>,
    /// The last time step any dynamic obstacle is given at.
    pub last_step: Option<i64>,
}

/// An obstacle's role.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    Static,
    Dynamic,
}

/// A shape in the obstacle frame (or the world, for occupancies).
#[derive(Debug, Clone)]
enum Shape {
    /// Length, width, centre, orientation.
    Rectangle(f64, f64, [f64; 2], f64),
    /// Radius, centre.
    Circle(f64, [f64; 2]),
    Polygon(Vec<[f64; 2]>),
}

impl Shape {
    /// The outline, a circle's as the 16-gon around it (its vertices on the circle would cut
    /// slivers off it).
    fn covering_outline(&self) -> Vec<Vec2> {
        match self {
            Shape::Circle(r, c) => {
                let r = r / (std::f64::consts::PI / 16.0).cos();
                Shape::Circle(r, *c).outline()
            }
            _ => self.outline(),
        }
    }

    /// Outline points in the frame of the shape.
    fn outline(&self) -> Vec<Vec2> {
        match self {
            Shape::Rectangle(l, w, c, rot) => crate::geometry::box_corners(v2(c[0], c[1]), *rot, *l, *w).to_vec(),
            Shape::Circle(r, c) => (0..16)
                .map(|k| {
                    let a = k as f64 * std::f64::consts::TAU / 16.0;
                    v2(c[0] + r * a.cos(), c[1] + r * a.sin())
                })
                .collect(),
            Shape::Polygon(pts) => pts.iter().map(|p| v2(p[0], p[1])).collect(),
        }
    }
}

/// Area types: obstacles that are part of the scenery, not traffic.
const AREA_TYPES: [&str; 9] = [
    "building",
    "pillar",
    "medianStrip",
    "median_strip",
    "constructionZone",
    "construction_zone",
    "roadBoundary",
    "road_boundary",
    "barrier",
];

/// The agent class of an obstacle type (None: an area type).
fn class_of(name: &str, id: &str, notes: &mut Vec<String>) -> Option<AgentClass> {
    Some(match name {
        "car" | "taxi" | "priorityVehicle" | "parkedVehicle" => AgentClass::Car,
        "truck" => AgentClass::Truck,
        "bus" | "train" => AgentClass::Bus,
        "motorcycle" => AgentClass::Motorcycle,
        "bicycle" => AgentClass::Bicycle,
        "pedestrian" => AgentClass::Pedestrian,
        "unknown" => {
            notes.push(format!("obstacle {id} of type unknown is kept as an obstacle of class car"));
            AgentClass::Car
        }
        n if AREA_TYPES.contains(&n) => return None,
        other => {
            notes
                .push(format!("obstacle {id} has type `{other}`, which CommonRoad does not define: kept as class car"));
            AgentClass::Car
        }
    })
}

/// Reads every obstacle; times are `(k - k_ref) dt`.
pub(super) fn obstacles(x: &Xml, root: Node, k_ref: i64, dt: f64, notes: &mut Vec<String>) -> Res<Obstacles> {
    let mut out = Obstacles::default();
    // Tracks cut before a gap they cannot bridge: how many, and the first (obstacle, from step,
    // to step, speed), which the note names.
    let (mut cuts, mut first_cut) = (0, None);
    for o in root.children().filter(|c| c.is_element()) {
        let tag = o.tag_name().name();
        let role = match tag {
            "obstacle" => {
                let role = x.req(o, "role")?;
                match role.text().unwrap_or("").trim() {
                    "static" => Role::Static,
                    "dynamic" => Role::Dynamic,
                    r => return Err(x.err(role, format!("expected role static or dynamic, found `{r}`"))),
                }
            }
            "dynamicObstacle" => Role::Dynamic,
            "staticObstacle" | "environmentObstacle" => Role::Static,
            "phantomObstacle" => {
                notes.push(format!(
                    "<phantomObstacle id=\"{}\"> is a virtual obstacle: ignored",
                    o.attribute("id").unwrap_or("?")
                ));
                continue;
            }
            _ => continue,
        };
        let id = x.attr_id(o)?;
        let type_name = x.child(o, "type").and_then(|t| t.text()).unwrap_or("unknown").trim().to_string();
        let class = if tag == "environmentObstacle" { None } else { class_of(&type_name, &id, notes) };
        let shapes = shapes(x, x.req(o, "shape")?)?;
        if class.is_none() && role == Role::Static {
            let (pos, yaw) = match x.child(o, "initialState") {
                Some(s) => (position(x, s)?, x.value(s, "orientation")?.unwrap_or(0.0)),
                None => ([0.0, 0.0], 0.0),
            };
            for s in &shapes {
                let pts = world(&s.outline(), pos, yaw);
                out.areas.push(pts.iter().map(|p| [p.x, p.y]).collect());
            }
        } else {
            let class = class.unwrap_or(AgentClass::Car);
            // An occupancy set's states are already boxes covering each occupancy; the agent's
            // box covers them all.
            let occupancy = match x.child(o, "occupancySet") {
                Some(occ) => occupancies(x, occ, k_ref, dt)?,
                None => Vec::new(),
            };
            let (length, width, offset, rot) = match covering(&occupancy) {
                Some((l, w)) => (l, w, [0.0, 0.0], 0.0),
                None => local_box(&shapes),
            };
            let mut track = Vec::new();
            let init = x.child(o, "initialState");
            let mut last = None;
            if let Some(s) = init {
                let mut first = state(x, s, k_ref, dt)?;
                if x.child(o, "occupancySet").is_some() {
                    let (l, w, ..) = local_box(&shapes);
                    (first.length, first.width) = (Some(l), Some(w));
                }
                track.push((x.time_step(s)?, first));
            } else if x.child(o, "occupancySet").is_none() {
                return Err(x.err(o, "expected an <initialState> element"));
            }
            if role == Role::Dynamic {
                if let Some(traj) = x.child(o, "trajectory") {
                    for s in x.children(traj, "state") {
                        track.push((x.time_step(s)?, state(x, s, k_ref, dt)?));
                    }
                } else {
                    track.extend(occupancy);
                }
            }
            // Increasing time steps; a repeated or earlier one is dropped with a note.
            let mut kept: Vec<(i64, RawState)> = Vec::with_capacity(track.len());
            for (k, s) in track {
                if kept.last().is_some_and(|(lk, _)| k <= *lk) {
                    notes.push(format!(
                        "obstacle {id}: time step {k} does not follow {}; dropped",
                        kept.last().map_or(0, |l| l.0)
                    ));
                    continue;
                }
                kept.push((k, s));
            }
            let Some(&(k_first, _)) = kept.first() else { return Err(x.err(o, "expected at least one state")) };
            // The recording lasts as long as the file says, whatever the repair below keeps.
            if role == Role::Dynamic {
                last = kept.last().map(|k| k.0);
            }
            if let Some((ka, kb, v)) = cut_before_impossible_gap(&mut kept, dt, top_speed(class)) {
                cuts += 1;
                first_cut.get_or_insert_with(|| (id.clone(), ka, kb, v));
            }
            if role == Role::Dynamic && kept.len() == 1 {
                // Present at one step only: it moves on at its speed for that step.
                let s = kept[0].1.clone();
                let (yaw, v) = (s.yaw.unwrap_or(0.0), s.v.unwrap_or(0.0));
                kept.push((
                    k_first + 1,
                    RawState { t: s.t + dt, x: s.x + v * dt * yaw.cos(), y: s.y + v * dt * yaw.sin(), ..s.clone() },
                ));
            }
            let mut states: Vec<RawState> = kept.into_iter().map(|(_, s)| s).collect();
            if role == Role::Static {
                states.truncate(1);
                states[0].v = Some(0.0);
                states[0].a = Some(0.0);
            }
            // The box's own offset and turn in the obstacle frame.
            if offset != [0.0, 0.0] || rot != 0.0 {
                for s in &mut states {
                    let yaw = s.yaw.unwrap_or(0.0);
                    let c = v2(s.x, s.y) + heading(yaw) * offset[0] + left_normal(heading(yaw)) * offset[1];
                    (s.x, s.y, s.yaw) = (c.x, c.y, Some(wrap_angle(yaw + rot)));
                }
            }
            if let Some(l) = last {
                out.last_step = Some(out.last_step.map_or(l, |m| m.max(l)));
            }
            out.agents.push(RawAgent { id, class, length: Some(length), width: Some(width), track: states });
        }
    }
    if let Some((id, ka, kb, v)) = first_cut {
        let more = if cuts > 1 { format!(" and {} more", cuts - 1) } else { String::new() };
        notes.push(format!(
            "obstacle {id}{more}: the states jump across a gap in the time steps faster than the obstacle's \
             class moves (obstacle {id}: step {ka} to step {kb} at {v:.0} m/s), so each track ends before its gap"
        ));
    }
    Ok(out)
}

/// The speed no obstacle of `class` reaches [m/s]: a gap in a track's time steps is bridged (the
/// track is interpolated across it) only below it.
fn top_speed(class: AgentClass) -> f64 {
    match class {
        AgentClass::Pedestrian => 12.0,
        AgentClass::Bicycle => 25.0,
        _ => 100.0,
    }
}

/// Ends `track` (increasing time steps) before its first gap (time steps more than one apart)
/// that only a speed above `top` bridges, and returns that gap's steps and speed. Real files
/// carry such gaps: in the PedSim scenarios pedestrians walking at 1.2 m/s are given at steps 0
/// and 1 and then at step 20 up to 190 m away. CommonRoad itself indexes a trajectory's states
/// in order and ignores their times, so there the later state is the next step's and the obstacle
/// is gone after it; interpolating made it cross the map at up to 166 m/s.
fn cut_before_impossible_gap(track: &mut Vec<(i64, RawState)>, dt: f64, top: f64) -> Option<(i64, i64, f64)> {
    let speed =
        |(ka, a): &(i64, RawState), (kb, b): &(i64, RawState)| (b.x - a.x).hypot(b.y - a.y) / ((kb - ka) as f64 * dt);
    let i = track.windows(2).position(|w| w[1].0 - w[0].0 > 1 && speed(&w[0], &w[1]) > top)?;
    let gap = (track[i].0, track[i + 1].0, speed(&track[i], &track[i + 1]));
    track.truncate(i + 1);
    Some(gap)
}

/// The shapes of a `<shape>` element (several, or nested in a `<shapeGroup>`).
fn shapes(x: &Xml, shape: Node) -> Res<Vec<Shape>> {
    let mut out = Vec::new();
    for s in shape.children().filter(|c| c.is_element()) {
        let positive = |n: Node, tag: &str| -> Res<f64> {
            let v = x.num_child(n, tag)?;
            if v > 0.0 && v < 1e4 {
                Ok(v)
            } else {
                Err(x.err(x.req(n, tag)?, format!("expected a positive size below 10 km, found {v}")))
            }
        };
        match s.tag_name().name() {
            "rectangle" => {
                let (c, rot) = x.placement(s)?;
                out.push(Shape::Rectangle(positive(s, "length")?, positive(s, "width")?, c, rot));
            }
            "circle" => {
                let (c, _) = x.placement(s)?;
                out.push(Shape::Circle(positive(s, "radius")?, c));
            }
            "polygon" => {
                let pts = x.points(s)?;
                if pts.len() < 3 {
                    return Err(x.err(s, "expected a polygon of at least 3 points"));
                }
                out.push(Shape::Polygon(pts));
            }
            "shapeGroup" => out.extend(shapes(x, s)?),
            other => {
                return Err(
                    x.err(s, format!("unsupported shape <{other}>: expected rectangle, circle, polygon or shapeGroup"))
                )
            }
        }
    }
    if out.is_empty() {
        return Err(x.err(shape, "expected a <rectangle>, <circle> or <polygon>"));
    }
    Ok(out)
}

/// The box covering `shapes` in the obstacle frame: length, width, centre offset, turn.
fn local_box(shapes: &[Shape]) -> (f64, f64, [f64; 2], f64) {
    if let [Shape::Rectangle(l, w, c, rot)] = shapes {
        return (*l, *w, *c, *rot);
    }
    let pts: Vec<Vec2> = shapes.iter().flat_map(|s| s.outline()).collect();
    let b = crate::geometry::Aabb::of(pts.iter().copied());
    let c = (b.min + b.max) / 2.0;
    ((b.max.x - b.min.x).max(0.1), (b.max.y - b.min.y).max(0.1), [c.x, c.y], 0.0)
}

/// Points of the obstacle frame at pose (`pos`, `yaw`) in the world.
fn world(pts: &[Vec2], pos: [f64; 2], yaw: f64) -> Vec<Vec2> {
    let (h, n) = (heading(yaw), left_normal(heading(yaw)));
    pts.iter().map(|p| v2(pos[0], pos[1]) + h * p.x + n * p.y).collect()
}

/// A state's position: a point, or the centre of the shape an uncertain position gives.
fn position(x: &Xml, state: Node) -> Res<[f64; 2]> {
    let pos = x.req(state, "position")?;
    if let Some(p) = x.child(pos, "point") {
        return x.point(p);
    }
    let sh = shapes(x, pos).map_err(|_| x.err(pos, "expected a <point> or a shape as the position"))?;
    let pts: Vec<Vec2> = sh.iter().flat_map(|s| s.outline()).collect();
    let c = pts.iter().fold(Vec2::zeros(), |a, p| a + p) / pts.len().max(1) as f64;
    Ok([c.x, c.y])
}

/// One obstacle state (time relative to `k_ref`).
fn state(x: &Xml, s: Node, k_ref: i64, dt: f64) -> Res<RawState> {
    let k = x.time_step(s)?;
    let [px, py] = position(x, s)?;
    Ok(RawState {
        t: (k - k_ref) as f64 * dt,
        x: px,
        y: py,
        yaw: Some(x.value(s, "orientation")?.unwrap_or(0.0)),
        v: Some(x.value(s, "velocity")?.unwrap_or(0.0).max(0.0)),
        a: x.value(s, "acceleration")?,
        ..Default::default()
    })
}

/// The states of an occupancy set: per occupancy, the smallest box covering its shapes
/// ([`crate::hull::covering_box`]), its time the middle of the occupancy's interval; each box's
/// heading is turned by half a turn where it points against the motion between occupancies.
fn occupancies(x: &Xml, occ: Node, k_ref: i64, dt: f64) -> Res<Vec<(i64, RawState)>> {
    let mut out: Vec<(i64, RawState)> = Vec::new();
    for o in x.children(occ, "occupancy") {
        let [a, b] = x.interval(o, "time")?.ok_or_else(|| x.err(o, "expected a <time> element"))?;
        let k = ((a + b) / 2.0).round() as i64;
        let parts: Vec<Vec<Vec2>> = shapes(x, x.req(o, "shape")?)?.iter().map(|s| s.covering_outline()).collect();
        let pts: Vec<Vec2> = parts.iter().flatten().copied().collect();
        let (c, yaw, [l, w]) = crate::hull::covering_box(&pts);
        let t = (k - k_ref) as f64 * dt;
        let (length, width) = (Some(l.max(0.1)), Some(w.max(0.1)));
        // Each shape as the convex polygon covering it (occupancies are convex in practice).
        let shapes = parts
            .into_iter()
            .map(crate::hull::convex_hull)
            .filter(|h| h.len() >= 3)
            .map(|h| h.iter().map(|q| [q.x, q.y]).collect())
            .collect();
        out.push((k, RawState { t, x: c.x, y: c.y, yaw: Some(yaw), length, width, shapes, ..Default::default() }));
    }
    // Orient each box along the motion (a box's axis has no sign).
    for i in 0..out.len() {
        let j = if i + 1 < out.len() { i + 1 } else { i.saturating_sub(1) };
        let (p, q) = (v2(out[i].1.x, out[i].1.y), v2(out[j].1.x, out[j].1.y));
        let d = if j > i { q - p } else { p - q };
        let yaw = out[i].1.yaw.unwrap_or(0.0);
        if d.norm() > 1e-3 && heading(yaw).dot(&d) < 0.0 {
            out[i].1.yaw = Some(wrap_angle(yaw + std::f64::consts::PI));
        }
        let span = ((out[j].1.t - out[i].1.t).abs()).max(1e-9);
        out[i].1.v = Some(if j != i { d.norm() / span } else { 0.0 });
    }
    Ok(out)
}

/// The size of the box covering every occupancy of a set (the largest length and width of the
/// occupancies' boxes, each along its own heading); None for none.
fn covering(occupancy: &[(i64, RawState)]) -> Option<(f64, f64)> {
    let size = |f: fn(&RawState) -> Option<f64>| occupancy.iter().filter_map(|(_, s)| f(s)).fold(0.0, f64::max);
    let (l, w) = (size(|s| s.length), size(|s| s.width));
    (l > 0.0).then_some((l, w))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(k: i64, x: f64) -> (i64, RawState) {
        (k, RawState { t: k as f64 * 0.1, x, y: 0.0, ..Default::default() })
    }

    #[test]
    fn a_gap_is_cut_only_where_no_obstacle_of_the_class_could_bridge_it() {
        // Walking at 1.2 m/s across a 10-step gap: kept.
        let mut walk = vec![at(0, 0.0), at(1, 0.12), at(11, 1.32), at(12, 1.44)];
        assert_eq!(cut_before_impossible_gap(&mut walk, 0.1, top_speed(AgentClass::Pedestrian)), None);
        assert_eq!(walk.len(), 4);
        // 190 m in 19 steps is 100 m/s: the track ends at step 1.
        let mut jump = vec![at(0, 0.0), at(1, 0.12), at(20, -189.0), at(21, -189.1)];
        let (ka, kb, v) = cut_before_impossible_gap(&mut jump, 0.1, top_speed(AgentClass::Pedestrian)).unwrap();
        assert_eq!((ka, kb, jump.len()), (1, 20, 2));
        assert!((v - 189.12 / 1.9).abs() < 1e-9, "{v}");
        // The same jump for a car (99.5 m/s) is below its limit: kept.
        let mut car = vec![at(0, 0.0), at(1, 0.12), at(20, 189.12)];
        assert_eq!(cut_before_impossible_gap(&mut car, 0.1, top_speed(AgentClass::Car)), None);
        // Consecutive steps are the recording and are never cut, however fast.
        let mut fast = vec![at(0, 0.0), at(1, 50.0)];
        assert_eq!(cut_before_impossible_gap(&mut fast, 0.1, top_speed(AgentClass::Pedestrian)), None);
    }
}
