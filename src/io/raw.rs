//! The scenario document as written (TOML, or built by the CommonRoad importer): serde structs
//! that [`super::build`] validates into a [`crate::scene::Scenario`], and small helpers shared by
//! the builders.

use serde::{Deserialize, Serialize};

use crate::error::InputError;
use crate::geometry::{v2, Polyline, Vec2};
use crate::scene::{AgentClass, CommonRoadInfo};
use crate::source::Source;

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
    /// Further egos (a CommonRoad file's other planning problems).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub others: Vec<RawOtherEgo>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub commonroad: Option<CommonRoadInfo>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawOtherEgo {
    pub planning_problem_id: i64,
    pub ego: RawEgo,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub logged_ego: Option<RawAgent>,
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
    /// Non-drivable areas inside the road (cut out of the drivable area).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub blocked: Vec<RawPolygon>,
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
    /// The lane's speed limit [m/s] (none: the limit of the lane before it on a route holds).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_limit: Option<f64>,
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

#[derive(Debug, Deserialize, Serialize, Clone, Default)]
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
    /// The box at this state where it differs from the agent's (an occupancy of a set-based
    /// prediction grows with time) [m].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub width: Option<f64>,
    /// The exact shapes the box at this state covers (an occupancy's convex polygons, world
    /// coordinates [m]): the collision metric tests these, as CommonRoad's checker does.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shapes: Vec<Vec<[f64; 2]>>,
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
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_accel_power: Option<f64>,
    pub desired_speed: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub route: Option<Vec<String>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<RawGoal>,
    /// Alternative goal states (any one reached reaches the goal); instead of `goal`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub goals: Vec<RawGoal>,
    /// When the ego's task starts [s] (default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<f64>,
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

pub(crate) fn points(pts: &[[f64; 2]]) -> Vec<Vec2> {
    pts.iter().map(|p| v2(p[0], p[1])).collect()
}

pub(crate) fn polyline(src: &Source, path: &str, pts: &[[f64; 2]]) -> Result<Polyline, InputError> {
    Polyline::new(points(pts)).ok_or_else(|| src.error(path, "expected a polyline of at least 2 distinct points"))
}

pub(crate) fn positive(src: &Source, path: &str, v: f64) -> Result<f64, InputError> {
    if v > 0.0 {
        Ok(v)
    } else {
        Err(src.error(path, format!("expected a positive number, found {v}")))
    }
}
