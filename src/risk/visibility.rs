//! The visibility adapter (evaluation only): from the ego, cast rays uniformly over 2 pi; each
//! stops at the first opaque point (outside the drivable area, or inside a motorized agent;
//! pedestrians and bicycles do not occlude) or at the maximum range. The ray endpoints bound the
//! visibility polygon: the convex hull of them (the paper's choice) or the exact star-shaped one.
//! Actors outside it are not scored in that frame. Rays against agents use parry2d.

use parry2d_f64::math::{Pose, Vector as PVec};
use parry2d_f64::query::{Ray, RayCast};
use parry2d_f64::shape::{ConvexPolygon, Cuboid};

use crate::contact::Box2;
use crate::geometry::{Polygon, Vec2};
use crate::scene::Map;

/// Which polygon the ray endpoints make.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    Convex,
    Exact,
}

/// A visibility region around a viewpoint.
#[derive(Debug, Clone)]
pub struct Visibility {
    pub endpoints: Vec<Vec2>,
    shape: Shape,
    exact: Polygon,
    convex: Option<ConvexPolygon>,
}

/// Distance along `dir` from `origin` to the first point outside the drivable area, up to `range`
/// (a 0.5 m march refined by bisection; 0 when the origin itself is off-road).
fn road_hit(map: &Map, origin: Vec2, dir: Vec2, range: f64) -> f64 {
    if map.is_empty() {
        return range;
    }
    if !map.is_drivable(origin) {
        return 0.0;
    }
    let step = 0.5;
    let mut t = 0.0;
    while t < range {
        let next = (t + step).min(range);
        if !map.is_drivable(origin + dir * next) {
            let (mut lo, mut hi) = (t, next);
            for _ in 0..5 {
                let mid = (lo + hi) / 2.0;
                if map.is_drivable(origin + dir * mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return lo;
        }
        t = next;
    }
    range
}

/// The occluders among agents: motorized ones only (pedestrians and bicycles do not occlude).
pub fn occluders(agents: &[(crate::scene::AgentClass, Box2)]) -> Vec<Box2> {
    agents.iter().filter(|(c, _)| c.is_motorized()).map(|(_, b)| *b).collect()
}

impl Visibility {
    /// Casts `rays` rays from `origin` up to `range` metres against the road edge and `occluders`.
    pub fn new(map: &Map, origin: Vec2, occluders: &[Box2], rays: usize, range: f64, shape: Shape) -> Visibility {
        let boxes: Vec<(Pose, Cuboid)> = occluders
            .iter()
            .map(|b| (Pose::new(PVec::new(b.c.x, b.c.y), b.yaw), Cuboid::new(PVec::new(b.length / 2.0, b.width / 2.0))))
            .collect();
        let endpoints: Vec<Vec2> = (0..rays)
            .map(|k| {
                let a = 2.0 * std::f64::consts::PI * k as f64 / rays as f64;
                let dir = Vec2::new(a.cos(), a.sin());
                let ray = Ray::new(PVec::new(origin.x, origin.y), PVec::new(dir.x, dir.y));
                let mut t = road_hit(map, origin, dir, range);
                for (pose, cuboid) in &boxes {
                    if let Some(hit) = cuboid.cast_ray(pose, &ray, t, true) {
                        t = t.min(hit);
                    }
                }
                origin + dir * t
            })
            .collect();
        let exact = Polygon::new(endpoints.clone());
        // An origin inside an occluder (the ego overlapping an agent) sees nothing: the rays stop
        // at once and their ends enclose no area, which parry cannot take the hull of.
        let convex = (shape == Shape::Convex && exact.area() > 1e-3)
            .then(|| {
                ConvexPolygon::from_convex_hull(&endpoints.iter().map(|p| PVec::new(p.x, p.y)).collect::<Vec<_>>())
            })
            .flatten();
        Visibility { exact, endpoints, shape, convex }
    }

    /// Whether a point is visible.
    pub fn contains(&self, p: Vec2) -> bool {
        match (self.shape, &self.convex) {
            (Shape::Convex, Some(c)) => {
                use parry2d_f64::query::PointQuery;
                c.contains_local_point(PVec::new(p.x, p.y))
            }
            _ => self.exact.contains(p),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::v2;

    fn open_road() -> Map {
        let sc = crate::io::scenario::parse(
            "t.toml",
            r#"name = "t"
duration = 1.0
[[map.lanes]]
id = "a"
centerline = [[-50.0, 0.0], [100.0, 0.0]]
width = 8.0
[ego]
x = 0.0
y = 0.0
yaw = 0.0
v = 0.0
length = 4.5
width = 1.8
wheelbase = 2.7
desired_speed = 5.0
"#,
        )
        .unwrap();
        sc.map
    }

    #[test]
    fn a_truck_hides_what_is_behind_it_a_pedestrian_does_not() {
        let map = open_road();
        let truck = Box2 { c: v2(12.0, 0.0), yaw: 0.0, length: 10.0, width: 2.5 };
        for shape in [Shape::Exact, Shape::Convex] {
            let vis = Visibility::new(&map, v2(0.0, 0.0), &[truck], 720, 60.0, shape);
            // Behind the truck: hidden in the exact polygon.
            if shape == Shape::Exact {
                assert!(!vis.contains(v2(30.0, 0.0)));
            }
            // Beside it and ahead on the road: visible; off the road (beyond the 4 m edge): not.
            assert!(vis.contains(v2(5.0, 3.0)));
            assert!(!vis.contains(v2(5.0, 10.0)));
        }
        // A pedestrian in the same place does not occlude: the car behind it is seen.
        use crate::scene::AgentClass;
        let walker = Box2 { c: v2(12.0, 0.0), yaw: 0.0, length: 0.6, width: 0.6 };
        let vis = Visibility::new(
            &map,
            v2(0.0, 0.0),
            &occluders(&[(AgentClass::Pedestrian, walker)]),
            720,
            60.0,
            Shape::Exact,
        );
        assert!(vis.contains(v2(30.0, 0.0)));
        let vis = Visibility::new(
            &map,
            v2(0.0, 0.0),
            &occluders(&[(AgentClass::Truck, truck), (AgentClass::Pedestrian, walker)]),
            720,
            60.0,
            Shape::Exact,
        );
        assert!(!vis.contains(v2(30.0, 0.0)));
    }
}
