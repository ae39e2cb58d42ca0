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
        let yaw_ok = self.yaw.is_none_or(|[a, b]| {
            // Shift yaw by whole turns into [a, a + 2 pi) and test against the window.
            let y = a + (yaw - a).rem_euclid(std::f64::consts::TAU);
            y <= b + 1e-9 || (b - a) >= std::f64::consts::TAU
        });
        self.contains(p) && within(self.time, t, 1e-6) && within(self.speed, v, 1e-9) && yaw_ok
    }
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
