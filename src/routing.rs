//! Routing on the lane graph: the lanes from the ego's lane to its goal (or the straightest
//! way on), and the reference path along them, lane changes blended in.

use std::collections::BinaryHeap;

use crate::geometry::{wrap_angle, Polygon, Polyline, Vec2};
use crate::scene::{Goal, GoalShape, GoalState, Map};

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
        let last = *route.last().expect("the route starts with its start lane");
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

/// How far into its first goal lane on the route a lane goal's station lies [m] (at most half
/// the lane).
pub const LANE_GOAL_DEPTH: f64 = 5.0;

/// Where along the reference a goal state is [m]: the projection of its shapes' centre, or, for
/// a lane goal, of a point [`LANE_GOAL_DEPTH`] into the first goal lane on the route. None for a
/// goal without a place or off the route.
pub fn goal_station(map: &Map, route: &[usize], reference: &Polyline, goal: &GoalState) -> Option<f64> {
    let target = if !goal.lanes.is_empty() {
        let i = route.iter().find(|i| goal.lanes.contains(i))?;
        let c = &map.lanes[*i].centerline;
        c.point_at(LANE_GOAL_DEPTH.min(c.length() / 2.0))
    } else if !goal.shapes.is_empty() {
        goal.center()
    } else {
        return None;
    };
    Some(reference.project(target).s)
}

/// Where along the reference the ego leaves a goal state's region [m]: the farthest station of
/// the shapes' outlines within half a lane of the reference. None for a goal without a place or
/// off the reference.
pub fn goal_exit(reference: &Polyline, goal: &GoalState) -> Option<f64> {
    outline_stations(reference, goal).reduce(f64::max)
}

/// Where along the reference the ego enters a goal state's region [m]: the nearest station of
/// the shapes' outlines within half a lane of the reference. None for a goal without a shape or
/// off the reference.
pub fn goal_entry(reference: &Polyline, goal: &GoalState) -> Option<f64> {
    outline_stations(reference, goal).reduce(f64::min)
}

/// The stations of a goal's shape outlines within half a lane of the reference (a circle: its
/// centre and the points a radius before and after it along the reference).
fn outline_stations<'a>(reference: &'a Polyline, goal: &'a GoalState) -> impl Iterator<Item = f64> + 'a {
    // Outline points this close to the reference belong to the route's lanes [m].
    const NEAR: f64 = 4.0;
    let outline = |shape: &GoalShape| -> Vec<Vec2> {
        match shape {
            GoalShape::Circle { center, radius } => {
                let s = reference.project(*center).s;
                let t = reference.tangent_at(s);
                vec![center + t * *radius, *center, center - t * *radius]
            }
            GoalShape::Polygon(p) => p.points().to_vec(),
        }
    };
    goal.shapes.iter().flat_map(outline).filter_map(move |p| {
        let pr = reference.project(p);
        (pr.d.abs() <= NEAR).then_some(pr.s)
    })
}

/// The lanes a goal state lies on: its own goal lanes, or the lanes its shapes overlap.
pub fn goal_lanes(map: &Map, goal: &GoalState) -> Vec<usize> {
    if !goal.lanes.is_empty() {
        return goal.lanes.clone();
    }
    (0..map.lanes.len()).filter(|&i| goal.shapes.iter().any(|s| overlaps(&map.lanes[i].polygon, s))).collect()
}

/// Whether a lane polygon and a goal shape share area (tested on vertices, edge crossings and
/// points around a circle).
fn overlaps(poly: &Polygon, shape: &GoalShape) -> bool {
    let outline: Vec<Vec2> = match shape {
        GoalShape::Circle { center, radius } => (0..16)
            .map(|k| {
                let a = k as f64 * std::f64::consts::TAU / 16.0;
                center + Vec2::new(a.cos(), a.sin()) * *radius
            })
            .chain(std::iter::once(*center))
            .collect(),
        GoalShape::Polygon(p) => p.points().to_vec(),
    };
    if outline.iter().any(|p| poly.contains(*p)) || poly.points().iter().any(|p| shape.contains(*p)) {
        return true;
    }
    let edges =
        |pts: &[Vec2]| -> Vec<(Vec2, Vec2)> { (0..pts.len()).map(|k| (pts[k], pts[(k + 1) % pts.len()])).collect() };
    let (a, b) = (edges(poly.points()), edges(&outline));
    a.iter().any(|e| b.iter().any(|f| segments_cross(e.0, e.1, f.0, f.1)))
}

fn segments_cross(a: Vec2, b: Vec2, c: Vec2, d: Vec2) -> bool {
    let side = |p: Vec2, q: Vec2, r: Vec2| crate::geometry::cross(q - p, r - p);
    let (d1, d2, d3, d4) = (side(a, b, c), side(a, b, d), side(c, d, a), side(c, d, b));
    d1 * d2 < 0.0 && d3 * d4 < 0.0
}

/// How far a route to a goal goes on beyond the goal lane [m].
pub const ROUTE_BEYOND_GOAL: f64 = 150.0;

/// How far an ego starting at `speed` can drive in a run of `duration` seconds on `map`: at the
/// larger of that speed and the highest speed limit of any lane [m]. A route goes on along the
/// lane graph at least this far, so that an ego past a missed goal, or in a long run, does not
/// run out of the road it could follow (the planner stops where its reference ends). At most
/// [`MAX_REACH`].
pub fn run_reach(map: &Map, speed: f64, duration: f64) -> f64 {
    let top = map.lanes.iter().filter_map(|l| l.speed_limit).fold(speed.max(0.0), f64::max);
    (top * duration.max(0.0)).min(MAX_REACH)
}

/// The longest route extension [m] (routes are at most 100 km, see `io::limits`).
pub const MAX_REACH: f64 = 20_000.0;

/// `route` continued along the straightest successors for `length` metres more (so that a goal
/// lane is not where the road seems to end).
pub fn extended(map: &Map, mut route: Vec<usize>, length: f64) -> Vec<usize> {
    let Some(&last) = route.last() else { return route };
    for j in straightest(map, last, length).into_iter().skip(1) {
        if route.contains(&j) {
            break;
        }
        route.push(j);
    }
    route
}

/// Where the speed limit changes along `route`: (position in the route, limit) for each lane
/// that sets a limit other than the one in force. A lane without a limit of its own keeps the
/// limit of the lane before it on the route (a limit holds until another is set).
pub fn route_speed_limits(map: &Map, route: &[usize]) -> Vec<(usize, f64)> {
    let mut out: Vec<(usize, f64)> = Vec::new();
    for (k, &i) in route.iter().enumerate() {
        if let Some(v) = map.lanes[i].speed_limit {
            if out.last().is_none_or(|&(_, w)| w != v) {
                out.push((k, v));
            }
        }
    }
    out
}

/// [`route_speed_limits`] as stations along the route's `reference`: (station from which the
/// limit holds, limit), stations increasing. A limit set by the route's first lane holds from
/// station 0; a later lane's from where its start projects onto the reference.
pub fn speed_limit_stations(map: &Map, route: &[usize], reference: &Polyline) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (k, v) in route_speed_limits(map, route) {
        let from = out.last().map_or(0.0, |&(s, _)| s);
        let s = if k == 0 {
            0.0
        } else {
            reference.project_within(map.lanes[route[k]].centerline.first(), from, reference.length()).s
        };
        out.push((s.max(from), v));
    }
    out
}

/// The shortest lane route from `start` to a lane of any of the goal's states.
pub fn route_to_goal(map: &Map, start: usize, goal: &Goal) -> Option<Vec<usize>> {
    let lanes: Vec<usize> = goal.states.iter().flat_map(|g| goal_lanes(map, g)).collect();
    shortest_route(map, start, &lanes)
}

/// The route from `start` to the reachable lane that passes closest to `target` (a best effort
/// when the goal's own lanes cannot be reached).
pub fn route_towards(map: &Map, start: usize, target: Vec2) -> Vec<usize> {
    let reachable = reachable(map, start);
    let best = reachable
        .iter()
        .copied()
        .min_by(|&a, &b| {
            let d = |i: usize| {
                map.lanes[i].centerline.project(target).d.abs()
                    + (map.lanes[i].centerline.project(target).foot - target).norm()
            };
            d(a).total_cmp(&d(b)).then(a.cmp(&b))
        })
        .unwrap_or(start);
    shortest_route(map, start, &[best]).unwrap_or_else(|| vec![start])
}

/// Every lane reachable from `start` along successors and same-direction lane changes.
fn reachable(map: &Map, start: usize) -> Vec<usize> {
    let mut seen = vec![false; map.lanes.len()];
    let mut stack = vec![start];
    while let Some(i) = stack.pop() {
        if std::mem::replace(&mut seen[i], true) {
            continue;
        }
        let l = &map.lanes[i];
        stack.extend(l.successors.iter().copied());
        stack.extend([l.left, l.right].into_iter().flatten().filter(|n| n.same_direction).map(|n| n.lane));
    }
    (0..map.lanes.len()).filter(|&i| seen[i]).collect()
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

/// The reference path along a route, from the ego's projection on the first lane.
///
/// The route is first laid out as pieces of lane centrelines, a lane change being a sideways
/// jump between neighbours: it starts [`LANE_CHANGE_START`] metres into the lane (at most a
/// quarter of what is left of it, and not before the previous change is half done). Each jump is
/// then blended out by a lateral offset along the pieces after it that fades from the jump's
/// width to zero with a smootherstep (zero slope and curvature at both ends) over the lane
/// change's length: [`LANE_CHANGE_TIME`] at `speed`, at least [`LANE_CHANGE_LENGTH`], at most
/// what the lane being left has left where it ends (but at least [`LANE_CHANGE_MIN`]) and what
/// the route has left. Two changes in a row overlap smoothly; the blend follows the target lane
/// and its successors, bends included.
pub fn route_reference(map: &Map, route: &[usize], ego: Vec2, speed: f64) -> Polyline {
    struct Piece {
        lane: usize,
        from: f64,
        to: f64,
        /// Length along the pieces before this one [m].
        base: f64,
    }
    struct Jump {
        /// The piece it leads into.
        piece: usize,
        /// Where along the pieces it is [m].
        at: f64,
        /// Lateral offset of the lane left, seen from the lane entered [m].
        offset: f64,
        length: f64,
    }
    impl Jump {
        /// The part of the jump's offset still applied at `at` along piece `piece` (one minus a
        /// smootherstep), or None outside its blend.
        fn remaining(&self, piece: usize, at: f64) -> Option<f64> {
            (piece >= self.piece && at >= self.at && at < self.at + self.length).then(|| {
                let u = (at - self.at) / self.length;
                1.0 - u * u * u * (u * (u * 6.0 - 15.0) + 10.0)
            })
        }
    }
    let desired = LANE_CHANGE_LENGTH.max(LANE_CHANGE_TIME * speed.max(0.0));
    let (mut pieces, mut jumps): (Vec<Piece>, Vec<Jump>) = (Vec::new(), Vec::new());
    let (mut from_s, mut base) = (map.lanes[route[0]].centerline.project(ego).s.max(0.0), 0.0);
    for (k, &i) in route.iter().enumerate() {
        let c = &map.lanes[i].centerline;
        let next_is_neighbour = route.get(k + 1).is_some_and(|&j| !map.lanes[i].successors.contains(&j));
        let to_s = if next_is_neighbour {
            let early = from_s + LANE_CHANGE_START.min((c.length() - from_s).max(0.0) / 4.0);
            let after_previous = jumps.last().map_or(0.0, |j| from_s + j.at + j.length / 2.0 - base);
            early.max(after_previous.min(c.length() - 1.0)).min(c.length())
        } else {
            c.length()
        };
        let to_s = to_s.max(from_s);
        pieces.push(Piece { lane: i, from: from_s, to: to_s, base });
        base += to_s - from_s;
        from_s = match route.get(k + 1) {
            Some(&j) if next_is_neighbour => {
                let nc = &map.lanes[j].centerline;
                let p = c.point_at(to_s);
                let pr = nc.project(p);
                let offset = crate::geometry::cross(nc.tangent_at(pr.s), p - pr.foot);
                // A lane that ends (an on-ramp) must be left before its end.
                let ends = map.lanes[i].successors.is_empty();
                let left = if ends { c.length() - to_s - 1.0 } else { f64::INFINITY };
                let length = desired.min(left).max(LANE_CHANGE_MIN);
                jumps.push(Jump { piece: k + 1, at: base, offset, length });
                pr.s
            }
            _ => 0.0,
        };
    }
    for j in &mut jumps {
        j.length = j.length.min(base - j.at).max(0.0);
    }
    let mut pts: Vec<Vec2> = Vec::new();
    for (k, piece) in pieces.iter().enumerate() {
        let c = &map.lanes[piece.lane].centerline;
        // Where station `s` of the piece's lane lies along the pieces.
        let along = |s: f64| piece.base + (s - piece.from);
        let blending = |s: f64| jumps.iter().any(|j| j.remaining(k, along(s)).is_some());
        let mut stations: Vec<f64> = std::iter::once(piece.from)
            .chain(c.stations().iter().copied().filter(|&s| s > piece.from && s < piece.to))
            .chain(std::iter::once(piece.to))
            .collect();
        let samples = ((piece.to - piece.from) / BLEND_SAMPLE).floor() as usize;
        stations.extend(
            (1..=samples).map(|n| piece.from + n as f64 * BLEND_SAMPLE).filter(|&s| s < piece.to && blending(s)),
        );
        // Where a blend ends inside the piece.
        stations.extend(
            jumps
                .iter()
                .filter(|j| j.piece <= k)
                .map(|j| piece.from + j.at + j.length - piece.base)
                .filter(|&s| s > piece.from && s < piece.to),
        );
        stations.sort_by(f64::total_cmp);
        for s in stations {
            let d: f64 = jumps.iter().filter_map(|j| j.remaining(k, along(s)).map(|w| j.offset * w)).sum();
            pts.push(c.point_at(s) + crate::geometry::left_normal(c.tangent_at(s)) * d);
        }
    }
    Polyline::new(pts).unwrap_or_else(|| map.lanes[route[0]].centerline.clone())
}

/// Where a lane change on the route starts, ahead of where the route enters the lane [m].
pub const LANE_CHANGE_START: f64 = 10.0;
/// How long a lane change on the route takes [s] (at the ego's initial speed).
pub const LANE_CHANGE_TIME: f64 = 3.0;
/// The shortest lane change on the route where the road allows it [m] (3 s at 13 m/s).
pub const LANE_CHANGE_LENGTH: f64 = 40.0;
/// The shortest lane change on the route where the lane being left ends soon [m].
pub const LANE_CHANGE_MIN: f64 = 15.0;
/// Spacing of the reference's points along a lane change [m].
const BLEND_SAMPLE: f64 = 2.0;
