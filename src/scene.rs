//! The validated scene: map with lane graph, agents with timed tracks, and the ego.
//! Built from a scenario file by [`crate::io::scenario`]; everything here is already checked.

use serde::{Deserialize, Serialize};

use crate::geometry::{box_corners, heading, wrap_angle, Polygon, Polyline, Vec2};

/// Traffic participant class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgentClass {
    Car,
    Truck,
    Bus,
    Motorcycle,
    Bicycle,
    Pedestrian,
}

impl AgentClass {
    /// Car, truck, bus, motorcycle.
    pub fn is_motorized(self) -> bool {
        !self.is_vru()
    }
    /// Bicycle, pedestrian.
    pub fn is_vru(self) -> bool {
        matches!(self, AgentClass::Bicycle | AgentClass::Pedestrian)
    }
    pub fn name(self) -> &'static str {
        match self {
            AgentClass::Car => "car",
            AgentClass::Truck => "truck",
            AgentClass::Bus => "bus",
            AgentClass::Motorcycle => "motorcycle",
            AgentClass::Bicycle => "bicycle",
            AgentClass::Pedestrian => "pedestrian",
        }
    }
}

/// One timed state of an agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentState {
    /// Time [s].
    pub t: f64,
    /// Centre position in the world [m].
    pub pos: Vec2,
    /// Heading [rad].
    pub yaw: f64,
    /// Speed along the heading [m/s].
    pub v: f64,
    /// World velocity vector [m/s]; defaults to `v` along the heading.
    pub vel: Vec2,
    /// Longitudinal acceleration [m/s^2].
    pub acc: f64,
}

/// A track: states with strictly increasing time.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    pub states: Vec<AgentState>,
}

impl Track {
    pub fn start(&self) -> f64 {
        self.states[0].t
    }
    pub fn end(&self) -> f64 {
        self.states.last().unwrap().t
    }

    /// State at time `t` by linear interpolation (yaw along the shorter arc); `None` outside the
    /// track. A track of a single state is a static obstacle, present at every time.
    pub fn state_at(&self, t: f64) -> Option<AgentState> {
        const EPS: f64 = 1e-9;
        if self.states.len() == 1 {
            return Some(AgentState { t, ..self.states[0] });
        }
        if t < self.start() - EPS || t > self.end() + EPS {
            return None;
        }
        let i = self.states.partition_point(|s| s.t <= t);
        if i == 0 {
            return Some(self.states[0]);
        }
        if i >= self.states.len() {
            return Some(*self.states.last().unwrap());
        }
        let (a, b) = (&self.states[i - 1], &self.states[i]);
        let w = (t - a.t) / (b.t - a.t);
        Some(AgentState {
            t,
            pos: a.pos + (b.pos - a.pos) * w,
            yaw: wrap_angle(a.yaw + wrap_angle(b.yaw - a.yaw) * w),
            v: a.v + (b.v - a.v) * w,
            vel: a.vel + (b.vel - a.vel) * w,
            acc: a.acc + (b.acc - a.acc) * w,
        })
    }
}

/// A traffic participant other than the ego.
#[derive(Debug, Clone, PartialEq)]
pub struct Agent {
    pub id: String,
    pub class: AgentClass,
    /// Footprint length [m].
    pub length: f64,
    /// Footprint width [m].
    pub width: f64,
    pub track: Track,
}

impl Agent {
    /// Footprint corners at a state.
    pub fn footprint(&self, s: &AgentState) -> [Vec2; 4] {
        box_corners(s.pos, s.yaw, self.length, self.width)
    }
}

/// A lateral neighbour of a lane.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Neighbour {
    pub lane: usize,
    pub same_direction: bool,
}

/// A lane: centerline in driving direction, width, polygon and graph links (indices into `Map::lanes`).
#[derive(Debug, Clone, PartialEq)]
pub struct Lane {
    pub id: String,
    pub centerline: Polyline,
    /// Mean width [m].
    pub width: f64,
    pub polygon: Polygon,
    pub successors: Vec<usize>,
    pub predecessors: Vec<usize>,
    pub left: Option<Neighbour>,
    pub right: Option<Neighbour>,
}

/// The road map.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Map {
    pub lanes: Vec<Lane>,
    /// Extra drivable polygons beyond the lanes (the drivable area is the union of both).
    pub drivable_extra: Vec<Polygon>,
    pub crosswalks: Vec<Polygon>,
}

impl Map {
    pub fn lane_index(&self, id: &str) -> Option<usize> {
        self.lanes.iter().position(|l| l.id == id)
    }

    /// All polygons whose union is the drivable area.
    pub fn drivable_polygons(&self) -> impl Iterator<Item = &Polygon> {
        self.lanes.iter().map(|l| &l.polygon).chain(self.drivable_extra.iter())
    }

    pub fn is_drivable(&self, p: Vec2) -> bool {
        self.drivable_polygons().any(|poly| poly.contains(p))
    }

    pub fn is_empty(&self) -> bool {
        self.lanes.is_empty() && self.drivable_extra.is_empty()
    }

    /// Lanes from `start` following, at each fork, the successor whose end heading turns least
    /// from the current lane's end, until `length` metres are covered or the graph ends.
    pub fn straightest_route(&self, start: usize, length: f64) -> Vec<usize> {
        let end_heading = |i: usize| {
            let c = &self.lanes[i].centerline;
            c.heading_at(c.length())
        };
        let mut route = vec![start];
        let mut covered = self.lanes[start].centerline.length();
        while covered < length {
            let last = *route.last().unwrap();
            let turn = |j: usize| wrap_angle(end_heading(j) - end_heading(last)).abs();
            let next = self.lanes[last]
                .successors
                .iter()
                .copied()
                .filter(|j| !route.contains(j))
                .min_by(|&a, &b| turn(a).total_cmp(&turn(b)).then(a.cmp(&b)));
            match next {
                Some(j) => {
                    covered += self.lanes[j].centerline.length();
                    route.push(j);
                }
                None => break,
            }
        }
        route
    }

    /// The lane best matching a pose: inside its polygon (or nearest), heading aligned.
    pub fn match_lane(&self, p: Vec2, yaw: f64) -> Option<usize> {
        self.lanes
            .iter()
            .enumerate()
            .filter_map(|(i, l)| {
                let pr = l.centerline.project(p);
                let dyaw = wrap_angle(l.centerline.heading_at(pr.s) - yaw).abs();
                let inside = pr.d.abs() <= l.width / 2.0 + 0.5;
                (inside && dyaw < 1.0).then_some((i, pr.d.abs() + 2.0 * dyaw))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }
}

/// The ego's physical state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EgoState {
    /// Centre of the footprint [m] (the planner converts to its own reference point).
    pub x: f64,
    pub y: f64,
    /// Heading [rad].
    pub yaw: f64,
    /// Speed [m/s].
    pub v: f64,
    /// Front-wheel steering angle [rad].
    pub steer: f64,
}

impl EgoState {
    pub fn pos(&self) -> Vec2 {
        Vec2::new(self.x, self.y)
    }
    pub fn heading(&self) -> Vec2 {
        heading(self.yaw)
    }
}

/// The place part of a goal region.
#[derive(Debug, Clone, PartialEq)]
pub enum GoalShape {
    Circle { center: Vec2, radius: f64 },
    Polygon(Polygon),
}

impl GoalShape {
    pub fn contains(&self, p: Vec2) -> bool {
        match self {
            GoalShape::Circle { center, radius } => (p - center).norm() <= *radius,
            GoalShape::Polygon(poly) => poly.contains(p),
        }
    }

    /// A representative point (circle centre, polygon vertex mean).
    pub fn center(&self) -> Vec2 {
        match self {
            GoalShape::Circle { center, .. } => *center,
            GoalShape::Polygon(poly) => {
                poly.points.iter().fold(Vec2::zeros(), |a, p| a + p) / poly.points.len().max(1) as f64
            }
        }
    }
}

/// A goal region, as in CommonRoad: the footprint centre inside one of the shapes (or on one of
/// the lanes), and, where given, time, speed and heading within their closed intervals.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    pub shapes: Vec<GoalShape>,
    /// Goal lanes (indices into `Map::lanes`); their polygons are among `shapes`.
    pub lanes: Vec<usize>,
    /// Time window [s].
    pub time: Option<[f64; 2]>,
    /// Speed window [m/s].
    pub speed: Option<[f64; 2]>,
    /// Heading window [rad], taken modulo 2 pi.
    pub yaw: Option<[f64; 2]>,
}

impl Goal {
    /// A representative goal point: the mean of the shapes' centres.
    pub fn center(&self) -> Vec2 {
        self.shapes.iter().fold(Vec2::zeros(), |a, s| a + s.center()) / self.shapes.len().max(1) as f64
    }

    /// Whether the place part holds (position only; a goal without shapes is anywhere).
    pub fn contains(&self, p: Vec2) -> bool {
        self.shapes.is_empty() || self.shapes.iter().any(|s| s.contains(p))
    }

    /// Whether a state at time `t` satisfies every part of the goal (time with a 1e-6 s slack).
    pub fn reached(&self, t: f64, p: Vec2, yaw: f64, v: f64) -> bool {
        let within = |w: Option<[f64; 2]>, x: f64, eps: f64| w.is_none_or(|[a, b]| x >= a - eps && x <= b + eps);
        let yaw_ok = self.yaw.is_none_or(|[a, b]| {
            // Shift yaw by whole turns into [a, a + 2 pi) and test against the window.
            let y = a + (yaw - a).rem_euclid(std::f64::consts::TAU);
            y <= b + 1e-9 || (b - a) >= std::f64::consts::TAU
        });
        self.contains(p) && within(self.time, t, 1e-6) && within(self.speed, v, 1e-9) && yaw_ok
    }
}

/// The ego vehicle with its task.
#[derive(Debug, Clone, PartialEq)]
pub struct Ego {
    pub state: EgoState,
    pub length: f64,
    pub width: f64,
    pub wheelbase: f64,
    /// Distance from the footprint centre back to the rear axle, the model's reference point [m]
    /// (half the wheelbase unless the vehicle says otherwise, e.g. CommonRoad's parameter b).
    pub rear_offset: f64,
    /// The vehicle's own steering-angle and steering-rate limits [rad, rad/s]; the planner uses
    /// the smaller of these and the config's.
    pub max_steer: Option<f64>,
    pub max_steer_rate: Option<f64>,
    /// Desired cruise speed [m/s].
    pub desired_speed: f64,
    /// Route as lane indices, in order (empty when the scenario has no map).
    pub route: Vec<usize>,
    /// Reference path along the route (or straight ahead without a map).
    pub reference: Polyline,
    pub goal: Option<Goal>,
    /// Where along `reference` the goal is [m] (see [`crate::io::scenario::goal_station`]).
    pub goal_station: Option<f64>,
}

impl Ego {
    /// The speed to drive at time `t` from station `s` along the reference: for a goal with a
    /// place and a time window, the speed that arrives at the goal in the middle of the window
    /// (at least [`Ego::MIN_GOAL_SPEED`]); otherwise, or once at the goal, the desired speed.
    pub fn speed_target(&self, t: f64, s: f64) -> f64 {
        let (Some(station), Some([t0, t1])) = (self.goal_station, self.goal.as_ref().and_then(|g| g.time)) else {
            return self.desired_speed;
        };
        let remaining = station - s;
        if remaining <= 0.0 {
            return self.desired_speed;
        }
        // Late (or nearly): as fast as the planner allows.
        let left = ((t0 + t1) / 2.0 - t).max(0.5);
        (remaining / left).max(Self::MIN_GOAL_SPEED)
    }

    /// Lowest speed target towards a goal [m/s].
    pub const MIN_GOAL_SPEED: f64 = 0.5;
}

/// A complete, validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    /// Time step of simulation and planning [s].
    pub dt: f64,
    /// Duration of the scenario [s].
    pub duration: f64,
    pub map: Map,
    pub agents: Vec<Agent>,
    pub ego: Ego,
    /// The recorded vehicle the task was cut from, when the scenario keeps it (not traffic; the
    /// progress reference).
    pub logged_ego: Option<Agent>,
    /// Where the scenario came from, when it came from CommonRoad (for solution export).
    pub commonroad: Option<CommonRoadInfo>,
}

/// The CommonRoad identity of a scenario: what a solution file must name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommonRoadInfo {
    /// Scenario id, e.g. `USA_US101-3_1_T-1`.
    pub benchmark_id: String,
    /// Format version, `2018b` or `2020a`.
    pub version: String,
    pub planning_problem_id: i64,
    /// The time step that scenario time 0 corresponds to.
    pub initial_time_step: i64,
}
