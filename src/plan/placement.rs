//! Goal placement: the reference the planner tracks, bent through a goal region that the lane
//! centre misses. CommonRoad goals are often small boxes around where the recorded vehicle was
//! (mid-lane-change, off the centre line, turned against the lane), with a heading window; the
//! footprint centre has to be inside the box with its heading inside the window, so following
//! the lane's centre line passes beside it. The bent reference reaches the goal's centre with
//! the window's middle heading and returns to the lane after it, both along cubic (Hermite)
//! offsets, so the tracking terms steer into the goal region and the route stays the same.

use crate::geometry::{left_normal, wrap_angle, Polyline, Vec2};
use crate::scene::{GoalShape, GoalState};

/// A goal region narrower than this across the reference [m] is aimed at its middle.
const NARROW: f64 = 3.0;
/// The offset is built up over this many seconds at the desired speed...
const APPROACH_TIME: f64 = 3.0;
/// ... but over no less and no more than these distances [m].
const APPROACH_MIN: f64 = 15.0;
const APPROACH_MAX: f64 = 60.0;
/// Headings are aimed at within this much of the reference's [rad].
const MAX_TURN: f64 = 0.35;
/// A goal farther off the reference than this [m] is the route's to reach (a lane change), not
/// a bend's. A lane and a half: a bend reaches into the lane beside the route, which the route
/// cannot change into when it runs the other way (an overtaking ego's goal in the oncoming lane).
const MAX_OFFSET: f64 = 5.5;
/// Offsets and turns below these are not worth a bend [m, rad].
const MIN_OFFSET: f64 = 0.05;
const MIN_TURN: f64 = 0.01;
/// An ego starting off the reference on the goal's side holds that side for a goal at most
/// this far ahead [m] (farther, the reference is followed first).
const HOLD_MAX: f64 = 2.0 * APPROACH_MAX;
/// ... and only when it starts at least this far off it [m]: half a 3.5 m lane, outside the
/// reference's lane. Nearer, it is in that lane and follows the lane's centre.
const HOLD_MIN: f64 = 1.75;
/// Spacing of the bent section's points [m].
const STEP: f64 = 1.0;

/// Where a goal asks the footprint centre to be: the station on `reference`, the lateral
/// offset from it (left positive) and the heading relative to the reference's there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Placement {
    pub station: f64,
    pub offset: f64,
    pub turn: f64,
}

/// The placement a goal state asks for on `reference`, or `None` when following the reference
/// already meets it (a lane goal, a region wider than a lane around the reference, no window
/// excluding its heading) or the goal has no place.
pub fn placement(reference: &Polyline, goal: &GoalState) -> Option<Placement> {
    if !goal.lanes.is_empty() {
        return None;
    }
    // The shape nearest the reference, as offsets across it.
    let (shape, pr) = goal
        .shapes
        .iter()
        .map(|s| (s, reference.project(s.center())))
        .min_by(|a, b| a.1.d.abs().total_cmp(&b.1.d.abs()))?;
    let (lo, hi) = match shape {
        GoalShape::Circle { radius, .. } => (pr.d - radius, pr.d + radius),
        GoalShape::Polygon(p) => {
            let n = left_normal(reference.tangent_at(pr.s));
            let ds = p.points().iter().map(|q| n.dot(&(q - reference.point_at(pr.s))));
            ds.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), d| (a.min(d), b.max(d)))
        }
    };
    let on_reference = shape.contains(reference.point_at(pr.s));
    let offset = if hi - lo < NARROW || !on_reference { (lo + hi) / 2.0 } else { 0.0 };
    let heading = reference.heading_at(pr.s);
    let turn = match goal.yaw {
        Some([a, b]) if b - a < std::f64::consts::PI => wrap_angle(a + (b - a) / 2.0 - heading),
        _ => 0.0,
    }
    .clamp(-MAX_TURN, MAX_TURN);
    let worth = offset.abs() >= MIN_OFFSET || turn.abs() >= MIN_TURN;
    (worth && offset.abs() <= MAX_OFFSET).then_some(Placement { station: pr.s, offset, turn })
}

/// `reference` bent to meet `goal`'s placement (see [`placement`]) for an ego starting at
/// `start` and driving at about `speed`; the reference itself where no bend is needed or the
/// goal lies too close ahead to bend towards.
pub fn through_goal(reference: &Polyline, goal: Option<&GoalState>, start: Vec2, speed: f64) -> Polyline {
    let Some(place) = goal.and_then(|g| placement(reference, g)) else { return reference.clone() };
    let at = reference.project(start);
    let s0 = at.s;
    let mut approach = (APPROACH_TIME * speed).clamp(APPROACH_MIN, APPROACH_MAX).min(place.station - s0);
    if approach < STEP * 3.0 {
        return reference.clone();
    }
    // An ego that starts off the reference on the goal's side (in the lane next to the route
    // that holds the goal, say) keeps to that side from where it is, rather than returning to
    // the reference and leaving it again.
    let held = at.d * place.offset > 0.0 && at.d.abs() >= HOLD_MIN && place.station - s0 <= HOLD_MAX;
    let from = if held { at.d } else { 0.0 };
    if held {
        approach = place.station - s0;
    }
    let (sa, sg) = (place.station - approach, place.station);
    let sb = (sg + approach.min(APPROACH_MAX)).min(reference.length());
    let slope = place.turn.tan();
    // Cubic Hermite offsets: from -> offset (slope 0 -> tan turn) on [sa, sg], back to 0 on [sg, sb].
    let e = |s: f64| -> f64 {
        if s <= sa {
            from
        } else if s <= sg {
            let t = (s - sa) / (sg - sa);
            (2.0 * t * t * t - 3.0 * t * t + 1.0) * from
                + (3.0 * t * t - 2.0 * t * t * t) * place.offset
                + (t * t * t - t * t) * (sg - sa) * slope
        } else {
            let t = (s - sg) / (sb - sg);
            (2.0 * t * t * t - 3.0 * t * t + 1.0) * place.offset + (t * t * t - 2.0 * t * t + t) * (sb - sg) * slope
        }
    };
    let shifted = |s: f64| reference.point_at(s) + left_normal(reference.tangent_at(s)) * e(s);
    let mut points: Vec<Vec2> = Vec::new();
    let stations = reference.stations();
    // A held side is held behind the ego too, so it projects onto a straight stretch.
    let lead = if held { (sa - APPROACH_MIN).max(0.0) } else { sa };
    points.extend(reference.points().iter().zip(stations).filter(|(_, &s)| s < lead).map(|(p, _)| *p));
    let n = ((sb - lead) / STEP).ceil().max(1.0) as usize;
    points.extend((0..=n).map(|k| shifted(lead + (sb - lead) * k as f64 / n as f64)));
    points.extend(reference.points().iter().zip(stations).filter(|(_, &s)| s > sb).map(|(p, _)| *p));
    Polyline::new(points).unwrap_or_else(|| reference.clone())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{v2, Polygon};

    fn boxed(c: Vec2, yaw: f64, length: f64, width: f64) -> GoalShape {
        GoalShape::Polygon(Polygon::new(crate::geometry::box_corners(c, yaw, length, width).to_vec()))
    }

    /// A goal of one shape, with a heading window and no time or speed.
    fn goal_of(shape: GoalShape, yaw: Option<[f64; 2]>) -> GoalState {
        GoalState { shapes: vec![shape], lanes: vec![], time: None, speed: None, yaw }
    }

    #[test]
    fn the_bent_reference_passes_through_a_small_goal_box_with_its_heading() {
        let reference = Polyline::new([v2(0.0, 0.0), v2(200.0, 0.0)]).unwrap();
        // A 2.4 x 1.8 m box 1.3 m left of the lane centre, turned 0.1 rad, heading window around it.
        let goal = goal_of(boxed(v2(100.0, 1.3), 0.1, 2.4, 1.8), Some([0.0, 0.2]));
        let p = placement(&reference, &goal).expect("the lane centre misses the box");
        assert!((p.offset - 1.3).abs() < 1e-9 && (p.turn - 0.1).abs() < 1e-9 && (p.station - 100.0).abs() < 1e-9);
        let bent = through_goal(&reference, Some(&goal), v2(0.0, 0.0), 10.0);
        let at = bent.project(v2(100.0, 1.3));
        assert!(at.d.abs() < 0.05, "passes the box centre: {}", at.d);
        assert!((bent.heading_at(at.s) - 0.1).abs() < 0.02, "with the window's heading: {}", bent.heading_at(at.s));
        // Unchanged before the approach (30 m at 10 m/s) and back on the lane after the return.
        assert!(bent.project(v2(60.0, 0.0)).d.abs() < 1e-9);
        assert!(bent.project(v2(140.0, 0.0)).d.abs() < 1e-9);
        // No bend where following the lane meets the goal.
        let wide = GoalState { shapes: vec![boxed(v2(100.0, 0.0), 0.0, 10.0, 7.0)], yaw: None, ..goal.clone() };
        assert_eq!(placement(&reference, &wide), None);
        assert_eq!(through_goal(&reference, Some(&wide), v2(0.0, 0.0), 10.0), reference);
    }

    #[test]
    fn an_ego_starting_on_the_goals_side_holds_it_from_where_it_is() {
        let reference = Polyline::new([v2(0.0, 0.0), v2(300.0, 0.0)]).unwrap();
        // A box 4 m left of the reference (the lane beside it) 90 m ahead; the ego starts 3.7 m left.
        let goal = goal_of(boxed(v2(100.0, 4.0), 0.0, 20.0, 2.2), None);
        let bent = through_goal(&reference, Some(&goal), v2(10.0, 3.7), 20.0);
        for x in [10.0, 40.0, 70.0, 100.0] {
            let d = bent.project(v2(x, 0.0)).d;
            assert!(d < -3.6 && d > -4.05, "at x = {x} the reference is {} m left", -d);
        }
        // Behind the ego it is held too (no kink to project onto); back on the lane after the goal.
        assert!((bent.project(v2(0.0, 0.0)).d + 3.7).abs() < 1e-6);
        assert!(bent.project(v2(200.0, 0.0)).d.abs() < 1e-9);
        // An ego on the other side returns to the reference first, as before.
        let from_right = through_goal(&reference, Some(&goal), v2(10.0, -1.0), 20.0);
        assert!(from_right.project(v2(30.0, 0.0)).d.abs() < 1e-9);
        assert!((from_right.project(v2(100.0, 0.0)).d + 4.0).abs() < 0.05);
        // So does an ego in the reference's own lane, off its centre on the goal's side.
        let in_lane = through_goal(&reference, Some(&goal), v2(10.0, 0.5), 20.0);
        assert!(in_lane.project(v2(30.0, 0.0)).d.abs() < 1e-9);
    }
}
