//! CommonRoad scenario import (format versions 2018b and 2020a, and later ones read alike).
//!
//! A scenario file becomes the same document a TOML scenario is ([`RawScenario`]), so
//! `--scenario X.xml` and `planner import commonroad X.xml --out x.toml` give the same scene:
//! - lanelets become lanes ([`lanelets`]); the drivable area is the union of the lanelet
//!   polygons, less the areas static obstacles such as buildings and road boundaries cover;
//! - obstacles become agents or non-drivable areas ([`obstacles`]);
//! - every planning problem becomes an ego ([`problem`]): the first is the scenario's ego, the
//!   others drive at the same time; an obstacle at a problem's initial pose is the recorded vehicle
//!   that task was cut from, its logged ego, not traffic. Each ego is routed on the lane graph to its
//!   goal (best effort when the goal cannot be reached: towards it, with a note) and drives at the
//!   speed limits of the lanes along its route, from where each is set on (else its initial
//!   speed, at least `commonroad.default_speed`).
//! - Scenario time 0 is the earliest problem's initial step: time step k is `t = (k - k0) dt`.
//!
//! Errors name the element (`<lanelet id="31">/<leftBound>`) and its line and column; quirks of
//! real files are repaired with a note instead.

mod lanelets;
mod obstacles;
mod problem;
mod xml;

use std::collections::BTreeSet;
use std::path::Path;

use roxmltree::{Document, Node, ParsingOptions};

use crate::config::CommonRoadParams;
use crate::error::InputError;
use crate::geometry::{v2, wrap_angle};
use crate::io::build::goal_target;
use crate::io::map::build_map;
use crate::io::raw::{RawAgent, RawEgo, RawMap, RawOtherEgo, RawPolygon, RawScenario};
use crate::routing::{
    extended, goal_station, route_reference, route_to_goal, route_towards, run_reach, straightest, ROUTE_BEYOND_GOAL,
};
use crate::scene::{CommonRoadInfo, Map};
use crate::source::Source;
use problem::Problem;
use xml::{Res, Xml};

/// Largest CommonRoad file read [bytes].
pub const MAX_FILE_BYTES: u64 = 64 << 20;
/// Deepest element nesting read (CommonRoad needs about 8).
pub const MAX_DEPTH: usize = 64;
/// Most XML nodes read.
const MAX_NODES: u32 = 20_000_000;

/// An obstacle this close to a problem's initial pose (position [m], heading [rad]) at its
/// initial step is the recorded ego of that problem.
const LOGGED_EGO_DISTANCE: f64 = 0.5;
const LOGGED_EGO_HEADING: f64 = 0.2;

/// Whether a scenario path is a CommonRoad file (by its extension).
pub fn is_commonroad(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("xml"))
}

/// What an import produced besides the document: notes for the user.
#[derive(Debug, Clone)]
pub(crate) struct Import {
    pub raw: RawScenario,
    /// Things the user should know (repairs, ignored elements, choices made).
    pub notes: Vec<String>,
}

/// Reads a CommonRoad file.
pub(crate) fn load(path: &Path, params: &CommonRoadParams) -> Result<Import, InputError> {
    let file = path.display().to_string();
    let size = std::fs::metadata(path).map_err(|e| InputError::new(&file, "", format!("cannot read file: {e}")))?.len();
    if size > MAX_FILE_BYTES {
        return Err(InputError::new(&file, "", format!("file of {size} bytes: expected at most {MAX_FILE_BYTES}")));
    }
    let text =
        std::fs::read_to_string(path).map_err(|e| InputError::new(&file, "", format!("cannot read file: {e}")))?;
    let name = path.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
    let stem = name.strip_suffix(".xml").unwrap_or(&name);
    parse(&file, stem.strip_suffix(".cr").unwrap_or(stem), &text, params)
}

/// Parses CommonRoad XML text (`file` names it in errors, `name` becomes the scenario's name).
pub(crate) fn parse(file: &str, name: &str, text: &str, params: &CommonRoadParams) -> Result<Import, InputError> {
    let depth = xml::nesting_depth(text);
    if depth > MAX_DEPTH {
        return Err(InputError::new(file, "", format!("elements nested {depth} deep: expected at most {MAX_DEPTH}")));
    }
    let opts = ParsingOptions { allow_dtd: false, nodes_limit: MAX_NODES };
    let doc = Document::parse_with_options(text, opts).map_err(|e| {
        let p = e.pos();
        InputError {
            file: file.into(),
            position: Some((p.row as usize, p.col as usize)),
            field: String::new(),
            message: format!("malformed XML: {e}"),
        }
    })?;
    scenario(&Xml { file, doc: &doc }, name, params)
}

fn scenario(x: &Xml, name: &str, params: &CommonRoadParams) -> Res<Import> {
    let root = x.doc.root_element();
    if !root.has_tag_name("commonRoad") {
        return Err(x.err(root, "expected a <commonRoad> root element"));
    }
    let mut notes = Vec::new();
    let version = root.attribute("commonRoadVersion").unwrap_or("").trim().to_string();
    if !["2018b", "2020a"].contains(&version.as_str()) {
        notes.push(format!("format version `{version}` is read as 2020a"));
    }
    let benchmark_id = match root.attribute("benchmarkID") {
        Some(b) => b.trim().to_string(),
        None => {
            notes.push("no benchmarkID attribute: the file name is used".into());
            name.to_string()
        }
    };
    let dt: f64 = match root.attribute("timeStepSize").map(|t| t.trim().parse::<f64>()) {
        Some(Ok(v)) if (1e-3..=10.0).contains(&v) => v,
        _ => return Err(x.err(root, "expected a timeStepSize attribute between 0.001 and 10 s")),
    };
    let lanes = lanelets::lanelets(x, root, &mut notes)?;
    let lane_ids: BTreeSet<String> = lanes.iter().map(|l| l.id.clone()).collect();
    let problems = problem::problems(x, root, &lane_ids, &mut notes)?;
    let k_ref = problems.iter().map(|p| p.k0).min().unwrap_or(0);
    let obs = obstacles::obstacles(x, root, k_ref, dt, &mut notes)?;
    if x.children(root, "trafficLight").next().is_some() {
        notes.push("traffic lights are not modelled: the ego does not stop at them".into());
    }
    let map_raw = RawMap {
        lanes,
        drivable: vec![],
        crosswalks: vec![],
        blocked: obs.areas.iter().map(|pts| RawPolygon { points: pts.clone() }).collect(),
    };
    let src = Source::detached(x.file);
    crate::io::limits::check_map(&map_raw, &src)?;
    let map = build_map(&map_raw, &src)?;
    let vehicle = params.vehicle();
    let mut agents = obs.agents;
    // Each problem's logged ego leaves the traffic.
    let mut logged: Vec<Option<RawAgent>> = Vec::with_capacity(problems.len());
    for p in &problems {
        let t0 = (p.k0 - k_ref) as f64 * dt;
        let at = agents.iter().position(|a| {
            a.track.len() > 1
                && a.track.iter().any(|s| {
                    (s.t - t0).abs() < 1e-6
                        && (v2(s.x, s.y) - v2(p.pos[0], p.pos[1])).norm() < LOGGED_EGO_DISTANCE
                        && s.yaw.is_some_and(|y| wrap_angle(y - p.yaw).abs() < LOGGED_EGO_HEADING)
                })
        });
        logged.push(at.map(|i| {
            let a = agents.remove(i);
            notes.push(format!(
                "obstacle {} starts at planning problem {}'s initial pose: its logged ego, not traffic",
                a.id, p.id
            ));
            a
        }));
    }
    // How long to run: to the end of the latest goal window, else of the recording, within
    // `max_duration` (extended to let a late window open).
    let goal_end = problems
        .iter()
        .flat_map(|p| &p.goals)
        .filter_map(|g| g.time.map(|w| w[1]))
        .fold(None, |m: Option<f64>, e| Some(m.map_or(e, |m| m.max(e))));
    let goal_start = problems.iter().flat_map(|p| &p.goals).filter_map(|g| g.time.map(|w| w[0])).fold(0.0f64, f64::max);
    let end_step = match (goal_end, obs.last_step) {
        (Some(g), _) => g,
        (None, Some(l)) => l as f64,
        (None, None) => k_ref as f64 + params.max_duration / dt,
    };
    let cap = params.max_duration.max((goal_start - k_ref as f64) * dt + 5.0);
    let duration = ((end_step - k_ref as f64) * dt).min(cap).max(dt);
    if (end_step - k_ref as f64) * dt > cap + 1e-9 {
        notes.push(format!("the scenario runs {duration:.1} s (commonroad.max_duration), not to its end"));
    }
    let mut egos = Vec::with_capacity(problems.len());
    for p in &problems {
        egos.push(ego(x, root, p, k_ref, dt, duration, &map, params, &vehicle, &mut notes)?);
    }
    let mut egos = egos.into_iter().zip(logged);
    let (ego, logged_ego) = egos.next().ok_or_else(|| x.err(root, "expected a <planningProblem> element"))?;
    let others = egos
        .zip(problems.iter().skip(1))
        .map(|((ego, logged_ego), p)| RawOtherEgo { planning_problem_id: p.id, ego, logged_ego })
        .collect();
    let raw = RawScenario {
        name: name.to_string(),
        description: format!("CommonRoad {version} scenario {benchmark_id}, planning problem {}", problems[0].id),
        dt,
        duration,
        map: map_raw,
        agents,
        ego,
        logged_ego,
        others,
        commonroad: Some(CommonRoadInfo {
            benchmark_id,
            version,
            planning_problem_id: problems[0].id,
            initial_time_step: k_ref,
        }),
    };
    Ok(Import { raw, notes })
}

/// One problem's ego: vehicle, start, goal, route and desired speed.
#[allow(clippy::too_many_arguments)]
fn ego(
    x: &Xml,
    root: Node,
    p: &Problem,
    k_ref: i64,
    dt: f64,
    duration: f64,
    map: &Map,
    params: &CommonRoadParams,
    vehicle: &crate::config::VehicleType,
    notes: &mut Vec<String>,
) -> Res<RawEgo> {
    let step_to_t = |k: f64| (k - k_ref as f64) * dt;
    let goals: Vec<_> = p
        .goals
        .iter()
        .map(|g| {
            let mut g = g.clone();
            g.time = g.time.map(|[a, b]| [step_to_t(a), step_to_t(b)]);
            g
        })
        .collect();
    let mut raw = RawEgo {
        x: p.pos[0],
        y: p.pos[1],
        yaw: p.yaw,
        v: p.v.max(0.0),
        steer: 0.0,
        length: vehicle.length,
        width: vehicle.width,
        wheelbase: vehicle.wheelbase(),
        rear_axle_offset: Some(vehicle.b),
        max_steer: Some(vehicle.max_steer),
        max_steer_rate: Some(vehicle.max_steer_rate),
        max_accel_power: Some(vehicle.max_accel_power),
        desired_speed: 1.0,
        route: None,
        goal: None,
        goals: vec![],
        start: (p.k0 > k_ref).then(|| step_to_t(p.k0 as f64)),
    };
    match goals.len() {
        0 => {}
        1 => raw.goal = goals.into_iter().next(),
        _ => raw.goals = goals,
    }
    let src = Source::detached(x.file);
    let goal = crate::io::build::build_goal(&raw, "ego", map, &src)?;
    let pos = v2(raw.x, raw.y);
    let reach = run_reach(map, raw.v.max(params.default_speed), duration);
    let tag = format!("planning problem {}", p.id);
    // Every lanelet under the initial state, best matching first (overlapping lanelets of an
    // intersection or a lane's fork all hold the start): the first from which a lane route reaches
    // the goal is the start lane.
    let mut candidates = map.matching_lanes(pos, raw.yaw);
    if candidates.is_empty() {
        // Off every lanelet or across it (in an oncoming lane, say): the nearest lanelet aligned
        // with the heading within a lane and a half (the neighbour of an oncoming lane), else
        // the nearest whatever its heading.
        // One projection per lanelet: its distance, and whether it is aligned within reach.
        let near: Vec<(f64, bool)> = map
            .lanes
            .iter()
            .map(|l| {
                let pr = l.centerline.project(pos);
                let dist = (pr.foot - pos).norm();
                (dist, wrap_angle(l.centerline.heading_at(pr.s) - raw.yaw).abs() < 1.0 && dist <= 1.5 * l.width)
            })
            .collect();
        let nearest_of = |aligned_only: bool| {
            (0..near.len())
                .filter(|&i| near[i].1 || !aligned_only)
                .min_by(|&a, &b| near[a].0.total_cmp(&near[b].0).then(a.cmp(&b)))
        };
        let (nearest, which) = match nearest_of(true) {
            Some(i) => (i, "the nearest aligned with it"),
            None => (nearest_of(false).ok_or_else(|| x.err(root, "expected at least one <lanelet>"))?, "the nearest"),
        };
        notes.push(format!(
            "{tag}: the initial state is on no lanelet aligned with its heading; routed from {which}, {}",
            map.lanes[nearest].id
        ));
        candidates.push(nearest);
    }
    let placed = goal.as_ref().filter(|g| g.states.iter().any(|s| !s.shapes.is_empty()));
    let route = match placed {
        Some(g) => {
            let routed = candidates.iter().find_map(|&c| route_to_goal(map, c, g).map(|r| (c, r)));
            let (start, route) = routed.unwrap_or_else(|| {
                let start = candidates[0];
                let target = g.states.iter().find(|s| !s.shapes.is_empty()).map(|s| s.center()).unwrap_or(pos);
                let r = route_towards(map, start, target);
                notes.push(format!(
                    "{tag}: no lane route reaches the goal; the route goes towards it, to lane {}",
                    r.last().map_or("?", |&i| map.lanes[i].id.as_str())
                ));
                (start, r)
            });
            if start != candidates[0] {
                notes.push(format!(
                    "{tag}: routed from lanelet {} (also under the start), the best matching {} does not lead to the goal",
                    map.lanes[start].id, map.lanes[candidates[0]].id
                ));
            }
            extended(map, route, ROUTE_BEYOND_GOAL.max(reach))
        }
        None => straightest(map, candidates[0], reach.max(300.0)),
    };
    let reference = route_reference(map, &route, pos, raw.v.max(params.default_speed));
    // Where no lane on the route has set a limit yet, the ego keeps its initial speed, at least
    // the default; the lanes' limits hold from where the route enters them.
    let (speed, why) = if raw.v >= params.default_speed {
        (raw.v, "the initial speed")
    } else {
        (params.default_speed, "commonroad.default_speed")
    };
    raw.desired_speed = speed.max(1.0);
    raw.route = Some(route.iter().map(|&i| map.lanes[i].id.clone()).collect());
    let limits: Vec<String> = crate::routing::route_speed_limits(map, &route)
        .iter()
        .map(|&(k, v)| format!("{v:.2} m/s from lane {}", map.lanes[route[k]].id))
        .collect();
    let limits = if limits.is_empty() { String::new() } else { format!("; speed limits {}", limits.join(", ")) };
    notes.push(format!("{tag}: desired speed {:.2} m/s ({why}) where no limit is set{limits}", raw.desired_speed));
    // The goal state the route serves, and where along it (for the speed policy's notes only).
    if let Some(g) = &goal {
        let target = goal_target(map, &route, g);
        if goal_station(map, &route, &reference, &g.states[target]).is_none() && !g.states[target].shapes.is_empty() {
            notes.push(format!("{tag}: the goal lies off the route"));
        }
    }
    Ok(raw)
}
