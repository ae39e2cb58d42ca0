//! Footprint contact between the ego and agents, with parry2d: oriented boxes (and the convex
//! polygons of an occupancy), their distance (0 when they touch or overlap) and a
//! constant-velocity time to collision.

use parry2d_f64::math::{Pose, Vector as PVec};
use parry2d_f64::query;
use parry2d_f64::shape::{ConvexPolygon, Cuboid};

use crate::geometry::Vec2;

/// An oriented box: centre, heading, length, width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Box2 {
    pub c: Vec2,
    pub yaw: f64,
    pub length: f64,
    pub width: f64,
}

impl Box2 {
    fn parts(&self) -> (Pose, Cuboid) {
        (
            Pose::new(PVec::new(self.c.x, self.c.y), self.yaw),
            Cuboid::new(PVec::new(self.length / 2.0, self.width / 2.0)),
        )
    }
}

/// Distance between two boxes (0 when they overlap).
pub fn distance(a: &Box2, b: &Box2) -> f64 {
    let (pa, sa) = a.parts();
    let (pb, sb) = b.parts();
    query::distance(&pa, &sa, &pb, &sb).map(|d| d.distance).unwrap_or(f64::INFINITY)
}

/// True when two boxes overlap.
pub fn overlaps(a: &Box2, b: &Box2) -> bool {
    let (pa, sa) = a.parts();
    let (pb, sb) = b.parts();
    query::intersection_test(&pa, &sa, &pb, &sb).map(|i| i.intersecting).unwrap_or(false)
}

/// The unit normal of the contact between two boxes, out of `a` towards `b` (the direction of
/// least penetration where they overlap, of the nearest points where they are apart by up to
/// `reach`); `None` farther apart, or where parry's query fails.
pub fn contact_normal(a: &Box2, b: &Box2, reach: f64) -> Option<Vec2> {
    let (pa, sa) = a.parts();
    let (pb, sb) = b.parts();
    let c = query::contact(&pa, &sa, &pb, &sb, reach).ok()??;
    Vec2::new(c.normal1.x, c.normal1.y).try_normalize(1e-12)
}

/// A convex polygon (its hull) in the world frame; `None` when it encloses no area.
fn convex(points: &[Vec2]) -> Option<ConvexPolygon> {
    ConvexPolygon::from_convex_hull(&points.iter().map(|p| PVec::new(p.x, p.y)).collect::<Vec<_>>())
}

/// Distance between a box and a convex polygon (0 when they overlap; infinity for a polygon
/// without area), and whether they overlap: the polygon is built once for both queries.
pub fn polygon_contact(a: &Box2, polygon: &[Vec2]) -> (f64, bool) {
    let (pa, sa) = a.parts();
    let Some(sb) = convex(polygon) else { return (f64::INFINITY, false) };
    let id = Pose::identity();
    let d = query::distance(&pa, &sa, &id, &sb).map(|d| d.distance).unwrap_or(f64::INFINITY);
    let overlap = query::intersection_test(&pa, &sa, &id, &sb).map(|i| i.intersecting).unwrap_or(false);
    (d, overlap)
}

/// Time until two boxes moving at constant velocities first touch, searched up to `horizon`
/// seconds in steps of `step` (0 if they touch now, `None` if not within the horizon).
pub fn time_to_collision(a: &Box2, va: Vec2, b: &Box2, vb: Vec2, horizon: f64, step: f64) -> Option<f64> {
    let n = (horizon / step).ceil() as usize;
    (0..=n).map(|k| k as f64 * step).find(|&t| {
        let a_t = Box2 { c: a.c + va * t, ..*a };
        let b_t = Box2 { c: b.c + vb * t, ..*b };
        overlaps(&a_t, &b_t)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::v2;

    #[test]
    fn box_distance_overlap_and_ttc() {
        let a = Box2 { c: v2(0.0, 0.0), yaw: 0.0, length: 4.0, width: 2.0 };
        let b = Box2 { c: v2(10.0, 0.0), yaw: 0.0, length: 4.0, width: 2.0 };
        assert!((distance(&a, &b) - 6.0).abs() < 1e-9);
        assert!(!overlaps(&a, &b));
        let c = Box2 { c: v2(3.0, 0.5), yaw: 0.5, ..b };
        assert!(overlaps(&a, &c) && distance(&a, &c) == 0.0);
        // Closing at 3 m/s over a 6 m gap: contact after 2 s.
        let t = time_to_collision(&a, v2(3.0, 0.0), &b, v2(0.0, 0.0), 5.0, 0.05).unwrap();
        assert!((t - 2.0).abs() < 0.051, "{t}");
        assert!(time_to_collision(&a, v2(0.0, 0.0), &b, v2(1.0, 0.0), 5.0, 0.05).is_none());
        // A triangle 1 m beyond the box's front, and one cutting its corner.
        let tri = [v2(3.0, 0.0), v2(5.0, -1.0), v2(5.0, 1.0)];
        let (d, overlap) = polygon_contact(&a, &tri);
        assert!((d - 1.0).abs() < 1e-9 && !overlap);
        let corner = [v2(1.5, 0.5), v2(3.0, 0.5), v2(3.0, 2.0)];
        assert_eq!(polygon_contact(&a, &corner), (0.0, true));
        // A box inside the triangle's bounding box but outside the triangle itself.
        let d = Box2 { c: v2(3.3, 0.8), yaw: 0.0, length: 0.2, width: 0.2 };
        let (dist, overlap) = polygon_contact(&d, &tri);
        assert!(!overlap && dist > 0.3);
    }
}
