//! CommonRoad scenario import (format versions 2018b and 2020a).
//!
//! A scenario file becomes the same document a TOML scenario is ([`RawScenario`]), so
//! `--scenario X.xml` and `planner import commonroad X.xml --out x.toml` give the same scene:
//! - lanelets become lanes: left and right bounds (the point order is the driving direction),
//!   successors, predecessors and same- or opposite-direction neighbours; the drivable area is the
//!   union of the lanelet polygons;
//! - obstacles become agents: class from the obstacle type, rectangle or circle shape, the initial
//!   state and trajectory (time step k is `t = (k - k0) dt`, `k0` the planning problem's initial
//!   step); a static obstacle is a single-state track; a dynamic obstacle without trajectory is
//!   present for one step (it moves on at its speed for that step);
//! - an obstacle at the ego's initial pose is the recorded vehicle the task was cut from: it
//!   becomes `logged_ego` (the progress reference), not traffic;
//! - the first planning problem gives the ego's initial state and the goal region (shapes or
//!   lanelets, time, speed and heading windows); the route is the shortest lane-graph route to the
//!   goal; the ego vehicle is the configured CommonRoad vehicle type.
//!
//! Errors name the element (`<lanelet id="31">/<leftBound>`) and its line and column.

use std::collections::BTreeSet;
use std::path::Path;

use roxmltree::{Document, Node};

use crate::config::{CommonRoadParams, VehicleType};
use crate::error::InputError;
use crate::geometry::{box_corners, v2, Vec2};
use crate::io::build::build_goal;
use crate::io::map::build_map;
use crate::io::raw::{Direction, RawAgent, RawEgo, RawGoal, RawLane, RawMap, RawNeighbour, RawScenario, RawState};
use crate::routing::{goal_station, route_reference, route_to_goal, straightest};
use crate::scene::{AgentClass, CommonRoadInfo};
use crate::source::Source;

/// Whether a scenario path is a CommonRoad file (by its extension).
pub fn is_commonroad(path: &Path) -> bool {
    path.extension().is_some_and(|e| e.eq_ignore_ascii_case("xml"))
}

/// What an import produced besides the document: notes for the user.
#[derive(Debug, Clone)]
pub(crate) struct Import {
    pub raw: RawScenario,
    /// Things the user should know (ignored elements, choices made).
    pub notes: Vec<String>,
}

/// Reads a CommonRoad file.
pub(crate) fn load(path: &Path, params: &CommonRoadParams) -> Result<Import, InputError> {
    let file = path.display().to_string();
    let text =
        std::fs::read_to_string(path).map_err(|e| InputError::new(&file, "", format!("cannot read file: {e}")))?;
    parse(&file, &text, params)
}

/// Parses CommonRoad XML text (`file` names it in errors).
pub(crate) fn parse(file: &str, text: &str, params: &CommonRoadParams) -> Result<Import, InputError> {
    let doc = Document::parse(text).map_err(|e| {
        let p = e.pos();
        InputError {
            file: file.into(),
            position: Some((p.row as usize, p.col as usize)),
            field: String::new(),
            message: format!("malformed XML: {e}"),
        }
    })?;
    let x = Xml { file, doc: &doc };
    x.scenario(params)
}

struct Xml<'a, 'input> {
    file: &'a str,
    doc: &'a Document<'input>,
}

type Res<T> = Result<T, InputError>;

impl<'a, 'input> Xml<'a, 'input> {
    /// An error at an element: its path from the root and its position.
    fn err(&self, node: Node, message: impl Into<String>) -> InputError {
        let p = self.doc.text_pos_at(node.range().start);
        InputError {
            file: self.file.into(),
            position: Some((p.row as usize, p.col as usize)),
            field: element_path(node),
            message: message.into(),
        }
    }

    fn child<'n>(&self, node: Node<'n, 'input>, tag: &str) -> Option<Node<'n, 'input>> {
        node.children().find(|c| c.has_tag_name(tag))
    }

    fn req<'n>(&self, node: Node<'n, 'input>, tag: &str) -> Res<Node<'n, 'input>> {
        self.child(node, tag).ok_or_else(|| self.err(node, format!("expected a <{tag}> element")))
    }

    fn number(&self, node: Node) -> Res<f64> {
        let t = node.text().unwrap_or("").trim();
        match t.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(node, format!("expected a finite number, found `{t}`"))),
        }
    }

    fn num_child(&self, node: Node, tag: &str) -> Res<f64> {
        self.number(self.req(node, tag)?)
    }

    fn attr_id(&self, node: Node) -> Res<String> {
        let id = node.attribute("id").ok_or_else(|| self.err(node, "expected an id attribute"))?;
        if id.trim().is_empty() {
            return Err(self.err(node, "expected a non-empty id attribute"));
        }
        Ok(id.trim().to_string())
    }

    /// `<tag><exact>v</exact></tag>`.
    fn exact(&self, node: Node, tag: &str) -> Res<f64> {
        let n = self.req(node, tag)?;
        match self.child(n, "exact") {
            Some(e) => self.number(e),
            None => Err(self.err(n, "expected an <exact> value (uncertain states are not supported)")),
        }
    }

    fn exact_opt(&self, node: Node, tag: &str) -> Res<Option<f64>> {
        if self.child(node, tag).is_none() {
            return Ok(None);
        }
        self.exact(node, tag).map(Some)
    }

    /// `<tag><intervalStart/><intervalEnd/></tag>` or `<tag><exact/></tag>`, absent = None.
    fn interval(&self, node: Node, tag: &str) -> Res<Option<[f64; 2]>> {
        let Some(n) = self.child(node, tag) else { return Ok(None) };
        if let Some(e) = self.child(n, "exact") {
            let v = self.number(e)?;
            return Ok(Some([v, v]));
        }
        let (a, b) = (self.num_child(n, "intervalStart")?, self.num_child(n, "intervalEnd")?);
        if a > b {
            return Err(self.err(n, format!("expected intervalStart <= intervalEnd, found {a} > {b}")));
        }
        Ok(Some([a, b]))
    }

    fn point(&self, node: Node) -> Res<[f64; 2]> {
        Ok([self.num_child(node, "x")?, self.num_child(node, "y")?])
    }

    fn points(&self, node: Node) -> Res<Vec<[f64; 2]>> {
        node.children().filter(|c| c.has_tag_name("point")).map(|p| self.point(p)).collect()
    }

    fn time_step(&self, node: Node) -> Res<i64> {
        let v = self.exact(node, "time")?;
        if v.fract() != 0.0 {
            return Err(self.err(self.req(node, "time")?, format!("expected an integer time step, found {v}")));
        }
        Ok(v as i64)
    }

    /// A state's position: a point (directly or inside `<position>`).
    fn position(&self, state: Node) -> Res<[f64; 2]> {
        let pos = self.req(state, "position")?;
        match self.child(pos, "point") {
            Some(p) => self.point(p),
            None => Err(self.err(pos, "expected a <point> position (uncertain positions are not supported)")),
        }
    }

    /// A shape's `<center>` and `<orientation>` (absent: the origin and 0).
    fn placement(&self, shape: Node) -> Res<([f64; 2], f64)> {
        let c = match self.child(shape, "center") {
            Some(c) => self.point(c)?,
            None => [0.0, 0.0],
        };
        let rot = match self.child(shape, "orientation") {
            Some(r) => self.number(r)?,
            None => 0.0,
        };
        Ok((c, rot))
    }

    fn scenario(&self, params: &CommonRoadParams) -> Res<Import> {
        let root = self.doc.root_element();
        if !root.has_tag_name("commonRoad") {
            return Err(self.err(root, "expected a <commonRoad> root element"));
        }
        let mut notes = Vec::new();
        let version = root.attribute("commonRoadVersion").unwrap_or("").to_string();
        if !["2018b", "2020a"].contains(&version.as_str()) {
            return Err(self.err(root, format!("expected commonRoadVersion 2018b or 2020a, found `{version}`")));
        }
        let benchmark_id = root
            .attribute("benchmarkID")
            .map(str::to_string)
            .ok_or_else(|| self.err(root, "expected a benchmarkID attribute"))?;
        let dt: f64 = match root.attribute("timeStepSize").map(|t| t.trim().parse::<f64>()) {
            Some(Ok(v)) if v > 0.0 && v.is_finite() => v,
            _ => return Err(self.err(root, "expected a positive timeStepSize attribute")),
        };
        let vehicle = VehicleType::of(params.vehicle_type)
            .ok_or_else(|| InputError::new("config", "commonroad.vehicle_type", "expected 1, 2 or 3"))?;

        let lanes = self.lanelets(root)?;
        let problems: Vec<Node> = root.children().filter(|c| c.has_tag_name("planningProblem")).collect();
        let Some(&problem) = problems.first() else {
            return Err(self.err(root, "expected a <planningProblem> element"));
        };
        if problems.len() > 1 {
            notes.push(format!(
                "{} planning problems; the first (id {}) is planned",
                problems.len(),
                self.attr_id(problem)?
            ));
        }
        let problem_id: i64 =
            self.attr_id(problem)?.parse().map_err(|_| self.err(problem, "expected an integer planning problem id"))?;
        let init = self.req(problem, "initialState")?;
        let k0 = self.time_step(init)?;
        let p0 = self.position(init)?;
        let yaw0 = self.exact(init, "orientation")?;
        let v0 = self.exact(init, "velocity")?;

        // Obstacles; the logged ego is split off.
        let mut agents = Vec::new();
        let mut logged_ego = None;
        let mut last_step = None::<i64>;
        for o in root.children().filter(|c| c.is_element()) {
            let tag = o.tag_name().name();
            let is_static = match tag {
                "obstacle" => {
                    let role = self.req(o, "role")?;
                    match role.text().unwrap_or("").trim() {
                        "static" => true,
                        "dynamic" => false,
                        r => return Err(self.err(role, format!("expected role static or dynamic, found `{r}`"))),
                    }
                }
                "dynamicObstacle" => false,
                "staticObstacle" => true,
                "environmentObstacle" | "phantomObstacle" => {
                    notes.push(format!("<{tag} id=\"{}\"> ignored", o.attribute("id").unwrap_or("?")));
                    continue;
                }
                _ => continue,
            };
            let (agent, end) = self.obstacle(o, is_static, k0, dt)?;
            if let Some(e) = end {
                last_step = Some(last_step.map_or(e, |l| l.max(e)));
            }
            let s0 = agent.track[0];
            let at_ego = agent.track.len() > 1
                && s0.t.abs() < 1e-9
                && (v2(s0.x, s0.y) - v2(p0[0], p0[1])).norm() < LOGGED_EGO_DISTANCE
                && s0.yaw.is_some_and(|y| crate::geometry::wrap_angle(y - yaw0).abs() < LOGGED_EGO_HEADING);
            if at_ego && logged_ego.is_none() {
                notes.push(format!(
                    "obstacle {} starts at the ego's initial pose: it is the logged ego, not traffic",
                    agent.id
                ));
                logged_ego = Some(agent);
            } else {
                agents.push(agent);
            }
        }

        let goal_states: Vec<Node> = problem.children().filter(|c| c.has_tag_name("goalState")).collect();
        let goal = match goal_states.as_slice() {
            [] => None,
            [g] => Some(self.goal(*g, k0, dt, &lanes)?),
            [_, g, ..] => {
                return Err(self.err(*g, "expected one goalState (several alternative goals are not supported)"))
            }
        };
        let goal_end = goal.as_ref().and_then(|g| g.time).map(|t| t[1]);
        let duration = match (last_step, goal_end) {
            (Some(k), _) if k > k0 => (k - k0) as f64 * dt,
            (_, Some(t)) if t > 0.0 => t,
            _ => {
                return Err(self.err(
                    root,
                    "cannot tell how long to run: no obstacle trajectory beyond the initial step and no goal time",
                ))
            }
        };

        let mut raw = RawScenario {
            name: benchmark_id.clone(),
            description: format!("CommonRoad {version} scenario {benchmark_id}, planning problem {problem_id}"),
            dt,
            duration,
            map: RawMap { lanes, drivable: vec![], crosswalks: vec![] },
            agents,
            ego: RawEgo {
                x: p0[0],
                y: p0[1],
                yaw: yaw0,
                v: v0.max(0.0),
                steer: 0.0,
                length: vehicle.length,
                width: vehicle.width,
                wheelbase: vehicle.wheelbase(),
                rear_axle_offset: Some(vehicle.b),
                max_steer: Some(vehicle.max_steer),
                max_steer_rate: Some(vehicle.max_steer_rate),
                desired_speed: 1.0,
                route: None,
                goal,
            },
            logged_ego,
            commonroad: Some(CommonRoadInfo {
                benchmark_id,
                version,
                planning_problem_id: problem_id,
                initial_time_step: k0,
            }),
        };
        self.plan_route(&mut raw, root, &mut notes)?;
        Ok(Import { raw, notes })
    }

    fn lanelets(&self, root: Node) -> Res<Vec<RawLane>> {
        let nodes: Vec<Node> = root.children().filter(|c| c.has_tag_name("lanelet")).collect();
        let mut ids = BTreeSet::new();
        for l in &nodes {
            let id = self.attr_id(*l)?;
            if !ids.insert(id.clone()) {
                return Err(self.err(*l, format!("duplicate lanelet id `{id}`")));
            }
        }
        let mut lanes = Vec::with_capacity(nodes.len());
        for l in nodes {
            let id = self.attr_id(l)?;
            let bound = |tag: &str| -> Res<Vec<[f64; 2]>> {
                let b = self.req(l, tag)?;
                let pts = self.points(b)?;
                if pts.len() < 2 {
                    return Err(self.err(b, "expected at least 2 points"));
                }
                Ok(pts)
            };
            let refs = |tag: &str| -> Res<Vec<String>> {
                l.children()
                    .filter(|c| c.has_tag_name(tag))
                    .map(|c| {
                        let r = c.attribute("ref").ok_or_else(|| self.err(c, "expected a ref attribute"))?.trim();
                        if ids.contains(r) {
                            Ok(r.to_string())
                        } else {
                            Err(self.err(c, format!("refers to lanelet `{r}`, which does not exist")))
                        }
                    })
                    .collect()
            };
            let neighbour = |tag: &str| -> Res<Option<RawNeighbour>> {
                let Some(n) = self.child(l, tag) else { return Ok(None) };
                let lane = refs(tag)?.remove(0);
                let direction = match n.attribute("drivingDir").map(str::trim) {
                    Some("same") => Direction::Same,
                    Some("opposite") => Direction::Opposite,
                    other => return Err(self.err(n, format!("expected drivingDir same or opposite, found {other:?}"))),
                };
                Ok(Some(RawNeighbour { lane, direction }))
            };
            lanes.push(RawLane {
                id,
                left_boundary: Some(bound("leftBound")?),
                right_boundary: Some(bound("rightBound")?),
                successors: refs("successor")?,
                predecessors: refs("predecessor")?,
                left: neighbour("adjacentLeft")?,
                right: neighbour("adjacentRight")?,
                ..Default::default()
            });
        }
        if lanes.is_empty() {
            return Err(self.err(root, "expected at least one <lanelet>"));
        }
        Ok(lanes)
    }

    /// The lowest speed limit on a lanelet: 2018b `<speedLimit>`, 2020a speed-limit signs.
    fn speed_limit(&self, root: Node, lane_id: &str) -> Option<f64> {
        let l =
            root.children().find(|c| c.has_tag_name("lanelet") && c.attribute("id").map(str::trim) == Some(lane_id))?;
        let mut best: Option<f64> = self.child(l, "speedLimit").and_then(|n| self.number(n).ok());
        let signs: BTreeSet<&str> = l
            .children()
            .filter(|c| c.has_tag_name("trafficSignRef"))
            .filter_map(|c| c.attribute("ref").map(str::trim))
            .collect();
        for s in root.children().filter(|c| c.has_tag_name("trafficSign")) {
            if !s.attribute("id").is_some_and(|i| signs.contains(i.trim())) {
                continue;
            }
            for e in s.children().filter(|c| c.has_tag_name("trafficSignElement")) {
                let sid = self.child(e, "trafficSignID").and_then(|n| n.text()).unwrap_or("").trim();
                if let (true, Some(v)) = (MAX_SPEED_SIGNS.contains(&sid), self.child(e, "additionalValue")) {
                    if let Ok(v) = self.number(v) {
                        best = Some(best.map_or(v, |b: f64| b.min(v)));
                    }
                }
            }
        }
        best
    }

    fn class(&self, o: Node) -> Res<AgentClass> {
        let t = self.req(o, "type")?;
        let name = t.text().unwrap_or("").trim();
        Ok(match name {
            "car" | "taxi" | "priorityVehicle" | "parkedVehicle" => AgentClass::Car,
            "truck" => AgentClass::Truck,
            "bus" => AgentClass::Bus,
            "motorcycle" => AgentClass::Motorcycle,
            "bicycle" => AgentClass::Bicycle,
            "pedestrian" => AgentClass::Pedestrian,
            _ => {
                return Err(self.err(
                    t,
                    format!(
                        "unsupported obstacle type `{name}`: expected car, taxi, priorityVehicle, parkedVehicle, \
                         truck, bus, motorcycle, bicycle or pedestrian"
                    ),
                ))
            }
        })
    }

    /// (length, width) of a rectangle or circle shape.
    fn shape(&self, o: Node) -> Res<(f64, f64)> {
        let shape = self.req(o, "shape")?;
        let mut kinds = shape.children().filter(|c| c.is_element());
        let Some(s) = kinds.next() else { return Err(self.err(shape, "expected a <rectangle> or <circle>")) };
        if let Some(extra) = kinds.next() {
            return Err(self.err(extra, "unsupported shape: expected a single <rectangle> or <circle>"));
        }
        let positive = |n: Node, tag: &str| -> Res<f64> {
            let v = self.num_child(n, tag)?;
            if v > 0.0 {
                Ok(v)
            } else {
                Err(self.err(self.req(n, tag)?, format!("expected a positive number, found {v}")))
            }
        };
        let centred = |n: Node| -> Res<()> {
            let (off, rot) = self.placement(n)?;
            if off != [0.0, 0.0] || rot != 0.0 {
                return Err(
                    self.err(n, "unsupported shape: an obstacle shape must be centred and aligned with the obstacle")
                );
            }
            Ok(())
        };
        match s.tag_name().name() {
            "rectangle" => {
                centred(s)?;
                Ok((positive(s, "length")?, positive(s, "width")?))
            }
            "circle" => {
                centred(s)?;
                let r = positive(s, "radius")?;
                Ok((2.0 * r, 2.0 * r))
            }
            other => Err(self.err(s, format!("unsupported shape <{other}>: expected <rectangle> or <circle>"))),
        }
    }

    fn state(&self, s: Node, k0: i64, dt: f64) -> Res<(i64, RawState)> {
        let k = self.time_step(s)?;
        let [x, y] = self.position(s)?;
        Ok((
            k,
            RawState {
                t: (k - k0) as f64 * dt,
                x,
                y,
                yaw: Some(self.exact(s, "orientation")?),
                v: Some(self.exact_opt(s, "velocity")?.unwrap_or(0.0).max(0.0)),
                a: self.exact_opt(s, "acceleration")?,
                ..Default::default()
            },
        ))
    }

    /// An obstacle as an agent, and its last time step when it moves.
    fn obstacle(&self, o: Node, is_static: bool, k0: i64, dt: f64) -> Res<(RawAgent, Option<i64>)> {
        let id = self.attr_id(o)?;
        let class = self.class(o)?;
        let (length, width) = self.shape(o)?;
        let (k_init, s_init) = self.state(self.req(o, "initialState")?, k0, dt)?;
        let mut track = vec![s_init];
        let mut last = k_init;
        if is_static {
            track[0].v = Some(0.0);
            track[0].a = Some(0.0);
        } else if let Some(traj) = self.child(o, "trajectory") {
            for s in traj.children().filter(|c| c.has_tag_name("state")) {
                let (k, st) = self.state(s, k0, dt)?;
                if k <= last {
                    return Err(self.err(s, format!("expected increasing time steps, found {k} after {last}")));
                }
                last = k;
                track.push(st);
            }
        } else if let Some(occ) = self.child(o, "occupancySet") {
            return Err(self.err(occ, "unsupported prediction: occupancy sets (only trajectories are)"));
        }
        if !is_static && track.len() == 1 {
            // Present at its initial step only: let it move on at its speed for one step.
            let s = track[0];
            let (yaw, v) = (s.yaw.unwrap_or(0.0), s.v.unwrap_or(0.0));
            track.push(RawState { t: s.t + dt, x: s.x + v * dt * yaw.cos(), y: s.y + v * dt * yaw.sin(), ..s });
            last = k_init + 1;
        }
        let end = (!is_static).then_some(last);
        Ok((RawAgent { id, class, length: Some(length), width: Some(width), track }, end))
    }

    fn goal(&self, g: Node, k0: i64, dt: f64, lanes: &[RawLane]) -> Res<RawGoal> {
        let mut goal = RawGoal::default();
        if let Some(pos) = self.child(g, "position") {
            for s in pos.children().filter(|c| c.is_element()) {
                match s.tag_name().name() {
                    "rectangle" => {
                        let (l, w) = (self.num_child(s, "length")?, self.num_child(s, "width")?);
                        let (c, rot) = self.placement(s)?;
                        let corners = box_corners(v2(c[0], c[1]), rot, l, w);
                        goal.polygons.push(corners.iter().map(|p: &Vec2| [p.x, p.y]).collect());
                    }
                    "circle" => {
                        let (c, _) = self.placement(s)?;
                        if goal.radius.is_some() {
                            return Err(self.err(s, "unsupported goal: more than one circle"));
                        }
                        (goal.x, goal.y, goal.radius) = (Some(c[0]), Some(c[1]), Some(self.num_child(s, "radius")?));
                    }
                    "polygon" => goal.polygons.push(self.points(s)?),
                    "lanelet" => {
                        let r = s.attribute("ref").ok_or_else(|| self.err(s, "expected a ref attribute"))?.trim();
                        if !lanes.iter().any(|l| l.id == r) {
                            return Err(self.err(s, format!("refers to lanelet `{r}`, which does not exist")));
                        }
                        goal.lanes.push(r.to_string());
                    }
                    other => return Err(self.err(s, format!("unsupported goal position <{other}>"))),
                }
            }
        }
        goal.time = self.interval(g, "time")?.map(|[a, b]| [(a - k0 as f64) * dt, (b - k0 as f64) * dt]);
        goal.speed = self.interval(g, "velocity")?;
        goal.yaw = self.interval(g, "orientation")?;
        Ok(goal)
    }

    /// Route to the goal on the lane graph and the desired speed (see README, "CommonRoad"):
    /// with a timed goal place ahead, the speed that arrives at the goal in the middle of its time
    /// window; otherwise the start lane's speed limit, otherwise the initial speed; capped by the
    /// start lane's speed limit and brought into the goal's speed window.
    fn plan_route(&self, raw: &mut RawScenario, root: Node, notes: &mut Vec<String>) -> Res<()> {
        let src = Source::detached(self.file);
        let map = build_map(&raw.map, &src)?;
        let e = &raw.ego;
        let pos = v2(e.x, e.y);
        let Some(start) = map.match_lane(pos, e.yaw) else {
            return Err(
                self.err(root, "the planning problem's initial state is on no lanelet aligned with its heading")
            );
        };
        let goal = match &raw.ego.goal {
            Some(g) => Some(build_goal(g, &map, &src)?),
            None => None,
        };
        let route = match goal.as_ref().filter(|g| !g.shapes.is_empty()) {
            Some(g) => route_to_goal(&map, start, g).unwrap_or_else(|| {
                notes.push(
                    "the goal is not reachable on the lane graph: the route follows the straightest lanes".into(),
                );
                straightest(&map, start, 300.0)
            }),
            None => straightest(&map, start, 300.0),
        };
        let reference = route_reference(&map, &route, pos);
        let limit = self.speed_limit(root, &map.lanes[start].id);
        let arrival = goal.as_ref().and_then(|g| {
            let station = goal_station(&map, &route, &reference, g)?;
            let [t0, t1] = g.time?;
            let t = (t0 + t1) / 2.0;
            // A goal already reached in place sets no arrival speed.
            (t > 0.0 && station > 1.0).then(|| station / t)
        });
        let (speed, why) = match (arrival, limit) {
            (Some(v), Some(l)) => {
                (v.min(l), "arrival at the goal in the middle of its time window, capped by the speed limit")
            }
            (Some(v), None) => (v, "arrival at the goal in the middle of its time window"),
            (None, Some(l)) => (l, "the start lane's speed limit"),
            (None, None) => (e.v, "the initial speed"),
        };
        // Within the goal's speed window, when it has one.
        let (speed, why) = match goal.as_ref().and_then(|g| g.speed) {
            Some([lo, hi]) if speed < lo || speed > hi => (speed.clamp(lo, hi), "the goal's speed window"),
            _ => (speed, why),
        };
        raw.ego.desired_speed = speed.max(MIN_DESIRED_SPEED);
        raw.ego.route = Some(route.iter().map(|&i| map.lanes[i].id.clone()).collect());
        notes.push(format!("desired speed {:.2} m/s: {why}", raw.ego.desired_speed));
        Ok(())
    }
}

/// An obstacle this close to the ego's initial pose (position [m], heading [rad]) at the initial
/// step is the recorded ego.
const LOGGED_EGO_DISTANCE: f64 = 0.5;
const LOGGED_EGO_HEADING: f64 = 0.2;
/// The desired speed is at least this [m/s] (a task that starts at rest still has to move).
const MIN_DESIRED_SPEED: f64 = 1.0;
/// Traffic sign ids of speed limits: German 274, US R2-1, and the generic name.
const MAX_SPEED_SIGNS: [&str; 3] = ["274", "R2-1", "MAX_SPEED"];

/// `<lanelet id="31">/<leftBound>`-style path of an element below the root.
fn element_path(node: Node) -> String {
    let mut parts: Vec<String> = node
        .ancestors()
        .filter(|n| n.is_element() && n.parent().is_some_and(|p| p.is_element()))
        .map(|n| match n.attribute("id") {
            Some(id) => format!("<{} id=\"{id}\">", n.tag_name().name()),
            None => format!("<{}>", n.tag_name().name()),
        })
        .collect();
    if parts.is_empty() {
        parts.push(format!("<{}>", node.tag_name().name()));
    }
    parts.reverse();
    parts.join("/")
}
