//! Goal regions, as CommonRoad defines them.

use crate::geometry::{Polygon, Vec2};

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

    /// Distance from `p` to the shape (0 inside).
    pub fn distance(&self, p: Vec2) -> f64 {
        match self {
            GoalShape::Circle { center, radius } => ((p - center).norm() - radius).max(0.0),
            GoalShape::Polygon(poly) if poly.contains(p) => 0.0,
            GoalShape::Polygon(poly) => {
                let pts = poly.points();
                (0..pts.len())
                    .map(|i| segment_distance(p, pts[i], pts[(i + 1) % pts.len()]))
                    .fold(f64::INFINITY, f64::min)
            }
        }
    }

    /// A representative point (circle centre, polygon vertex mean).
    pub fn center(&self) -> Vec2 {
        match self {
            GoalShape::Circle { center, .. } => *center,
            GoalShape::Polygon(poly) => {
                let pts = poly.points();
                pts.iter().fold(Vec2::zeros(), |a, p| a + p) / pts.len().max(1) as f64
            }
        }
    }
}

/// One goal state, as in CommonRoad: the footprint centre inside one of the shapes (or on one of
/// the lanes), and, where given, time, speed and heading within their closed intervals.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalState {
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

impl GoalState {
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
        self.contains(p) && within(self.time, t, 1e-6) && within(self.speed, v, 1e-9) && self.heading_miss(yaw) == 0.0
    }

    /// How far a state at time `t` is from each part of the goal (see [`GoalGap`]).
    pub fn gap(&self, t: f64, p: Vec2, yaw: f64, v: f64) -> GoalGap {
        let outside = |w: Option<[f64; 2]>, x: f64, eps: f64| {
            w.map_or(0.0, |[a, b]| {
                if x < a - eps {
                    x - a
                } else if x > b + eps {
                    x - b
                } else {
                    0.0
                }
            })
        };
        let place = if self.contains(p) {
            0.0
        } else {
            self.shapes.iter().map(|s| s.distance(p)).fold(f64::INFINITY, f64::min)
        };
        GoalGap {
            place,
            time: outside(self.time, t, 1e-6),
            speed: outside(self.speed, v, 1e-9),
            heading: self.heading_miss(yaw),
        }
    }

    /// How far `yaw` lies outside the heading window [rad] (0 inside or without a window).
    fn heading_miss(&self, yaw: f64) -> f64 {
        let Some([a, b]) = self.yaw else { return 0.0 };
        if (b - a) >= std::f64::consts::TAU {
            return 0.0;
        }
        // Shift yaw by whole turns into [a, a + 2 pi) and test against the window.
        let y = a + (yaw - a).rem_euclid(std::f64::consts::TAU);
        if y <= b + 1e-9 {
            0.0
        } else {
            (y - b).min(a + std::f64::consts::TAU - y)
        }
    }
}

/// How far a state is from each part of a goal state: the distance to its place [m], and how far
/// the time [s], speed [m/s] and heading [rad] lie outside their windows (signed for time and
/// speed: negative before or below the window); 0 where that part holds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct GoalGap {
    pub place: f64,
    pub time: f64,
    pub speed: f64,
    pub heading: f64,
}

impl GoalGap {
    fn parts(&self) -> [(&'static str, f64); 4] {
        [("place", self.place), ("time", self.time), ("speed", self.speed), ("heading", self.heading)]
    }

    /// The parts that do not hold, by name.
    pub fn failed(&self) -> Vec<&'static str> {
        self.parts().into_iter().filter(|(_, v)| *v != 0.0).map(|(n, _)| n).collect()
    }

    /// How many parts do not hold.
    pub fn failed_count(&self) -> usize {
        self.parts().iter().filter(|(_, v)| *v != 0.0).count()
    }
}

/// Distance from `p` to the segment `a`-`b`.
fn segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f64 {
    let d = b - a;
    let l2 = d.norm_squared();
    let t = if l2 > 0.0 { ((p - a).dot(&d) / l2).clamp(0.0, 1.0) } else { 0.0 };
    (p - (a + d * t)).norm()
}

/// A goal region: one or several goal states; reaching any one of them reaches the goal.
#[derive(Debug, Clone, PartialEq)]
pub struct Goal {
    pub states: Vec<GoalState>,
}

impl Goal {
    /// Whether a state at time `t` satisfies one of the goal states.
    pub fn reached(&self, t: f64, p: Vec2, yaw: f64, v: f64) -> bool {
        self.states.iter().any(|g| g.reached(t, p, yaw, v))
    }

    /// The latest end of the goal states' time windows [s] (None if one has no window).
    pub fn time_end(&self) -> Option<f64> {
        self.states.iter().map(|g| g.time.map(|w| w[1])).try_fold(f64::NEG_INFINITY, |m, e| e.map(|e| m.max(e)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::v2;
    use crate::rng::{unit, Rng};

    fn goal() -> GoalState {
        let square = Polygon::new(vec![v2(0.0, 0.0), v2(4.0, 0.0), v2(4.0, 2.0), v2(0.0, 2.0)]);
        GoalState {
            shapes: vec![GoalShape::Polygon(square), GoalShape::Circle { center: v2(10.0, 0.0), radius: 1.0 }],
            lanes: vec![],
            time: Some([2.0, 3.0]),
            speed: Some([5.0, 8.0]),
            // A window across the +-pi seam: [3, 3.5] rad, i.e. up to -2.78 rad.
            yaw: Some([3.0, 3.5]),
        }
    }

    #[test]
    fn gaps_measure_each_part_of_the_goal() {
        let g = goal();
        let gap = g.gap(1.5, v2(2.0, 5.0), 3.2, 9.0);
        assert!((gap.place - 3.0).abs() < 1e-12, "{gap:?}");
        assert!((gap.time + 0.5).abs() < 1e-12 && (gap.speed - 1.0).abs() < 1e-12 && gap.heading == 0.0, "{gap:?}");
        assert_eq!(gap.failed(), vec!["place", "time", "speed"]);
        // Inside the circle, late, slow, and 0.2 rad short of the window's start.
        let gap = g.gap(3.5, v2(10.5, 0.0), 2.8, 4.0);
        assert_eq!(gap.place, 0.0);
        assert!((gap.time - 0.5).abs() < 1e-12 && (gap.speed + 1.0).abs() < 1e-12, "{gap:?}");
        assert!((gap.heading - 0.2).abs() < 1e-9, "{gap:?}");
        // -2.9 rad is 3.383 rad: inside the window across the seam.
        assert_eq!(g.gap(2.5, v2(1.0, 1.0), -2.9, 6.0), GoalGap::default());
    }

    #[test]
    fn a_state_reaches_the_goal_exactly_when_no_part_fails() {
        let g = goal();
        let mut rng = Rng::new(7);
        let mut reached = 0;
        for _ in 0..20_000 {
            let mut r = || unit(rng.next_u64());
            let (t, p) = (1.5 + 2.0 * r(), v2(-1.0 + 13.0 * r(), -1.5 + 4.0 * r()));
            let (yaw, v) = (-4.0 + 8.0 * r(), 4.0 + 5.0 * r());
            let ok = g.reached(t, p, yaw, v);
            assert_eq!(ok, g.gap(t, p, yaw, v).failed().is_empty(), "t {t} p {p:?} yaw {yaw} v {v}");
            reached += ok as usize;
        }
        assert!(reached > 50, "{reached}");
    }
}
