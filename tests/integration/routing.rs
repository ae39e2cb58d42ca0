//! The route's reference path: lane changes are smooth offsets that follow the target lane.

use planner::geometry::{v2, wrap_angle, Polygon, Polyline, Vec2};
use planner::routing::route_reference;
use planner::scene::{Lane, Map, Neighbour};

const WIDTH: f64 = 3.5;

/// A straight lane `row` widths to the left of the x axis, from `x0` to `x1`.
fn lane(id: &str, row: f64, x0: f64, x1: f64) -> Lane {
    let y = row * WIDTH;
    let h = WIDTH / 2.0;
    Lane {
        id: id.into(),
        centerline: Polyline::new([v2(x0, y), v2(x1, y)]).unwrap(),
        width: WIDTH,
        polygon: Polygon::new(vec![v2(x0, y - h), v2(x1, y - h), v2(x1, y + h), v2(x0, y + h)]),
        successors: vec![],
        predecessors: vec![],
        left: None,
        right: None,
        speed_limit: None,
    }
}

/// Three lanes side by side for `first` metres (0 right, 1 middle, 2 left), each continued by a
/// successor 300 m long (3, 4, 5).
fn three_lanes(first: f64) -> Map {
    let mut lanes: Vec<Lane> = (0..6)
        .map(|k| {
            let (row, x0, x1) = if k < 3 { (k as f64, 0.0, first) } else { ((k - 3) as f64, first, first + 300.0) };
            lane(&k.to_string(), row, x0, x1)
        })
        .collect();
    for k in 0..3 {
        lanes[k].successors = vec![k + 3];
        lanes[k + 3].predecessors = vec![k];
    }
    for k in [0, 1, 3, 4] {
        lanes[k].left = Some(Neighbour { lane: k + 1, same_direction: true });
        lanes[k + 1].right = Some(Neighbour { lane: k, same_direction: true });
    }
    Map { lanes, ..Map::default() }
}

/// The largest heading change between consecutive segments [rad] and the largest gap between
/// consecutive points [m] of `reference` over x in [x0, x1].
fn kinks_and_gaps(reference: &Polyline, x0: f64, x1: f64) -> (f64, f64) {
    let p: Vec<Vec2> = reference.points().iter().copied().filter(|p| p.x >= x0 && p.x <= x1).collect();
    let heading = |a: Vec2, b: Vec2| (b.y - a.y).atan2(b.x - a.x);
    let kink = p.windows(3).map(|w| wrap_angle(heading(w[1], w[2]) - heading(w[0], w[1])).abs()).fold(0.0, f64::max);
    let gap = p.windows(2).map(|w| (w[1] - w[0]).norm()).fold(0.0, f64::max);
    (kink, gap)
}

#[test]
fn a_lane_change_is_a_smooth_offset_into_the_target_lane_and_its_successor() {
    let map = three_lanes(60.0);
    // Right lane to the middle one 20 m before its end: the change runs on into lane 4.
    let r = route_reference(&map, &[0, 1, 4], v2(30.0, 0.0), 10.0);
    assert!(r.first().y.abs() < 1e-9 && (r.last().y - WIDTH).abs() < 1e-9, "{:?} .. {:?}", r.first(), r.last());
    // Lateral position rises monotonically from the right lane to the middle one.
    let ys: Vec<f64> = r.points().iter().map(|p| p.y).collect();
    assert!(ys.windows(2).all(|w| w[1] >= w[0] - 1e-9), "{ys:?}");
    // Starts after LANE_CHANGE_START (a quarter of what is left here: 7.5 m) and takes 40 m (3 s
    // at 10 m/s is shorter), ending 20 m into the successor.
    let at = |y: f64| r.points().iter().find(|p| p.y > y).unwrap().x;
    assert!((37.0..=40.0).contains(&at(1e-6)), "leaves the right lane at x = {}", at(1e-6));
    assert!((76.0..=78.5).contains(&at(WIDTH - 1e-3)), "reaches the middle lane at x = {}", at(WIDTH - 1e-3));
    // Points every 2 m along the change, turning by no more than its curvature allows (the
    // smootherstep's peak, 5.8 x 3.5 m / (40 m)^2, over 2 m: 0.025 rad).
    let (kink, gap) = kinks_and_gaps(&r, 37.5, 77.5);
    assert!(kink < 0.03 && gap < 2.1, "kink {kink} rad, gap {gap} m");
    // At 30 m/s the change takes 90 m.
    let fast = route_reference(&map, &[0, 1, 4], v2(0.0, 0.0), 30.0);
    let reached = fast.points().iter().find(|p| p.y > WIDTH - 1e-3).unwrap().x;
    assert!((98.0..=101.0).contains(&reached), "at 30 m/s the middle lane is reached at x = {reached}");
}

#[test]
fn two_lane_changes_in_a_row_overlap_without_a_jump() {
    // Right to left across the middle lane, which is left only 15 m after it is entered.
    let map = three_lanes(30.0);
    let r = route_reference(&map, &[0, 1, 2, 5], v2(0.0, 0.0), 13.0);
    assert!((r.last().y - 2.0 * WIDTH).abs() < 1e-9);
    // The first change starts 7.5 m in, the second 20 m later (half the first done), and ends
    // 40 m after that.
    let (kink, gap) = kinks_and_gaps(&r, 7.5, 67.5);
    assert!(kink < 0.04 && gap < 2.1, "kink {kink} rad, gap {gap} m");
    let steepest = r.points().windows(2).map(|w| (w[1].y - w[0].y) / (w[1].x - w[0].x)).fold(0.0, f64::max);
    assert!(steepest < 0.35, "lateral slope {steepest}");
}

#[test]
fn where_the_map_ends_with_the_reference_its_last_extents_hold_beyond_it() {
    // The lane ends where the reference does: the end lies on the drivable area's edge, yet the
    // corridor there and beyond is the lane's width, not closed to nothing.
    let map = Map { lanes: vec![lane("0", 0.0, 0.0, 100.0)], ..Map::default() };
    let p = planner::plan::profile::RouteProfile::new(&map, &map.lanes[0].centerline, &[], true, 2.5, 1.5);
    for s in [99.0, 100.0, 103.0] {
        let (l, r) = p.extents(s);
        assert!((l - 1.75).abs() < 0.02 && (r + 1.75).abs() < 0.02, "at {s}: {l} {r}");
    }
}
