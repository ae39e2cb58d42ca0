//! Visibility-scoped evaluation on RiskBench states: which actor-frames the ego's front camera
//! could see, so that only those enter the metrics (the paper's visibility adapter, evaluation
//! only; scores are still computed from every observation).
//!
//! At each frame, rays are cast from the ego (the origin of the ego frame) over the camera's
//! field of view (`risk.fov`, centred ahead), `risk.rays` per 2 pi, each stopping at the first
//! occluding actor box or at `risk.max_range`. Actors occlude with their box (the recording's, or
//! the estimated car box of [`super::boxes`]); pedestrians and bicycles do not occlude (a state
//! file names no classes, so there every actor occludes); a box that contains the ego does not
//! occlude (it is the ego's own, or a collision). The ray endpoints and the ego make the visibility
//! polygon, exact (star-shaped) or convex (`risk.visibility`). An actor is visible when a ray meets
//! its box first or its centre lies inside the polygon.

use std::collections::BTreeMap;

use parry2d_f64::math::{Pose, Vector as PVec};
use parry2d_f64::query::{Ray, RayCast};
use parry2d_f64::shape::Cuboid;

use crate::config::{RiskParams, VisibilityShape};
use crate::contact::Box2;
use crate::geometry::{box_corners, cross, v2, wrap_angle, Polygon, Vec2};
use crate::hull::convex_hull;

use super::boxes::actor_box;
use super::states::States;
use super::tracks::tracks;

/// Per frame of a scenario (in `States::frames` order), per actor (same order): visible or not.
pub type Mask = Vec<Vec<bool>>;

/// An occluder: its box, its angular interval seen from the ego (centre, half-width) and index.
struct Occluder {
    pose: Pose,
    cuboid: Cuboid,
    angle: f64,
    half_span: f64,
    actor: usize,
}

fn occluder(b: &Box2, actor: usize) -> Option<Occluder> {
    let corners = box_corners(b.c, b.yaw, b.length, b.width);
    let local = |p: Vec2| {
        let d = p - b.c;
        let (c, s) = (b.yaw.cos(), b.yaw.sin());
        v2(c * d.x + s * d.y, -s * d.x + c * d.y)
    };
    let o = local(Vec2::zeros());
    if o.x.abs() <= b.length / 2.0 && o.y.abs() <= b.width / 2.0 {
        return None;
    }
    let angle = b.c.y.atan2(b.c.x);
    let half_span = corners.iter().map(|p| wrap_angle(p.y.atan2(p.x) - angle).abs()).fold(0.0, f64::max);
    Some(Occluder {
        pose: Pose::new(PVec::new(b.c.x, b.c.y), b.yaw),
        cuboid: Cuboid::new(PVec::new(b.length / 2.0, b.width / 2.0)),
        angle,
        half_span,
        actor,
    })
}

/// The ego's camera: its ray directions and the polygon of a view that nothing blocks.
pub struct Camera {
    dirs: Vec<Vec2>,
    angles: Vec<f64>,
    range: f64,
    shape: VisibilityShape,
    /// Whether the ego (the apex of the field of view) is a polygon vertex.
    apex: bool,
    open: Region,
}

/// A visibility polygon, ready for point queries.
enum Region {
    Exact(Polygon),
    /// Hull vertices, counter-clockwise.
    Convex(Vec<Vec2>),
}

impl Region {
    fn new(shape: VisibilityShape, points: Vec<Vec2>) -> Region {
        match shape {
            VisibilityShape::Exact => Region::Exact(Polygon::new(points)),
            VisibilityShape::Convex => Region::Convex(convex_hull(points)),
        }
    }

    fn contains(&self, c: Vec2) -> bool {
        match self {
            Region::Exact(p) => p.contains(c),
            Region::Convex(h) => {
                h.len() >= 3 && (0..h.len()).all(|i| cross(h[(i + 1) % h.len()] - h[i], c - h[i]) >= 0.0)
            }
        }
    }
}

impl Camera {
    /// The camera of `risk.fov`, `risk.rays` (per 2 pi), `risk.max_range` and `risk.visibility`.
    pub fn new(p: &RiskParams) -> Camera {
        let fov = p.fov.to_radians();
        let n = ((p.rays as f64 * fov / std::f64::consts::TAU).round() as usize).max(2);
        let angles: Vec<f64> = (0..=n).map(|k| -fov / 2.0 + fov * k as f64 / n as f64).collect();
        let dirs: Vec<Vec2> = angles.iter().map(|a| v2(a.cos(), a.sin())).collect();
        let apex = fov < std::f64::consts::TAU - 1e-9;
        let mut cam = Camera {
            dirs,
            angles,
            range: p.max_range,
            shape: p.visibility,
            apex,
            open: Region::Exact(Polygon::new(vec![])),
        };
        cam.open = Region::new(p.visibility, cam.polygon(&vec![p.max_range; cam.dirs.len()]));
        cam
    }

    fn polygon(&self, reach: &[f64]) -> Vec<Vec2> {
        let mut points: Vec<Vec2> = self.dirs.iter().zip(reach).map(|(d, t)| d * *t).collect();
        if self.apex {
            points.push(Vec2::zeros());
        }
        points
    }

    /// Which of `boxes` (with whether each occludes) the ego sees.
    pub fn visible(&self, boxes: &[(Box2, bool)]) -> Vec<bool> {
        let occluders: Vec<Occluder> =
            boxes.iter().enumerate().filter(|(_, (_, occ))| *occ).filter_map(|(i, (b, _))| occluder(b, i)).collect();
        let mut seen = vec![false; boxes.len()];
        let mut reach = vec![self.range; self.dirs.len()];
        let mut blocked = false;
        for ((a, dir), t) in self.angles.iter().zip(&self.dirs).zip(reach.iter_mut()) {
            let ray = Ray::new(PVec::new(0.0, 0.0), PVec::new(dir.x, dir.y));
            let mut hit = None;
            for o in occluders.iter().filter(|o| wrap_angle(a - o.angle).abs() <= o.half_span + 1e-9) {
                if let Some(toi) = o.cuboid.cast_ray(&o.pose, &ray, *t, true) {
                    if toi < *t {
                        (*t, hit) = (toi, Some(o.actor));
                    }
                }
            }
            if let Some(i) = hit {
                seen[i] = true;
                blocked = true;
            }
        }
        let region = blocked.then(|| Region::new(self.shape, self.polygon(&reach)));
        let region = region.as_ref().unwrap_or(&self.open);
        boxes.iter().zip(seen).map(|((b, _), s)| s || region.contains(b.c)).collect()
    }
}

/// The visibility mask of every actor-frame of `states`.
pub fn mask(states: &States, p: &RiskParams) -> Mask {
    let camera = Camera::new(p);
    tracks(states, p.velocity_window, p.motion_window)
        .iter()
        .map(|(frame, actors)| {
            let boxes: Vec<(Box2, bool)> = actors
                .iter()
                .map(|(id, tr)| {
                    let known = states.observed(*frame, id);
                    let occludes = known.is_none_or(|o| o.class.is_motorized());
                    (actor_box(tr.pos, known.map_or(tr.vel, |o| o.vel), known), occludes)
                })
                .collect();
            camera.visible(&boxes)
        })
        .collect()
}

/// Keeps only the visible actor-frames of `scores` (of `states`, with its `mask`).
pub fn restrict(scores: &mut BTreeMap<i64, BTreeMap<String, f64>>, states: &States, mask: &Mask) {
    for ((frame, actors), vis) in states.frames.iter().zip(mask) {
        if let Some(row) = scores.get_mut(frame) {
            for ((id, _), v) in actors.iter().zip(vis) {
                if !v {
                    row.remove(id);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_inner_points() {
        let pts = vec![v2(0.0, 0.0), v2(1.0, 0.0), v2(0.5, 0.5), v2(1.0, 1.0), v2(0.0, 1.0), v2(0.5, 0.0)];
        let h = convex_hull(pts);
        assert_eq!(h, [v2(0.0, 0.0), v2(1.0, 0.0), v2(1.0, 1.0), v2(0.0, 1.0)]);
        let r = Region::Convex(h);
        assert!(r.contains(v2(0.5, 0.5)) && r.contains(v2(1.0, 0.5)) && !r.contains(v2(1.1, 0.5)));
    }

    fn car(x: f64, y: f64) -> Box2 {
        Box2 { c: v2(x, y), yaw: 0.0, length: 4.5, width: 1.8 }
    }

    fn params(shape: VisibilityShape) -> RiskParams {
        RiskParams { visibility: shape, fov: 120.0, max_range: 50.0, rays: 720, ..RiskParams::default() }
    }

    #[test]
    fn a_car_hides_the_car_behind_it_in_the_exact_polygon() {
        let boxes = [(car(10.0, 0.0), true), (car(25.0, 0.0), true), (car(25.0, 8.0), true)];
        assert_eq!(Camera::new(&params(VisibilityShape::Exact)).visible(&boxes), [true, false, true]);
        // The convex hull fills the shadow (the paper's polygon).
        assert_eq!(Camera::new(&params(VisibilityShape::Convex)).visible(&boxes), [true, true, true]);
        // A pedestrian in front does not occlude.
        let walker = Box2 { c: v2(10.0, 0.0), yaw: 0.0, length: 0.5, width: 0.5 };
        assert_eq!(
            Camera::new(&params(VisibilityShape::Exact)).visible(&[(walker, false), (car(25.0, 0.0), true)]),
            [true, true]
        );
    }

    #[test]
    fn the_field_of_view_and_range_bound_what_is_seen() {
        let p = params(VisibilityShape::Convex);
        // Behind, beside (at 90 degrees) and beyond range: not seen; 50 degrees off ahead: seen.
        let boxes = [(car(-20.0, 0.0), true), (car(0.0, 15.0), true), (car(80.0, 0.0), true), (car(20.0, 23.0), true)];
        assert_eq!(Camera::new(&p).visible(&boxes), [false, false, false, true]);
        // A box reaching into range is met by a ray first: seen although its centre is beyond.
        assert_eq!(Camera::new(&p).visible(&[(car(51.5, 0.0), true)]), [true]);
        // A box around the ego does not blind it.
        assert!(
            Camera::new(&params(VisibilityShape::Exact)).visible(&[(car(0.5, 0.0), true), (car(20.0, 0.0), true)])[1]
        );
    }
}
