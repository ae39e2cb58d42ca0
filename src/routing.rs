//! Routing on the lane graph: the lanes from the ego's lane to its goal (or the straightest
//! way on), and the reference path along them, lane changes blended in.

use std::collections::BinaryHeap;

use crate::geometry::{wrap_angle, Polyline, Vec2};
use crate::scene::{Goal, Map};

/// Lanes from `start` following, at each fork, the successor whose end heading turns least
/// from the current lane's end, until `length` metres are covered or the graph ends.
pub fn straightest(map: &Map, start: usize, length: f64) -> Vec<usize> {
    let end_heading = |i: usize| {
        let c = &map.lanes[i].centerline;
        c.heading_at(c.length())
    };
    let mut route = vec![start];
    let mut covered = map.lanes[start].centerline.length();
    while covered < length {
        let last = *route.last().unwrap();
        let turn = |j: usize| wrap_angle(end_heading(j) - end_heading(last)).abs();
        let next = map.lanes[last]
            .successors
            .iter()
            .copied()
            .filter(|j| !route.contains(j))
            .min_by(|&a, &b| turn(a).total_cmp(&turn(b)).then(a.cmp(&b)));
        match next {
            Some(j) => {
                covered += map.lanes[j].centerline.length();
                route.push(j);
            }
            None => break,
        }
    }
    route
}

/// Where along the reference the goal is [m]: the projection of the goal's shapes' centre, or,
/// for a lane goal, of a point 5 m into the first goal lane on the route. None for a goal without
/// a place or off the route.
pub fn goal_station(map: &Map, route: &[usize], reference: &Polyline, goal: &Goal) -> Option<f64> {
    let target = if !goal.lanes.is_empty() {
        let i = route.iter().find(|i| goal.lanes.contains(i))?;
        let c = &map.lanes[*i].centerline;
        c.point_at(5.0_f64.min(c.length() / 2.0))
    } else if !goal.shapes.is_empty() {
        goal.center()
    } else {
        return None;
    };
    Some(reference.project(target).s)
}

/// The lanes a goal lies on: its own goal lanes, or the lanes containing a shape's centre.
pub fn goal_lanes(map: &Map, goal: &Goal) -> Vec<usize> {
    if !goal.lanes.is_empty() {
        return goal.lanes.clone();
    }
    (0..map.lanes.len()).filter(|&i| goal.shapes.iter().any(|s| map.lanes[i].polygon.contains(s.center()))).collect()
}

/// The shortest lane route from `start` to any lane of the goal.
pub fn route_to_goal(map: &Map, start: usize, goal: &Goal) -> Option<Vec<usize>> {
    shortest_route(map, start, &goal_lanes(map, goal))
}

/// Dijkstra over successors (cost: lane length) and same-direction lane changes (cost 20 m).
fn shortest_route(map: &Map, start: usize, goal_lanes: &[usize]) -> Option<Vec<usize>> {
    if goal_lanes.is_empty() {
        return None;
    }
    #[derive(PartialEq)]
    struct Item(f64, usize);
    impl Eq for Item {}
    impl PartialOrd for Item {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Item {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            o.0.total_cmp(&self.0).then(o.1.cmp(&self.1))
        }
    }
    let n = map.lanes.len();
    let (mut dist, mut prev) = (vec![f64::INFINITY; n], vec![usize::MAX; n]);
    let mut heap = BinaryHeap::new();
    dist[start] = 0.0;
    heap.push(Item(0.0, start));
    while let Some(Item(d, i)) = heap.pop() {
        if d > dist[i] {
            continue;
        }
        if goal_lanes.contains(&i) {
            let mut route = vec![i];
            while route[0] != start {
                route.insert(0, prev[route[0]]);
            }
            return Some(route);
        }
        let l = &map.lanes[i];
        let edges =
            l.successors.iter().map(|&j| (j, l.centerline.length())).chain(
                [l.left, l.right].into_iter().flatten().filter(|nb| nb.same_direction).map(|nb| (nb.lane, 20.0)),
            );
        for (j, c) in edges {
            if d + c < dist[j] {
                dist[j] = d + c;
                prev[j] = i;
                heap.push(Item(d + c, j));
            }
        }
    }
    None
}

/// The reference path along a route, from the ego's projection on the first lane. A lane change
/// between neighbours starts [`LANE_CHANGE_START`] metres on (at most a quarter of what is left
/// of the lane) and blends into the neighbour over [`LANE_CHANGE_LENGTH`] metres (at most what
/// the neighbour has left).
pub fn route_reference(map: &Map, route: &[usize], ego: Vec2) -> Polyline {
    let mut pts: Vec<Vec2> = Vec::new();
    let mut from_s = map.lanes[route[0]].centerline.project(ego).s.max(0.0);
    for (k, &i) in route.iter().enumerate() {
        let c = &map.lanes[i].centerline;
        let next_is_neighbour = route.get(k + 1).is_some_and(|&j| !map.lanes[i].successors.contains(&j));
        let to_s = if next_is_neighbour {
            (from_s + LANE_CHANGE_START.min((c.length() - from_s).max(0.0) / 4.0)).min(c.length())
        } else {
            c.length()
        };
        pts.push(c.point_at(from_s));
        pts.extend(c.points().iter().zip(c.stations()).filter(|(_, &s)| s > from_s && s < to_s).map(|(p, _)| *p));
        pts.push(c.point_at(to_s));
        from_s = match route.get(k + 1) {
            Some(&j) if next_is_neighbour => {
                let nc = &map.lanes[j].centerline;
                let s0 = nc.project(c.point_at(to_s)).s;
                (s0 + LANE_CHANGE_LENGTH.min((nc.length() - s0 - 1.0).max(0.0))).min(nc.length())
            }
            _ => 0.0,
        };
    }
    Polyline::new(pts).unwrap_or_else(|| map.lanes[route[0]].centerline.clone())
}

/// Where a lane change on the route starts, ahead of where the route enters the lane [m].
pub const LANE_CHANGE_START: f64 = 10.0;
/// How long a lane change on the route takes [m] (3 s at 13 m/s).
pub const LANE_CHANGE_LENGTH: f64 = 40.0;
