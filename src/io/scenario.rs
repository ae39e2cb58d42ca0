//! The scenario TOML format and its validation into a [`Scenario`].
//!
//! ```toml
//! name = "cut_in"
//! dt = 0.1          # s, simulation and planning step
//! duration = 8.0    # s
//!
//! [[map.lanes]]
//! id = "main"
//! centerline = [[0.0, 0.0], [200.0, 0.0]]   # point order = driving direction
//! width = 3.5                                # or left_boundary / right_boundary polylines
//! successors = ["next"]
//! left = { lane = "fast", direction = "same" }
//!
//! [[map.lanes]]
//! id = "turn"
//! connect = ["main", "side"]   # smooth connector from the end of one lane to the start of another
//! width = 3.5
//!
//! [[agents]]
//! id = "car1"
//! class = "car"                # car | truck | bus | motorcycle | bicycle | pedestrian
//! length = 4.6                 # optional: class defaults
//! width = 1.9
//! track = [ { t = 0.0, x = 10.0, y = 3.5, yaw = 0.0, v = 12.0 }, { t = 4.0, x = 58.0, y = 0.0 } ]
//!
//! [ego]
//! x = 0.0
//! y = 0.0
//! yaw = 0.0
//! v = 10.0
//! length = 4.5
//! width = 1.8
//! wheelbase = 2.7
//! desired_speed = 12.0
//! route = ["main", "next"]     # or goal = { x = 150.0, y = 0.0, radius = 3.0 }, or neither
//! ```
//! In a track, `yaw` and `v` may be left out and are then derived from the motion; `vx, vy`
//! (world velocity) and `a` (acceleration) are optional. States between keyframes are linearly
//! interpolated. A single-state track is a static obstacle.

use std::collections::{BTreeMap, BinaryHeap};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::CommonRoadParams;
use crate::error::InputError;
use crate::geometry::{heading, v2, Polygon, Polyline, Vec2};
use crate::io::source::Source;
use crate::scene::{
    Agent, AgentClass, AgentState, CommonRoadInfo, Ego, EgoState, Goal, GoalShape, Lane, Map, Neighbour, Scenario,
    Track,
};

// The document as written: [`load`] validates it into a [`Scenario`]; the CommonRoad importer
// builds one and `planner import` writes it back as TOML.

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawScenario {
    pub name: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    #[serde(default = "default_dt")]
    pub dt: f64,
    pub duration: f64,
    #[serde(default)]
    pub map: RawMap,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub agents: Vec<RawAgent>,
    pub ego: RawEgo,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub logged_ego: Option<RawAgent>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub commonroad: Option<CommonRoadInfo>,
}

fn default_dt() -> f64 {
    0.1
}

#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMap {
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lanes: Vec<RawLane>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub drivable: Vec<RawPolygon>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub crosswalks: Vec<RawPolygon>,
}

#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawLane {
    pub id: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub centerline: Option<Vec<[f64; 2]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub connect: Option<[String; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left_boundary: Option<Vec<[f64; 2]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right_boundary: Option<Vec<[f64; 2]>>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub successors: Vec<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub predecessors: Vec<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub left: Option<RawNeighbour>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub right: Option<RawNeighbour>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawNeighbour {
    pub lane: String,
    pub direction: Direction,
}

#[derive(Debug, Deserialize, Serialize, Clone, Copy, PartialEq)]
#[serde(rename_all = "snake_case")]
pub(crate) enum Direction {
    Same,
    Opposite,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPolygon {
    pub points: Vec<[f64; 2]>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawAgent {
    pub id: String,
    pub class: AgentClass,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width: Option<f64>,
    pub track: Vec<RawState>,
}

#[derive(Debug, Deserialize, Serialize, Clone, Copy, Default)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawState {
    pub t: f64,
    pub x: f64,
    pub y: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub v: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vx: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vy: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawEgo {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
    pub v: f64,
    #[serde(default)]
    pub steer: f64,
    pub length: f64,
    pub width: f64,
    pub wheelbase: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rear_axle_offset: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steer: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_steer_rate: Option<f64>,
    pub desired_speed: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub route: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<RawGoal>,
}

/// A goal: a circle (`x`, `y`, `radius`), polygons, or lanes (any one of them suffices), with
/// optional `time`, `speed` and `yaw` windows `[min, max]`.
#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawGoal {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub x: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub y: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub polygons: Vec<Vec<[f64; 2]>>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lanes: Vec<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub time: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed: Option<[f64; 2]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw: Option<[f64; 2]>,
}

/// Default footprint (length, width) per class [m], used when an agent gives none.
pub fn default_size(class: AgentClass) -> (f64, f64) {
    match class {
        AgentClass::Car => (4.5, 1.8),
        AgentClass::Truck => (10.0, 2.5),
        AgentClass::Bus => (12.0, 2.6),
        AgentClass::Motorcycle => (2.2, 0.8),
        AgentClass::Bicycle => (1.8, 0.6),
        AgentClass::Pedestrian => (0.6, 0.6),
    }
}

/// Reads and validates a scenario file: TOML, or CommonRoad XML when the name ends in `.xml`
/// (imported with the default `[commonroad]` parameters).
pub fn load(path: &Path) -> Result<Scenario, InputError> {
    load_with(path, &CommonRoadParams::default()).map(|(s, _)| s)
}

/// Reads and validates a scenario file, CommonRoad files imported with `params`; also returns the
/// importer's notes for the user (empty for TOML).
pub fn load_with(path: &Path, params: &CommonRoadParams) -> Result<(Scenario, Vec<String>), InputError> {
    if crate::io::commonroad::is_commonroad(path) {
        let import = crate::io::commonroad::load(path, params)?;
        let scenario = build(import.raw, &Source::detached(&path.display().to_string()))?;
        return Ok((scenario, import.notes));
    }
    let (raw, src): (RawScenario, Source) = Source::load(path)?;
    Ok((build(raw, &src)?, vec![]))
}

/// A CommonRoad file as scenario TOML text, with the importer's notes as a header comment.
pub fn commonroad_to_toml(path: &Path, params: &CommonRoadParams) -> Result<(String, Vec<String>), InputError> {
    let import = crate::io::commonroad::load(path, params)?;
    // Validate before writing: what is written must load.
    build(import.raw.clone(), &Source::detached(&path.display().to_string()))?;
    let mut text = format!("# Imported from {} by `planner import commonroad`.\n", path.display());
    for n in &import.notes {
        text.push_str(&format!("# note: {n}\n"));
    }
    text.push('\n');
    text.push_str(
        &toml::to_string(&import.raw)
            .map_err(|e| InputError::new(path.display().to_string(), "", format!("cannot write TOML: {e}")))?,
    );
    Ok((text, import.notes))
}

/// Parses and validates scenario text (`file` names it in errors).
pub fn parse(file: &str, text: &str) -> Result<Scenario, InputError> {
    let (raw, src): (RawScenario, Source) = Source::parse(file, text)?;
    build(raw, &src)
}

fn points(pts: &[[f64; 2]]) -> Vec<Vec2> {
    pts.iter().map(|p| v2(p[0], p[1])).collect()
}

fn polyline(src: &Source, path: &str, pts: &[[f64; 2]]) -> Result<Polyline, InputError> {
    Polyline::new(points(pts)).ok_or_else(|| src.error(path, "expected a polyline of at least 2 distinct points"))
}

fn positive(src: &Source, path: &str, v: f64) -> Result<f64, InputError> {
    if v > 0.0 {
        Ok(v)
    } else {
        Err(src.error(path, format!("expected a positive number, found {v}")))
    }
}

pub(crate) fn build(raw: RawScenario, src: &Source) -> Result<Scenario, InputError> {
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
    let ego = build_ego(&raw.ego, &map, src)?;
    let logged_ego = match &raw.logged_ego {
        Some(a) => Some(build_agent(a, "logged_ego", src)?),
        None => None,
    };
    Ok(Scenario {
        name: raw.name,
        description: raw.description,
        dt: raw.dt,
        duration: raw.duration,
        map,
        agents,
        ego,
        logged_ego,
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
    Ok(Agent { id: a.id.clone(), class: a.class, length, width, track: Track { states } })
}

/// Cubic Hermite curve from pose (p0, t0) to (p1, t1), 24 segments.
fn hermite(p0: Vec2, t0: Vec2, p1: Vec2, t1: Vec2) -> Vec<Vec2> {
    let scale = (p1 - p0).norm();
    let (m0, m1) = (t0 * scale, t1 * scale);
    (0..=24)
        .map(|k| {
            let u = k as f64 / 24.0;
            let (u2, u3) = (u * u, u * u * u);
            p0 * (2.0 * u3 - 3.0 * u2 + 1.0) + m0 * (u3 - 2.0 * u2 + u) + p1 * (-2.0 * u3 + 3.0 * u2) + m1 * (u3 - u2)
        })
        .collect()
}

/// Midline of two boundaries, resampled to matching arc-length fractions.
pub fn midline(left: &Polyline, right: &Polyline) -> (Vec<Vec2>, f64) {
    let n = left.points().len().max(right.points().len()).max(2);
    let mut widths = 0.0;
    let pts = (0..n)
        .map(|k| {
            let f = k as f64 / (n - 1) as f64;
            let (a, b) = (left.point_at(f * left.length()), right.point_at(f * right.length()));
            widths += (a - b).norm();
            (a + b) / 2.0
        })
        .collect();
    (pts, widths / n as f64)
}

/// Lane polygon from a centerline and width.
pub fn lane_polygon(centerline: &Polyline, width: f64) -> Polygon {
    let mut pts = centerline.offset(width / 2.0);
    pts.extend(centerline.offset(-width / 2.0).into_iter().rev());
    Polygon::new(pts)
}

pub(crate) fn build_map(raw: &RawMap, src: &Source) -> Result<Map, InputError> {
    let mut index = BTreeMap::new();
    for (i, l) in raw.lanes.iter().enumerate() {
        if let Some(j) = index.insert(l.id.as_str(), i) {
            return Err(
                src.error(&format!("map.lanes[{i}].id"), format!("duplicate lane id `{}` (also map.lanes[{j}])", l.id))
            );
        }
    }
    let lookup = |path: String, id: &str| -> Result<usize, InputError> {
        index.get(id).copied().ok_or_else(|| src.error(&path, format!("unknown lane id `{id}`")))
    };
    // Geometry: explicit lanes first, connectors (which need their ends) after.
    let mut geo: Vec<Option<(Polyline, f64, Polygon)>> = vec![None; raw.lanes.len()];
    for pass in 0..2 {
        for (i, l) in raw.lanes.iter().enumerate() {
            let path = format!("map.lanes[{i}]");
            if (l.connect.is_some()) != (pass == 1) {
                continue;
            }
            let bounds = match (&l.left_boundary, &l.right_boundary) {
                (Some(a), Some(b)) => Some((
                    polyline(src, &format!("{path}.left_boundary"), a)?,
                    polyline(src, &format!("{path}.right_boundary"), b)?,
                )),
                (None, None) => None,
                _ => return Err(src.error(&path, "expected both left_boundary and right_boundary, or neither")),
            };
            let given = [l.centerline.is_some(), l.connect.is_some(), bounds.is_some() && l.centerline.is_none()];
            if l.centerline.is_some() && l.connect.is_some() {
                return Err(src.error(&format!("{path}.connect"), "expected either centerline or connect, not both"));
            }
            if !given.iter().any(|&g| g) {
                return Err(src.error(&path, "expected a centerline, a connect pair or left/right boundaries"));
            }
            let centerline = if let Some(c) = &l.centerline {
                polyline(src, &format!("{path}.centerline"), c)?
            } else if let Some([from, to]) = &l.connect {
                let (a, b) = (lookup(format!("{path}.connect[0]"), from)?, lookup(format!("{path}.connect[1]"), to)?);
                let (Some(ga), Some(gb)) = (&geo[a], &geo[b]) else {
                    return Err(src.error(
                        &format!("{path}.connect"),
                        "expected to connect lanes with explicit geometry, not other connectors",
                    ));
                };
                let (ca, cb) = (&ga.0, &gb.0);
                let pts = hermite(ca.last(), ca.tangent_at(ca.length()), cb.first(), cb.tangent_at(0.0));
                Polyline::new(pts)
                    .ok_or_else(|| src.error(&format!("{path}.connect"), "the connected ends coincide"))?
            } else {
                let (lb, rb) = bounds.as_ref().unwrap();
                Polyline::new(midline(lb, rb).0)
                    .ok_or_else(|| src.error(&path, "left and right boundaries give a degenerate centerline"))?
            };
            let (width, polygon) = match (&bounds, l.width) {
                (Some((lb, rb)), None) => {
                    let mut pts = lb.points().to_vec();
                    pts.extend(rb.points().iter().rev());
                    (midline(lb, rb).1, Polygon::new(pts))
                }
                (None, Some(w)) => {
                    let w = positive(src, &format!("{path}.width"), w)?;
                    (w, lane_polygon(&centerline, w))
                }
                (None, None) if l.connect.is_some() => {
                    let [a, b] = l.connect.as_ref().unwrap();
                    let w =
                        (geo[index[a.as_str()]].as_ref().unwrap().1 + geo[index[b.as_str()]].as_ref().unwrap().1) / 2.0;
                    (w, lane_polygon(&centerline, w))
                }
                (Some(_), Some(_)) => {
                    return Err(src.error(&format!("{path}.width"), "expected either width or boundaries, not both"))
                }
                (None, None) => {
                    return Err(src.error(&format!("{path}.width"), "expected a width (or left/right boundaries)"))
                }
            };
            geo[i] = Some((centerline, width, polygon));
        }
    }
    let mut lanes: Vec<Lane> = raw
        .lanes
        .iter()
        .zip(geo)
        .map(|(l, g)| {
            let (centerline, width, polygon) = g.expect("every lane got geometry");
            Lane {
                id: l.id.clone(),
                centerline,
                width,
                polygon,
                successors: vec![],
                predecessors: vec![],
                left: None,
                right: None,
            }
        })
        .collect();
    // Links, completed in both directions.
    for (i, l) in raw.lanes.iter().enumerate() {
        let path = format!("map.lanes[{i}]");
        let mut links = vec![];
        for (k, s) in l.successors.iter().enumerate() {
            links.push((i, lookup(format!("{path}.successors[{k}]"), s)?));
        }
        for (k, p) in l.predecessors.iter().enumerate() {
            links.push((lookup(format!("{path}.predecessors[{k}]"), p)?, i));
        }
        if let Some([from, to]) = &l.connect {
            links.push((index[from.as_str()], i));
            links.push((i, index[to.as_str()]));
        }
        for (a, b) in links {
            if !lanes[a].successors.contains(&b) {
                lanes[a].successors.push(b);
            }
            if !lanes[b].predecessors.contains(&a) {
                lanes[b].predecessors.push(a);
            }
        }
    }
    for (i, l) in raw.lanes.iter().enumerate() {
        for (side, nb) in [("left", &l.left), ("right", &l.right)] {
            let Some(nb) = nb else { continue };
            let path = format!("map.lanes[{i}].{side}");
            let j = lookup(format!("{path}.lane"), &nb.lane)?;
            if j == i {
                return Err(src.error(&format!("{path}.lane"), "a lane cannot be its own neighbour"));
            }
            let same = nb.direction == Direction::Same;
            let here = Neighbour { lane: j, same_direction: same };
            // Seen from j, lane i is on the opposite side if same-direction, on the same side otherwise.
            let back = Neighbour { lane: i, same_direction: same };
            let back_is_right = (side == "left") == same;
            let slot_here = if side == "left" { &mut lanes[i].left } else { &mut lanes[i].right };
            if slot_here.is_some_and(|n| n != here) {
                return Err(
                    src.error(&path, format!("contradicts the {side} neighbour implied by lane `{}`", lanes[j].id))
                );
            }
            *slot_here = Some(here);
            let slot_back = if back_is_right { &mut lanes[j].right } else { &mut lanes[j].left };
            if slot_back.is_some_and(|n| n != back) {
                return Err(src.error(&path, format!("contradicts the neighbour declared on lane `{}`", lanes[j].id)));
            }
            *slot_back = Some(back);
        }
    }
    let polygons = |list: &[RawPolygon], name: &str| -> Result<Vec<Polygon>, InputError> {
        list.iter()
            .enumerate()
            .map(|(i, p)| {
                let pts = points(&p.points);
                let poly = Polygon::new(pts);
                if p.points.len() < 3 || poly.area() < 1e-9 {
                    Err(src.error(
                        &format!("map.{name}[{i}].points"),
                        "expected a polygon of at least 3 points enclosing an area",
                    ))
                } else {
                    Ok(poly)
                }
            })
            .collect()
    };
    Ok(Map {
        lanes,
        drivable_extra: polygons(&raw.drivable, "drivable")?,
        crosswalks: polygons(&raw.crosswalks, "crosswalks")?,
    })
}

fn window(src: &Source, path: &str, w: Option<[f64; 2]>) -> Result<Option<[f64; 2]>, InputError> {
    match w {
        Some([a, b]) if a > b => Err(src.error(path, format!("expected [min, max] with min <= max, found [{a}, {b}]"))),
        _ => Ok(w),
    }
}

pub(crate) fn build_goal(g: &RawGoal, map: &Map, src: &Source) -> Result<Goal, InputError> {
    let mut shapes = Vec::new();
    match (g.x, g.y, g.radius) {
        (Some(x), Some(y), Some(r)) => {
            shapes.push(GoalShape::Circle { center: v2(x, y), radius: positive(src, "ego.goal.radius", r)? })
        }
        (None, None, None) => {}
        _ => return Err(src.error("ego.goal", "expected x, y and radius together for a circular goal")),
    }
    for (k, pts) in g.polygons.iter().enumerate() {
        let poly = Polygon::new(points(pts));
        if pts.len() < 3 || poly.area() < 1e-9 {
            return Err(src.error(
                &format!("ego.goal.polygons[{k}]"),
                "expected a polygon of at least 3 points enclosing an area",
            ));
        }
        shapes.push(GoalShape::Polygon(poly));
    }
    let mut lanes = Vec::new();
    for (k, id) in g.lanes.iter().enumerate() {
        let i = map
            .lane_index(id)
            .ok_or_else(|| src.error(&format!("ego.goal.lanes[{k}]"), format!("unknown lane id `{id}`")))?;
        lanes.push(i);
        shapes.push(GoalShape::Polygon(map.lanes[i].polygon.clone()));
    }
    if shapes.is_empty() && g.time.is_none() && g.speed.is_none() && g.yaw.is_none() {
        return Err(
            src.error("ego.goal", "expected a place (x/y/radius, polygons or lanes) or a time, speed or yaw window")
        );
    }
    Ok(Goal {
        shapes,
        lanes,
        time: window(src, "ego.goal.time", g.time)?,
        speed: window(src, "ego.goal.speed", g.speed)?,
        yaw: window(src, "ego.goal.yaw", g.yaw)?,
    })
}

fn build_ego(e: &RawEgo, map: &Map, src: &Source) -> Result<Ego, InputError> {
    for (name, v) in [("ego.length", e.length), ("ego.width", e.width), ("ego.wheelbase", e.wheelbase)] {
        positive(src, name, v)?;
    }
    if e.wheelbase > e.length {
        return Err(src.error("ego.wheelbase", "expected a wheelbase no longer than the vehicle"));
    }
    if e.v < 0.0 {
        return Err(src.error("ego.v", format!("expected a speed >= 0, found {}", e.v)));
    }
    positive(src, "ego.desired_speed", e.desired_speed)?;
    let rear_offset = match e.rear_axle_offset {
        Some(b) if !(0.0..=e.length / 2.0).contains(&b) => {
            return Err(src.error(
                "ego.rear_axle_offset",
                format!("expected a distance from the centre to the rear axle in [0, length/2], found {b}"),
            ))
        }
        Some(b) => b,
        None => e.wheelbase / 2.0,
    };
    let max_steer = e.max_steer.map(|v| positive(src, "ego.max_steer", v)).transpose()?;
    let max_steer_rate = e.max_steer_rate.map(|v| positive(src, "ego.max_steer_rate", v)).transpose()?;
    let state = EgoState { x: e.x, y: e.y, yaw: e.yaw, v: e.v, steer: e.steer };
    let goal = e.goal.as_ref().map(|g| build_goal(g, map, src)).transpose()?;
    let pos = state.pos();
    let ego = |route: Vec<usize>, reference: Polyline, goal: Option<Goal>, goal_station: Option<f64>| Ego {
        state,
        length: e.length,
        width: e.width,
        wheelbase: e.wheelbase,
        rear_offset,
        max_steer,
        max_steer_rate,
        desired_speed: e.desired_speed,
        route,
        reference,
        goal,
        goal_station,
    };
    if map.lanes.is_empty() {
        if e.route.as_ref().is_some_and(|r| !r.is_empty()) {
            return Err(src.error("ego.route", "a route needs map lanes"));
        }
        let end = goal.as_ref().map(|g| g.center()).unwrap_or(pos + heading(e.yaw) * 500.0);
        let reference =
            Polyline::new([pos, end]).ok_or_else(|| src.error("ego.goal", "the goal is at the ego's position"))?;
        return Ok(ego(vec![], reference, goal, None));
    }
    let route = if let Some(ids) = &e.route {
        if ids.is_empty() {
            return Err(src.error("ego.route", "expected at least one lane id"));
        }
        let mut route = Vec::new();
        for (k, id) in ids.iter().enumerate() {
            let i = map
                .lane_index(id)
                .ok_or_else(|| src.error(&format!("ego.route[{k}]"), format!("unknown lane id `{id}`")))?;
            if let Some(&prev) = route.last() {
                let l: &Lane = &map.lanes[prev];
                let linked = l.successors.contains(&i)
                    || [l.left, l.right].iter().flatten().any(|n| n.lane == i && n.same_direction);
                if !linked {
                    return Err(src.error(
                        &format!("ego.route[{k}]"),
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
            .ok_or_else(|| src.error("ego", "the ego is on no lane aligned with its heading; give ego.route"))?;
        match &goal {
            Some(g) => route_to_goal(map, start, g).ok_or_else(|| {
                src.error("ego.goal", "the goal is not reachable from the ego's lane along the lane graph")
            })?,
            None => map.straightest_route(start, 300.0),
        }
    };
    let reference = route_reference(map, &route, pos);
    let station = goal.as_ref().and_then(|g| goal_station(map, &route, &reference, g));
    Ok(ego(route, reference, goal, station))
}

/// Where along the reference the goal is [m]: the projection of the goal's shapes' centre, or,
/// for a lane goal, of a point 5 m into the first goal lane on the route. None for a goal without
/// a place or off the route.
pub fn goal_station(map: &Map, route: &[usize], reference: &Polyline, goal: &Goal) -> Option<f64> {
    let target = if !goal.lanes.is_empty() {
        let i = route.iter().find(|i| goal.lanes.contains(i))?;
        let c = &map.lanes[*i].centerline;
        c.point_at(5.0_f64.min(c.length() / 2.0))
    } else if !goal.shapes.is_empty() {
        goal.center()
    } else {
        return None;
    };
    Some(reference.project(target).s)
}

/// The lanes a goal lies on: its own goal lanes, or the lanes containing a shape's centre.
pub fn goal_lanes(map: &Map, goal: &Goal) -> Vec<usize> {
    if !goal.lanes.is_empty() {
        return goal.lanes.clone();
    }
    (0..map.lanes.len()).filter(|&i| goal.shapes.iter().any(|s| map.lanes[i].polygon.contains(s.center()))).collect()
}

/// The shortest lane route from `start` to any lane of the goal.
pub fn route_to_goal(map: &Map, start: usize, goal: &Goal) -> Option<Vec<usize>> {
    shortest_route(map, start, &goal_lanes(map, goal))
}

/// Dijkstra over successors (cost: lane length) and same-direction lane changes (cost 20 m).
fn shortest_route(map: &Map, start: usize, goal_lanes: &[usize]) -> Option<Vec<usize>> {
    if goal_lanes.is_empty() {
        return None;
    }
    #[derive(PartialEq)]
    struct Item(f64, usize);
    impl Eq for Item {}
    impl PartialOrd for Item {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Item {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
        }
    }
    let n = map.lanes.len();
    let (mut dist, mut prev) = (vec![f64::INFINITY; n], vec![usize::MAX; n]);
    let mut heap = BinaryHeap::new();
    dist[start] = 0.0;
    heap.push(Item(0.0, start));
    while let Some(Item(d, i)) = heap.pop() {
        if d > dist[i] {
            continue;
        }
        if goal_lanes.contains(&i) {
            let mut route = vec![i];
            while route[0] != start {
                route.insert(0, prev[route[0]]);
            }
            return Some(route);
        }
        let l = &map.lanes[i];
        let edges =
            l.successors.iter().map(|&j| (j, l.centerline.length())).chain(
                [l.left, l.right].into_iter().flatten().filter(|nb| nb.same_direction).map(|nb| (nb.lane, 20.0)),
            );
        for (j, c) in edges {
            if d + c < dist[j] {
                dist[j] = d + c;
                prev[j] = i;
                heap.push(Item(d + c, j));
            }
        }
    }
    None
}

/// The reference path along a route, from the ego's projection on the first lane. A lane change
/// between neighbours starts [`LANE_CHANGE_START`] metres on (at most a quarter of what is left
/// of the lane) and blends into the neighbour over [`LANE_CHANGE_LENGTH`] metres (at most what
/// the neighbour has left).
pub fn route_reference(map: &Map, route: &[usize], ego: Vec2) -> Polyline {
    let mut pts: Vec<Vec2> = Vec::new();
    let mut from_s = map.lanes[route[0]].centerline.project(ego).s.max(0.0);
    for (k, &i) in route.iter().enumerate() {
        let c = &map.lanes[i].centerline;
        let next_is_neighbour = route.get(k + 1).is_some_and(|&j| !map.lanes[i].successors.contains(&j));
        let to_s = if next_is_neighbour {
            (from_s + LANE_CHANGE_START.min((c.length() - from_s).max(0.0) / 4.0)).min(c.length())
        } else {
            c.length()
        };
        pts.push(c.point_at(from_s));
        pts.extend(c.points().iter().zip(c.stations()).filter(|(_, &s)| s > from_s && s < to_s).map(|(p, _)| *p));
        pts.push(c.point_at(to_s));
        from_s = match route.get(k + 1) {
            Some(&j) if next_is_neighbour => {
                let nc = &map.lanes[j].centerline;
                let s0 = nc.project(c.point_at(to_s)).s;
                (s0 + LANE_CHANGE_LENGTH.min((nc.length() - s0 - 1.0).max(0.0))).min(nc.length())
            }
            _ => 0.0,
        };
    }
    Polyline::new(pts).unwrap_or_else(|| map.lanes[route[0]].centerline.clone())
}

/// Where a lane change on the route starts, ahead of where the route enters the lane [m].
pub const LANE_CHANGE_START: f64 = 10.0;
/// How long a lane change on the route takes [m] (3 s at 13 m/s).
pub const LANE_CHANGE_LENGTH: f64 = 40.0;
