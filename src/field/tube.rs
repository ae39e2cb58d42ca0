//! Polyline tubes: the Frenet projection shared by the MAF (predicted paths) and the RPF (lane
//! centerlines), truncated at a per-segment radius so that both the point query and the grid
//! rasterisation touch only nearby geometry.
//!
//! The foot point of `p` is the nearest point of the polyline among the segments whose
//! rectangle covers `p`. Segment k's rectangle spans `along in [-ext0, len + ext1]` and
//! `|lateral| <= r`; `ext` at an interior vertex is `r sin(turn / 2)`, which covers the wedge
//! of points whose nearest point is that vertex, and is zero at both ends, so nothing behind
//! the start or beyond the end is covered. Whenever `p` lies within the radius of its true
//! nearest point, that point is the one found, in the grid and at a single point alike.

use crate::geometry::{cross, left_normal, Aabb, Mat2, Vec2};

use super::grid::Grid;

/// One segment of a tube.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seg {
    /// Start point.
    pub p: Vec2,
    /// Unit direction.
    pub u: Vec2,
    pub len: f64,
    /// Arc length at the start point.
    pub s0: f64,
    /// Coverage before the start and after the end along the segment [m].
    pub ext0: f64,
    pub ext1: f64,
    /// Lateral coverage radius [m].
    pub r: f64,
}

/// Where a point falls on a tube.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Foot {
    pub seg: usize,
    /// Distance along the segment, clamped to [0, len].
    pub along: f64,
    /// Squared distance to the foot point.
    pub d2: f64,
}

impl Foot {
    /// True when the foot point is a vertex (the projection was clamped).
    pub fn at_vertex(&self, seg: &Seg) -> bool {
        self.along <= 0.0 || self.along >= seg.len
    }
}

impl Seg {
    /// The clamped foot of `p` if the segment's rectangle covers it.
    #[inline(always)]
    pub fn foot(&self, p: Vec2) -> Option<(f64, f64)> {
        let dx = p.x - self.p.x;
        let dy = p.y - self.p.y;
        let a = dx * self.u.x + dy * self.u.y;
        let l = self.u.x * dy - self.u.y * dx;
        if a < -self.ext0 || a > self.len + self.ext1 || l.abs() > self.r {
            return None;
        }
        // Clamped foot: the distance splits into the lateral part and the overshoot past an end.
        let along = a.clamp(0.0, self.len);
        let e = a - along;
        Some((along, l * l + e * e))
    }

    /// Gradient of the arc length and of the squared distance of the foot with respect to `p`.
    pub fn foot_gradients(&self, p: Vec2, foot: &Foot) -> (Vec2, Vec2) {
        // Inside the segment p - foot is along the normal, at a vertex it is not: in both cases
        // the gradient of |p - foot|^2 is 2 (p - foot).
        let q = self.p + self.u * foot.along;
        let grad_s = if foot.at_vertex(self) { Vec2::zeros() } else { self.u };
        (grad_s, (p - q) * 2.0)
    }

    /// Hessian of the squared distance of the foot with respect to `p` (the arc length's is
    /// zero on both pieces): `2 n n^T` inside the segment, where only the lateral offset
    /// moves it, and `2 I` at a vertex.
    pub fn foot_hessian_d2(&self, foot: &Foot) -> Mat2 {
        if foot.at_vertex(self) {
            Mat2::identity() * 2.0
        } else {
            let n = left_normal(self.u);
            n * n.transpose() * 2.0
        }
    }

    /// Calls `f(i, j)` for the cells of `grid` whose centres may lie in the rectangle (a
    /// superset by 1e-9 m; callers test exactly).
    #[inline(always)]
    pub fn scan(&self, grid: &Grid, mut f: impl FnMut(usize, usize)) {
        self.scan_lines(grid, |line, range, by_rows| {
            for k in range {
                if by_rows {
                    f(k, line)
                } else {
                    f(line, k)
                }
            }
        });
    }

    /// The cells of [`Seg::scan`] as scanlines: `f(line, range, by_rows)` with `line` the row j
    /// and `range` the columns when `by_rows`, else `line` the column i and `range` the rows.
    /// Scans along the rectangle's longer side: few scanlines with many cells each.
    #[inline(always)]
    pub fn scan_lines(&self, grid: &Grid, mut f: impl FnMut(usize, std::ops::Range<usize>, bool)) {
        let b = self.aabb();
        let res = grid.resolution;
        if b.max.x - b.min.x >= b.max.y - b.min.y {
            let span = RowSpan::new(self.u.x, self.u.y, self);
            for j in grid.rows_between(b.min.y, b.max.y) {
                let (lo, hi) = span.at(grid.y0 + (j as i64 as f64 + 0.5) * res - self.p.y);
                f(j, grid.cols_between(lo + self.p.x - 1e-9, hi + self.p.x + 1e-9), true);
            }
        } else {
            // The same with x and y exchanged (the lateral bound is symmetric in its sign).
            let span = RowSpan::new(self.u.y, self.u.x, self);
            for i in grid.cols_between(b.min.x, b.max.x) {
                let (lo, hi) = span.at(grid.x0 + (i as i64 as f64 + 0.5) * res - self.p.x);
                f(i, grid.rows_between(lo + self.p.y - 1e-9, hi + self.p.y + 1e-9), false);
            }
        }
    }

    /// The rectangle grown by `m` on every side.
    pub fn grown(&self, m: f64) -> Seg {
        Seg { ext0: self.ext0 + m, ext1: self.ext1 + m, r: self.r + m, ..*self }
    }

    pub fn aabb(&self) -> Aabb {
        let n = crate::geometry::left_normal(self.u) * self.r;
        let a = self.p - self.u * self.ext0;
        let b = self.p + self.u * (self.len + self.ext1);
        Aabb::of([a + n, a - n, b + n, b - n])
    }
}

/// The interval along a scanline (relative to the segment start) where the line crosses a
/// segment's rectangle. In scanline coordinates (`a` along the line, `b` across it) the segment
/// direction is (ua, ub); both bounds are linear in the scanline's offset `db`, so each
/// scanline costs a few multiply-adds.
struct RowSpan {
    /// Along-constraint bounds `c0 + db * c1` (two of them), or `None` when `ua` is zero.
    along: Option<(f64, f64, f64)>,
    /// Lateral-constraint bounds, or `None` when `ub` is zero.
    lateral: Option<(f64, f64, f64)>,
    ua: f64,
    ub: f64,
    amin: f64,
    amax: f64,
    r: f64,
}

impl RowSpan {
    fn new(ua: f64, ub: f64, sg: &Seg) -> Self {
        let (amin, amax) = (-sg.ext0, sg.len + sg.ext1);
        let along = (ua.abs() > 1e-12).then(|| (amin / ua, amax / ua, -ub / ua));
        let lateral = (ub.abs() > 1e-12).then(|| (-sg.r / ub, sg.r / ub, ua / ub));
        RowSpan { along, lateral, ua, ub, amin, amax, r: sg.r }
    }

    #[inline]
    fn at(&self, db: f64) -> (f64, f64) {
        let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
        match self.along {
            Some((a, b, c)) => {
                let (p, q) = (a + db * c, b + db * c);
                lo = lo.max(p.min(q));
                hi = hi.min(p.max(q));
            }
            None => {
                let along = db * self.ub;
                if along < self.amin || along > self.amax {
                    return (0.0, -1.0);
                }
            }
        }
        match self.lateral {
            Some((a, b, c)) => {
                let (p, q) = (a + db * c, b + db * c);
                lo = lo.max(p.min(q));
                hi = hi.min(p.max(q));
            }
            None => {
                if (self.ua * db).abs() > self.r {
                    return (0.0, -1.0);
                }
            }
        }
        (lo, hi)
    }
}

const CHUNK: usize = 8;

/// A truncated polyline tube.
#[derive(Debug, Clone, PartialEq)]
pub struct Tube {
    pub segs: Vec<Seg>,
    aabb: Aabb,
    chunks: Vec<Aabb>,
}

/// Per-grid scratch buffers for rasterising tubes, allocated once per grid size and reused.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    stamp: Vec<u32>,
    epoch: u32,
    /// Per cell: the best squared distance so far, its segment and the distance along it.
    best: Vec<(f64, u32, f64)>,
    /// Cells stamped in this epoch, in first-visit order (the first `n_touched` entries).
    touched: Vec<u32>,
    n_touched: usize,
}

impl Scratch {
    /// Offers segment `k`'s foot at the cells of one scanline; keeps the nearest per cell.
    /// The arithmetic is `Seg::foot` at `Grid::center` operation for operation (the parts that
    /// are constant along the line hoisted), so the grid and the point query agree exactly.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn visit_line(
        &mut self,
        grid: &Grid,
        k: u32,
        sg: &Seg,
        line: usize,
        range: std::ops::Range<usize>,
        by_rows: bool,
        epoch: u32,
    ) {
        let (ux, uy, len, r) = (sg.u.x, sg.u.y, sg.len, sg.r);
        let (amin, amax) = (-sg.ext0, sg.len + sg.ext1);
        let res = grid.resolution;
        for m in range {
            let (i, j) = if by_rows { (m, line) } else { (line, m) };
            let dx = (grid.x0 + (i as i64 as f64 + 0.5) * res) - sg.p.x;
            let dy = (grid.y0 + (j as i64 as f64 + 0.5) * res) - sg.p.y;
            let a = dx * ux + dy * uy;
            let l = ux * dy - uy * dx;
            if a < amin || a > amax || l.abs() > r {
                continue;
            }
            let along = a.clamp(0.0, len);
            let e = a - along;
            let d2 = l * l + e * e;
            let cell = j * grid.nx + i;
            if self.stamp[cell] != epoch {
                self.stamp[cell] = epoch;
                self.best[cell] = (d2, k, along);
                self.touched[self.n_touched] = cell as u32;
                self.n_touched += 1;
            } else if d2 < self.best[cell].0 {
                self.best[cell] = (d2, k, along);
            }
        }
    }

    fn prepare(&mut self, n: usize) {
        if self.stamp.len() != n || self.epoch == u32::MAX {
            self.stamp = vec![0; n];
            self.best = vec![(0.0, 0, 0.0); n];
            self.touched = vec![0; n];
            self.epoch = 0;
        }
        self.epoch += 1;
        self.n_touched = 0;
    }
}

impl Tube {
    /// Builds a tube through `points` (consecutive points closer than 1 mm are merged first by the
    /// caller); `radius(k)` is the coverage radius of segment k and `vertex_radius(k)` that of
    /// vertex k.
    pub fn new(points: &[Vec2], radius: impl Fn(usize) -> f64, vertex_radius: impl Fn(usize) -> f64) -> Tube {
        let n = points.len();
        let mut segs: Vec<Seg> = Vec::with_capacity(n.saturating_sub(1));
        let mut s = 0.0;
        for k in 0..n.saturating_sub(1) {
            let d = points[k + 1] - points[k];
            let len = d.norm();
            segs.push(Seg { p: points[k], u: d / len, len, s0: s, ext0: 0.0, ext1: 0.0, r: radius(k) });
            s += len;
        }
        for k in 1..segs.len() {
            let (a, b) = (segs[k - 1].u, segs[k].u);
            let turn = cross(a, b).atan2(a.dot(&b)).abs();
            let ext = vertex_radius(k) * (turn / 2.0).sin() + 1e-9;
            segs[k - 1].ext1 = ext;
            segs[k].ext0 = ext;
        }
        let chunks: Vec<Aabb> = segs
            .chunks(CHUNK)
            .map(|c| {
                let mut b = Aabb::empty();
                for s in c {
                    let sb = s.aabb();
                    b.include(sb.min);
                    b.include(sb.max);
                }
                b
            })
            .collect();
        let mut aabb = Aabb::empty();
        for c in &chunks {
            aabb.include(c.min);
            aabb.include(c.max);
        }
        Tube { segs, aabb, chunks }
    }

    pub fn aabb(&self) -> Aabb {
        self.aabb
    }

    pub fn length(&self) -> f64 {
        self.segs.last().map_or(0.0, |s| s.s0 + s.len)
    }

    /// The foot of `p` among the segments `ks` (in increasing order; ties go to the earlier).
    #[inline]
    pub fn nearest_among(&self, p: Vec2, ks: impl Iterator<Item = usize>) -> Option<Foot> {
        let mut best: Option<Foot> = None;
        for k in ks {
            if let Some((along, d2)) = self.segs[k].foot(p) {
                if best.is_none_or(|f| d2 < f.d2) {
                    best = Some(Foot { seg: k, along, d2 });
                }
            }
        }
        best
    }

    /// The foot of `p`, if any segment covers it (ties go to the earlier segment).
    pub fn nearest(&self, p: Vec2) -> Option<Foot> {
        if !self.aabb.contains(p) {
            return None;
        }
        let mut best: Option<Foot> = None;
        for (c, b) in self.chunks.iter().enumerate() {
            if !b.contains(p) {
                continue;
            }
            let end = ((c + 1) * CHUNK).min(self.segs.len());
            for k in c * CHUNK..end {
                if let Some((along, d2)) = self.segs[k].foot(p) {
                    if best.is_none_or(|f| d2 < f.d2) {
                        best = Some(Foot { seg: k, along, d2 });
                    }
                }
            }
        }
        best
    }

    /// Calls `f(cell, foot)` once for every grid cell whose centre the tube covers, with the
    /// same foot [`Tube::nearest`] gives at that centre.
    pub fn raster(&self, grid: &Grid, scratch: &mut Scratch, mut f: impl FnMut(usize, &Foot)) {
        scratch.prepare(grid.len());
        let epoch = scratch.epoch;
        for (k, sg) in self.segs.iter().enumerate() {
            sg.scan_lines(grid, |line, range, by_rows| {
                scratch.visit_line(grid, k as u32, sg, line, range, by_rows, epoch)
            });
        }
        for &cell in &scratch.touched[..scratch.n_touched] {
            let (d2, seg, along) = scratch.best[cell as usize];
            f(cell as usize, &Foot { seg: seg as usize, along, d2 });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::v2;

    /// The rasterised foot equals the point query at every cell centre, for a curvy polyline.
    #[test]
    fn raster_matches_point_query() {
        let pts: Vec<Vec2> = (0..40)
            .map(|k| {
                let t = k as f64 * 0.15;
                v2(10.0 * t.cos() + t * 3.0, 10.0 * t.sin())
            })
            .collect();
        let tube = Tube::new(&pts, |k| 2.0 + 0.1 * k as f64, |k| 2.0 + 0.1 * k as f64 - 0.1);
        let grid = Grid::centred(v2(5.0, 0.0), 60.0, 60.0, 0.5);
        let mut seen = vec![None; grid.len()];
        tube.raster(&grid, &mut Scratch::default(), |c, f| seen[c] = Some(*f));
        let mut covered = 0;
        for j in 0..grid.ny {
            for i in 0..grid.nx {
                let q = tube.nearest(grid.center(i, j));
                let r = seen[j * grid.nx + i];
                assert_eq!(q.map(|f| f.seg), r.map(|f| f.seg), "cell {i},{j}");
                covered += r.is_some() as usize;
            }
        }
        assert!(covered > 1000);
    }
}
