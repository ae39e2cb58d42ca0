//! Plane geometry shared by the map, prediction and the fields: points, polylines with arc
//! length, polygons. World frame: x east, y north, angles counter-clockwise from +x.

use std::f64::consts::PI;

/// A point or vector in the plane, in metres.
pub type Vec2 = nalgebra::Vector2<f64>;
/// A 2 x 2 matrix (the field's Hessian at a point).
pub type Mat2 = nalgebra::Matrix2<f64>;

/// Shorthand constructor.
#[inline]
pub fn v2(x: f64, y: f64) -> Vec2 {
    Vec2::new(x, y)
}

/// The vector rotated by +90 degrees (the left normal of a direction).
#[inline]
pub fn left_normal(u: Vec2) -> Vec2 {
    v2(-u.y, u.x)
}

/// 2-D cross product (z component).
#[inline]
pub fn cross(a: Vec2, b: Vec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Unit vector of heading `yaw`.
#[inline]
pub fn heading(yaw: f64) -> Vec2 {
    v2(yaw.cos(), yaw.sin())
}

/// Wraps an angle to (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let mut a = (a + PI).rem_euclid(2.0 * PI) - PI;
    if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// Axis-aligned box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min: Vec2,
    pub max: Vec2,
}

impl Aabb {
    /// The empty box (grows with [`Aabb::include`]).
    pub fn empty() -> Self {
        Self { min: v2(f64::INFINITY, f64::INFINITY), max: v2(f64::NEG_INFINITY, f64::NEG_INFINITY) }
    }
    pub fn include(&mut self, p: Vec2) {
        self.min = self.min.inf(&p);
        self.max = self.max.sup(&p);
    }
    pub fn of(points: impl IntoIterator<Item = Vec2>) -> Self {
        let mut b = Self::empty();
        points.into_iter().for_each(|p| b.include(p));
        b
    }
    pub fn expanded(&self, r: f64) -> Self {
        Self { min: self.min - v2(r, r), max: self.max + v2(r, r) }
    }
    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y
    }
    /// The points in both boxes (empty when they do not meet).
    pub fn intersection(&self, o: &Aabb) -> Aabb {
        Aabb { min: self.min.sup(&o.min), max: self.max.inf(&o.max) }
    }
    /// Whether the two boxes share a point.
    pub fn meets(&self, o: &Aabb) -> bool {
        self.min.x <= o.max.x && o.min.x <= self.max.x && self.min.y <= o.max.y && o.min.y <= self.max.y
    }
}

/// A polyline with cumulative arc length; consecutive duplicate points are removed. It has at
/// least two distinct points: `Polyline::new`, the only constructor, refuses fewer.
#[derive(Debug, Clone, PartialEq)]
pub struct Polyline {
    points: Vec<Vec2>,
    /// Arc length at each point.
    s: Vec<f64>,
}

/// Where a point projects onto a polyline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Arc length of the foot point.
    pub s: f64,
    /// Signed lateral offset, positive to the left of the direction of travel.
    pub d: f64,
    /// Index of the segment holding the foot point.
    pub segment: usize,
    /// Foot point.
    pub foot: Vec2,
    /// Whether the foot lies strictly inside its segment (not clamped to a vertex), where the
    /// station moves with the point along the segment's direction.
    pub interior: bool,
}

impl Polyline {
    /// Builds a polyline; returns `None` when fewer than two distinct points remain.
    pub fn new(points: impl IntoIterator<Item = Vec2>) -> Option<Self> {
        let mut pts: Vec<Vec2> = Vec::new();
        for p in points {
            if pts.last().is_none_or(|q: &Vec2| (p - q).norm() > 1e-9) {
                pts.push(p);
            }
        }
        if pts.len() < 2 {
            return None;
        }
        let mut s = Vec::with_capacity(pts.len());
        let mut along = 0.0;
        s.push(along);
        for w in pts.windows(2) {
            along += (w[1] - w[0]).norm();
            s.push(along);
        }
        Some(Self { points: pts, s })
    }

    pub fn points(&self) -> &[Vec2] {
        &self.points
    }
    /// Arc length at each point.
    pub fn stations(&self) -> &[f64] {
        &self.s
    }
    pub fn length(&self) -> f64 {
        *self.s.last().expect("a polyline has at least two points (`Polyline::new`)")
    }
    pub fn first(&self) -> Vec2 {
        self.points[0]
    }
    pub fn last(&self) -> Vec2 {
        *self.points.last().expect("a polyline has at least two points (`Polyline::new`)")
    }

    /// Segment index containing arc length `s` (clamped to the polyline).
    fn segment_at(&self, s: f64) -> usize {
        let i = self.s.partition_point(|&x| x <= s);
        i.clamp(1, self.points.len() - 1) - 1
    }

    /// Point at arc length `s`; beyond the ends the end segments are extended.
    pub fn point_at(&self, s: f64) -> Vec2 {
        let i = self.segment_at(s);
        let (a, b) = (self.points[i], self.points[i + 1]);
        let len = self.s[i + 1] - self.s[i];
        a + (b - a) * ((s - self.s[i]) / len)
    }

    /// Unit tangent at arc length `s`.
    pub fn tangent_at(&self, s: f64) -> Vec2 {
        let i = self.segment_at(s);
        (self.points[i + 1] - self.points[i]).normalize()
    }

    /// [`Polyline::point_at`] and [`Polyline::tangent_at`] at `s`, searching on from segment
    /// `*from` (updated; increasing stations walk forward; any `*from` gives the same answer).
    /// Written out, not through a helper shared with `point_at`: that cost 0.5 % of a cycle.
    pub fn point_and_tangent_at(&self, s: f64, from: &mut usize) -> (Vec2, Vec2) {
        let last = self.points.len() - 2;
        let mut i = (*from).min(last);
        if self.s[i] > s && i > 0 {
            i = self.segment_at(s);
        }
        // The segment_at rule: the last station at or before s, within the segments.
        while i < last && self.s[i + 1] <= s {
            i += 1;
        }
        *from = i;
        let (a, b) = (self.points[i], self.points[i + 1]);
        let len = self.s[i + 1] - self.s[i];
        (a + (b - a) * ((s - self.s[i]) / len), (b - a).normalize())
    }

    /// Heading at arc length `s`.
    pub fn heading_at(&self, s: f64) -> f64 {
        let t = self.tangent_at(s);
        t.y.atan2(t.x)
    }

    /// Nearest point on the polyline (clamped to its ends).
    pub fn project(&self, p: Vec2) -> Projection {
        self.project_segments(p, 0, self.points.len() - 1)
    }

    /// Nearest point on the part of the polyline between arc lengths `s_lo` and `s_hi` (the
    /// segments reaching into that range): a point known to lie near a station projects without
    /// testing the whole line, and cannot jump to another part of a line that comes back near it.
    pub fn project_within(&self, p: Vec2, s_lo: f64, s_hi: f64) -> Projection {
        let (a, b) = (self.segment_at(s_lo), self.segment_at(s_hi));
        self.project_segments(p, a.min(b), a.max(b) + 1)
    }

    /// Nearest point on segments `first..end`.
    fn project_segments(&self, p: Vec2, first: usize, end: usize) -> Projection {
        let mut best = (f64::INFINITY, first, 0.0);
        for i in first..end {
            let a = self.points[i];
            let ab = self.points[i + 1] - a;
            let len = self.s[i + 1] - self.s[i];
            let t = ((p - a).dot(&ab) / (len * len)).clamp(0.0, 1.0);
            let d2 = (a + ab * t - p).norm_squared();
            if d2 < best.0 {
                best = (d2, i, t);
            }
        }
        let (_, i, t) = best;
        let a = self.points[i];
        let ab = self.points[i + 1] - a;
        let foot = a + ab * t;
        let d = cross(ab.normalize(), p - a);
        Projection { s: self.s[i] + t * (self.s[i + 1] - self.s[i]), d, segment: i, foot, interior: t > 0.0 && t < 1.0 }
    }

    /// The polyline shifted sideways by `offset` (left positive), with mitred joints.
    pub fn offset(&self, offset: f64) -> Vec<Vec2> {
        let n = self.points.len();
        (0..n)
            .map(|i| {
                let prev = if i > 0 { Some((self.points[i] - self.points[i - 1]).normalize()) } else { None };
                let next = if i + 1 < n { Some((self.points[i + 1] - self.points[i]).normalize()) } else { None };
                let dir = match (prev, next) {
                    (Some(a), Some(b)) => {
                        let m = a + b;
                        if m.norm() < 1e-9 {
                            a
                        } else {
                            m.normalize()
                        }
                    }
                    (Some(a), None) | (None, Some(a)) => a,
                    (None, None) => unreachable!(),
                };
                let normal = left_normal(dir);
                // Mitre: keep the offset distance to both adjacent segments, bounded for sharp turns.
                let scale = match prev {
                    Some(a) => (1.0 / normal.dot(&left_normal(a)).max(0.5)).min(2.0),
                    None => 1.0,
                };
                self.points[i] + normal * (offset * scale)
            })
            .collect()
    }

    /// Total absolute turning divided by length: the arc-length-weighted mean |curvature|.
    pub fn mean_abs_curvature(&self) -> f64 {
        let mut turn = 0.0;
        for w in self.points.windows(3) {
            let a = w[1] - w[0];
            let b = w[2] - w[1];
            turn += cross(a, b).atan2(a.dot(&b)).abs();
        }
        turn / self.length()
    }

    /// Resamples at (about) `step` metres, keeping both ends.
    pub fn resample(&self, step: f64) -> Polyline {
        let n = (self.length() / step).ceil().max(1.0) as usize;
        let pts = (0..=n).map(|k| self.point_at(self.length() * k as f64 / n as f64));
        Polyline::new(pts).expect("resampling keeps a non-degenerate polyline")
    }
}

/// A simple polygon (either orientation).
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    points: Vec<Vec2>,
    bbox: Aabb,
    /// The edges by horizontal slab, for polygons of many vertices (long lanelets): the
    /// containment test's ray meets only edges whose height range holds the point's.
    slabs: Option<Slabs>,
}

/// Polygon edges by horizontal slab of the bounding box: slab `b` lists every edge whose
/// height range `[min y, max y]` meets it (edge `i` joins vertex `i - 1`, cyclically, to `i`).
#[derive(Debug, Clone, PartialEq)]
struct Slabs {
    y0: f64,
    /// Slabs per metre.
    per_m: f64,
    /// `edges[start[b]..start[b + 1]]` are slab b's edges, in edge order.
    start: Vec<u32>,
    edges: Vec<u32>,
}

/// Polygons with fewer vertices test every edge.
const SLAB_MIN_VERTICES: usize = 32;

impl Slabs {
    fn new(points: &[Vec2], bbox: &Aabb) -> Option<Slabs> {
        let n = points.len();
        let height = bbox.max.y - bbox.min.y;
        // (A NaN height, from a non-finite vertex, gets no slabs either.)
        if n < SLAB_MIN_VERTICES || height.is_nan() || height <= 0.0 {
            return None;
        }
        // About one slab per two vertices: an edge of a boundary running along the slabs
        // lies in one or two of them.
        let count = n / 2;
        let per_m = count as f64 / height;
        let slab = |y: f64| slab_of(y, bbox.min.y, per_m, count);
        let span = |i: usize| {
            let (a, b) = (points[i], points[(i + n - 1) % n]);
            slab(a.y.min(b.y))..=slab(a.y.max(b.y))
        };
        let mut start = vec![0u32; count + 1];
        for i in 0..n {
            for b in span(i) {
                start[b + 1] += 1;
            }
        }
        for b in 0..count {
            start[b + 1] += start[b];
        }
        let mut fill = start.clone();
        let mut edges = vec![0u32; start[count] as usize];
        for i in 0..n {
            for b in span(i) {
                edges[fill[b] as usize] = i as u32;
                fill[b] += 1;
            }
        }
        Some(Slabs { y0: bbox.min.y, per_m, start, edges })
    }

    /// The edges that may cross the horizontal line at `y` (within the bounding box).
    fn at(&self, y: f64) -> &[u32] {
        let b = slab_of(y, self.y0, self.per_m, self.start.len() - 1);
        &self.edges[self.start[b] as usize..self.start[b + 1] as usize]
    }
}

/// The slab of height `y`, of `count` slabs of `1 / per_m` metres from `y0` (clamped to the
/// last; monotone in `y`, which is what lets an edge list every slab its height range meets).
fn slab_of(y: f64, y0: f64, per_m: f64, count: usize) -> usize {
    (((y - y0) * per_m) as usize).min(count - 1)
}

impl Polygon {
    pub fn new(points: Vec<Vec2>) -> Self {
        let bbox = Aabb::of(points.iter().copied());
        let slabs = Slabs::new(&points, &bbox);
        Self { points, bbox, slabs }
    }

    /// The vertices.
    pub fn points(&self) -> &[Vec2] {
        &self.points
    }

    pub fn bbox(&self) -> &Aabb {
        &self.bbox
    }

    /// Even-odd point containment (boundary points may go either way). Only edges whose height
    /// range holds `p.y` can cross the ray, so the slabs give the same answer as every edge.
    pub fn contains(&self, p: Vec2) -> bool {
        if !self.bbox.contains(p) {
            return false;
        }
        let n = self.points.len();
        let crosses = |i: usize, j: usize| {
            let (a, b) = (self.points[i], self.points[j]);
            (a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x
        };
        let mut inside = false;
        match &self.slabs {
            Some(slabs) => {
                for &i in slabs.at(p.y) {
                    let i = i as usize;
                    inside ^= crosses(i, (i + n - 1) % n);
                }
            }
            None => {
                let mut j = n - 1;
                for i in 0..n {
                    inside ^= crosses(i, j);
                    j = i;
                }
            }
        }
        inside
    }

    /// The x coordinates where the horizontal line at `y` crosses the boundary, unsorted.
    pub fn crossings(&self, y: f64, out: &mut Vec<f64>) {
        out.clear();
        let n = self.points.len();
        let mut j = n - 1;
        for i in 0..n {
            let (a, b) = (self.points[i], self.points[j]);
            if (a.y > y) != (b.y > y) {
                out.push((b.x - a.x) * (y - a.y) / (b.y - a.y) + a.x);
            }
            j = i;
        }
    }

    pub fn area(&self) -> f64 {
        let n = self.points.len();
        (0..n).map(|i| cross(self.points[i], self.points[(i + 1) % n])).sum::<f64>().abs() / 2.0
    }
}

/// Oriented rectangle corners (counter-clockwise) of a footprint centred at `c` with heading `yaw`.
pub fn box_corners(c: Vec2, yaw: f64, length: f64, width: f64) -> [Vec2; 4] {
    let u = heading(yaw) * (length / 2.0);
    let n = left_normal(heading(yaw)) * (width / 2.0);
    [c + u - n, c + u + n, c - u + n, c - u - n]
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn projection_within_a_range_keeps_to_that_part_of_the_line() {
        // A hairpin: out along y = 0, back along y = 3 (stations 0..20, 23..43).
        let l = Polyline::new([v2(0.0, 0.0), v2(20.0, 0.0), v2(20.0, 3.0), v2(0.0, 3.0)]).unwrap();
        let p = v2(10.0, 1.8);
        // Nearest overall: the return leg; within 5 m of station 10: the outward leg.
        assert_relative_eq!(l.project(p).s, 33.0, epsilon = 1e-9);
        let near = l.project_within(p, 5.0, 15.0);
        assert_relative_eq!(near.s, 10.0, epsilon = 1e-9);
        assert_relative_eq!(near.d, 1.8, epsilon = 1e-9);
        // The whole line as the range: the global projection.
        assert_eq!(l.project_within(p, -1.0, 50.0), l.project(p));
    }

    #[test]
    fn projection_and_arc_length() {
        let pl = Polyline::new([v2(0.0, 0.0), v2(10.0, 0.0), v2(10.0, 10.0)]).unwrap();
        assert_relative_eq!(pl.length(), 20.0);
        let pr = pl.project(v2(4.0, 2.0));
        assert_relative_eq!(pr.s, 4.0);
        assert_relative_eq!(pr.d, 2.0);
        let pr = pl.project(v2(12.0, 5.0));
        assert_relative_eq!(pr.s, 15.0);
        assert_relative_eq!(pr.d, -2.0);
        assert_relative_eq!(pl.point_at(15.0), v2(10.0, 5.0));
        // Total turn of 90 degrees over 20 m.
        assert_relative_eq!(pl.mean_abs_curvature(), std::f64::consts::FRAC_PI_2 / 20.0);
    }

    #[test]
    fn degenerate_polyline_rejected() {
        assert!(Polyline::new([v2(1.0, 1.0), v2(1.0, 1.0)]).is_none());
    }

    #[test]
    fn polygon_contains() {
        let sq = Polygon::new(box_corners(v2(0.0, 0.0), 0.3, 4.0, 2.0).to_vec());
        assert!(sq.contains(v2(0.0, 0.0)));
        assert!(!sq.contains(v2(3.0, 0.0)));
        assert_relative_eq!(sq.area(), 8.0, epsilon = 1e-9);
    }

    #[test]
    fn slabs_give_the_containment_of_every_edge() {
        // A curved lanelet of 2 x 120 vertices (slabs), its ends, and the even-odd test over
        // every edge: the same answer at every probe, including probes at vertex heights.
        let centre: Vec<Vec2> = (0..120).map(|k| v2(k as f64, 8.0 * (k as f64 * 0.05).sin())).collect();
        let side = |off: f64| centre.iter().map(move |c| c + v2(0.0, off));
        let points: Vec<Vec2> = side(1.8).chain(side(-1.8).rev()).collect();
        let poly = Polygon::new(points.clone());
        assert!(poly.slabs.is_some());
        let every_edge = Polygon { slabs: None, ..poly.clone() };
        let mut probes: Vec<Vec2> = points.iter().map(|q| v2(q.x + 0.3, q.y)).collect();
        for i in 0..130 {
            for j in 0..120 {
                probes.push(v2(-2.0 + i as f64, -12.0 + 0.2 * j as f64));
            }
        }
        let mut inside = 0;
        for q in probes {
            assert_eq!(poly.contains(q), every_edge.contains(q), "at {q:?}");
            inside += usize::from(poly.contains(q));
        }
        assert!(inside > 2000, "{inside} probes inside");
    }

    #[test]
    fn angle_wrapping() {
        assert_relative_eq!(wrap_angle(3.0 * PI), PI);
        assert_relative_eq!(wrap_angle(-0.5), -0.5);
    }
}
