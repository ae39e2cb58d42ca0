//! What the planner needs to know about its route, precomputed once per scenario: along the
//! reference path at 1 m stations, the drivable extents to the left and right of it and the
//! speed allowed by its curvature.

use serde::Serialize;

use crate::geometry::{left_normal, wrap_angle, Polyline, Vec2};
use crate::scene::Map;

/// Station spacing [m].
const STEP: f64 = 1.0;
/// How far the drivable extents are searched [m].
const REACH: f64 = 15.0;
/// How far inside the reference's end its last extents are taken [m].
const END_INSET: f64 = 0.05;

/// The route profile.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RouteProfile {
    #[serde(skip)]
    pub reference: Polyline,
    /// Drivable extent left (+) and right (-) of the reference at each station [m], as offsets.
    pub left: Vec<f64>,
    pub right: Vec<f64>,
    /// Speed cap from curvature at each station [m/s].
    pub speed_cap: Vec<f64>,
    /// Speed cap from the speed limits at each station (lowered ahead of a lower limit) [m/s].
    pub limit_cap: Vec<f64>,
    /// Whether the road ends where the reference does: the corridor closes there and the speed
    /// falls to a stop (where [`crate::plan::Problem::road_closed`]).
    pub road_ends: bool,
    /// Speed cap from stopping at the road's end at each station (infinite where the road goes
    /// on) [m/s].
    pub end_cap: Vec<f64>,
}

/// Where a point projects onto the route.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoutePoint {
    pub s: f64,
    pub point: Vec2,
    pub tangent: Vec2,
    pub normal: Vec2,
    pub heading: f64,
    /// Lateral offset of the projected point [m].
    pub offset: f64,
    /// Whether the foot lies inside a segment (where the station follows the point along the
    /// tangent); at a vertex it does not move.
    pub interior: bool,
}

impl RouteProfile {
    /// Profiles `reference` on `map` (without a map the extents are unbounded).
    /// The speed cap falls towards a curve ahead, towards a lower speed limit ahead (`limits`:
    /// station from which each holds, and the limit), and to a stop where the road ends with the
    /// reference (`road_ends`), with deceleration `curve_decel`.
    pub fn new(
        map: &Map,
        reference: &Polyline,
        limits: &[(f64, f64)],
        road_ends: bool,
        comfort_lat_accel: f64,
        curve_decel: f64,
    ) -> RouteProfile {
        let n = (reference.length() / STEP).ceil() as usize + 1;
        let (mut left, mut right, mut speed_cap, mut limit_cap) =
            (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for k in 0..n {
            let s = (k as f64 * STEP).min(reference.length());
            // The last station a little inside the reference: where the map ends with it, its
            // very end lies on the drivable area's edge, and the extents found there (none) would
            // hold beyond the end as a wall.
            let inside = s.min(reference.length() - END_INSET).max(0.0);
            let p = reference.point_at(inside);
            let nrm = left_normal(reference.tangent_at(inside));
            if map.is_empty() {
                left.push(f64::INFINITY);
                right.push(f64::NEG_INFINITY);
            } else {
                left.push(extent(map, p, nrm));
                right.push(-extent(map, p, -nrm));
            }
            let window = 3.0;
            let (a, b) = ((s - window).max(0.0), (s + window).min(reference.length()));
            let turn = wrap_angle(reference.heading_at(b) - reference.heading_at(a)).abs();
            let kappa = if b > a { turn / (b - a) } else { 0.0 };
            speed_cap.push(if kappa > 1e-6 { (comfort_lat_accel / kappa).sqrt() } else { f64::INFINITY });
            limit_cap.push(crate::scene::limit_at(limits, s).unwrap_or(f64::INFINITY));
        }
        // Where the road ends with the route: a stop there, kept apart so that a goal before the
        // end can lift it.
        let mut end_cap = vec![f64::INFINITY; n];
        if road_ends {
            if let Some(last) = end_cap.last_mut() {
                *last = 0.0;
            }
        }
        // Backwards: a cap that can still be reached from here with the comfortable deceleration.
        for cap in [&mut speed_cap, &mut limit_cap, &mut end_cap] {
            for k in (0..cap.len().saturating_sub(1)).rev() {
                let reachable = (cap[k + 1] * cap[k + 1] + 2.0 * curve_decel * STEP).sqrt();
                cap[k] = cap[k].min(reachable);
            }
        }
        RouteProfile { reference: reference.clone(), left, right, speed_cap, limit_cap, road_ends, end_cap }
    }

    /// The profile value at `s` (linear between stations, the last value beyond) and its slope.
    fn at(values: &[f64], s: f64) -> (f64, f64) {
        let Some(&last) = values.last() else { return (f64::INFINITY, 0.0) };
        let k = (s / STEP).floor().max(0.0) as usize;
        if k + 1 >= values.len() {
            return (last, 0.0);
        }
        let w = (s / STEP - k as f64).max(0.0);
        let (a, b) = (values[k], values[k + 1]);
        if a.is_infinite() || b.is_infinite() {
            return (a, 0.0);
        }
        (a * (1.0 - w) + b * w, if s >= 0.0 { (b - a) / STEP } else { 0.0 })
    }

    /// Drivable extents (left, right offsets) at station `s`.
    pub fn extents(&self, s: f64) -> (f64, f64) {
        (Self::at(&self.left, s).0, Self::at(&self.right, s).0)
    }

    /// Drivable extents at station `s` with their slopes: ((left, d left/ds), (right, d right/ds)).
    pub fn extents_slope(&self, s: f64) -> ((f64, f64), (f64, f64)) {
        (Self::at(&self.left, s), Self::at(&self.right, s))
    }

    /// Speed cap at station `s` (already lowered before a curve, see [`RouteProfile::new`]), with
    /// the stop at the road's end where `road_closed`.
    pub fn speed_cap(&self, s: f64, road_closed: bool) -> f64 {
        self.speed_cap_slope(s, road_closed).0
    }

    /// The speed cap at `s` and its slope (the stop at the road's end included where
    /// `road_closed`).
    pub fn speed_cap_slope(&self, s: f64, road_closed: bool) -> (f64, f64) {
        let curves = Self::at(&self.speed_cap, s);
        if !road_closed {
            return curves;
        }
        let end = Self::at(&self.end_cap, s);
        if end.0 < curves.0 {
            end
        } else {
            curves
        }
    }

    /// The speed limits' cap at `s` (lowered ahead of a lower limit) and its slope.
    pub fn limit_cap_slope(&self, s: f64) -> (f64, f64) {
        Self::at(&self.limit_cap, s)
    }

    /// Projects `p` onto the reference.
    pub fn project(&self, p: Vec2) -> RoutePoint {
        self.route_point(self.reference.project(p))
    }

    /// Projects `p` onto the reference within `reach` of station `s` (a point near one already
    /// projected, e.g. a footprint corner near its centre).
    pub fn project_near(&self, p: Vec2, s: f64, reach: f64) -> RoutePoint {
        self.route_point(self.reference.project_within(p, s - reach, s + reach))
    }

    fn route_point(&self, pr: crate::geometry::Projection) -> RoutePoint {
        let tangent = self.reference.tangent_at(pr.s);
        RoutePoint {
            s: pr.s,
            point: pr.foot,
            tangent,
            normal: left_normal(tangent),
            heading: tangent.y.atan2(tangent.x),
            offset: pr.d,
            interior: pr.interior,
        }
    }
}

/// Distance from `p` along unit `dir` to the edge of the drivable area (0 if `p` is off-road).
fn extent(map: &Map, p: Vec2, dir: Vec2) -> f64 {
    if !map.is_drivable(p) {
        return 0.0;
    }
    let mut t = 0.0;
    while t < REACH && map.is_drivable(p + dir * (t + 1.0)) {
        t += 1.0;
    }
    if t >= REACH {
        return REACH;
    }
    // The edge lies in (t, t + 1]: bisect.
    let (mut lo, mut hi) = (t, t + 1.0);
    for _ in 0..6 {
        let mid = (lo + hi) / 2.0;
        if map.is_drivable(p + dir * mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}
