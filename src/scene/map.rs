//! The road map: lanes with their graph links and neighbours, the drivable area, crosswalks.

use crate::geometry::{wrap_angle, Polygon, Polyline, Vec2};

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
    /// The lane's own speed limit [m/s] (see [`crate::scene::Ego::speed_limits`] for lanes
    /// without one).
    pub speed_limit: Option<f64>,
}

/// The road map.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Map {
    pub lanes: Vec<Lane>,
    /// Extra drivable polygons beyond the lanes (the drivable area is the union of both).
    pub drivable_extra: Vec<Polygon>,
    /// Areas inside the road that are not drivable (buildings, medians, road boundaries the
    /// scenario marks as obstacles); they are cut out of the drivable area.
    pub blocked: Vec<Polygon>,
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
        self.drivable_polygons().any(|poly| poly.contains(p)) && !self.blocked.iter().any(|b| b.contains(p))
    }

    pub fn is_empty(&self) -> bool {
        self.lanes.is_empty() && self.drivable_extra.is_empty()
    }

    /// The lane best matching a pose (the first of [`Map::matching_lanes`]).
    pub fn match_lane(&self, p: Vec2, yaw: f64) -> Option<usize> {
        self.matching_lanes(p, yaw).first().copied()
    }

    /// The lanes a pose lies on, best first: within half the lane's width (+ 0.5 m) of its
    /// centreline and heading within 1 rad of it, ranked by distance + 2 m/rad x heading error.
    /// The distance is to the nearest centreline point, so a lane that only continues the line
    /// of the one the pose is on (further ahead or behind) does not match. Ties keep lane order.
    pub fn matching_lanes(&self, p: Vec2, yaw: f64) -> Vec<usize> {
        let mut ranked: Vec<(usize, f64)> = self
            .lanes
            .iter()
            .enumerate()
            .filter_map(|(i, l)| {
                let pr = l.centerline.project(p);
                let dyaw = wrap_angle(l.centerline.heading_at(pr.s) - yaw).abs();
                let dist = (pr.foot - p).norm();
                (dist <= l.width / 2.0 + 0.5 && dyaw < 1.0).then_some((i, dist + 2.0 * dyaw))
            })
            .collect();
        ranked.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        ranked.into_iter().map(|(i, _)| i).collect()
    }
}
