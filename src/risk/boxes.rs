//! Boxes on RiskBench states: the ego's, and each actor's, known from a recording or estimated
//! (state files carry no sizes: a car, 4.5 x 1.8 m, along its relative velocity when it moves).

use crate::contact::Box2;
use crate::geometry::Vec2;

use super::states::Observed;

/// Length and width of the car every unknown actor (and the ego) is taken for [m].
pub const CAR: (f64, f64) = (4.5, 1.8);

/// The ego's box: at the origin of the ego frame, heading +x.
pub fn ego_box() -> Box2 {
    Box2 { c: Vec2::zeros(), yaw: 0.0, length: CAR.0, width: CAR.1 }
}

/// An actor's box at `p`: the recording's when known, else a car along `vel` (ego frame).
pub fn actor_box(p: Vec2, vel: Vec2, known: Option<&Observed>) -> Box2 {
    if let Some(o) = known {
        return Box2 { c: p, yaw: o.yaw, length: o.length, width: o.width };
    }
    let yaw = if vel.norm() > 0.5 { vel.y.atan2(vel.x) } else { 0.0 };
    Box2 { c: p, yaw, length: CAR.0, width: CAR.1 }
}
