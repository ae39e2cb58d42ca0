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

use crate::geometry::{cross, Aabb, Vec2};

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
    #[inline]
    pub fn foot(&self, p: Vec2) -> Option<(f64, f64)> {
        let dx = p.x - self.p.x;
        let dy = p.y - self.p.y;
        let a = dx * self.u.x + dy * self.u.y;
        let l = self.u.x * dy - self.u.y * dx;
        if a < -self.ext0 || a > self.len + self.ext1 || l.abs() > self.r {
            return None;
        }
        Some(if a < 0.0 {
            (0.0, dx * dx + dy * dy)
        } else if a > self.len {
            let (ex, ey) = (dx - self.u.x * self.len, dy - self.u.y * self.len);
            (self.len, ex * ex + ey * ey)
        } else {
            (a, l * l)
        })
    }

    /// Gradient of the arc length and of the squared distance of the foot with respect to `p`.
    pub fn foot_gradients(&self, p: Vec2, foot: &Foot) -> (Vec2, Vec2) {
        let q = self.p + self.u * foot.along;
        if foot.at_vertex(self) {
            (Vec2::zeros(), (p - q) * 2.0)
        } else {
            let n = crate::geometry::left_normal(self.u);
            (self.u, n * (2.0 * n.dot(&(p - q))))
        }
    }

    fn aabb(&self) -> Aabb {
        let n = crate::geometry::left_normal(self.u) * self.r;
        let a = self.p - self.u * self.ext0;
        let b = self.p + self.u * (self.len + self.ext1);
        Aabb::of([a + n, a - n, b + n, b - n])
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
    best: Vec<(f64, u32, f64)>,
    touched: Vec<u32>,
}

impl Scratch {
    fn prepare(&mut self, n: usize) {
        if self.stamp.len() != n || self.epoch == u32::MAX {
            self.stamp = vec![0; n];
            self.best = vec![(0.0, 0, 0.0); n];
            self.epoch = 0;
        }
        self.epoch += 1;
        self.touched.clear();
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
        let res = grid.resolution;
        for (k, sg) in self.segs.iter().enumerate() {
            let b = sg.aabb();
            let n = crate::geometry::left_normal(sg.u);
            for j in grid.rows_between(b.min.y, b.max.y) {
                let y = grid.y0 + (j as f64 + 0.5) * res;
                // x-interval where the row's points lie in the rectangle: along and lateral are
                // linear in x with slopes u.x and n.x = -u.y.
                let dy = y - sg.p.y;
                let mut lo = f64::NEG_INFINITY;
                let mut hi = f64::INFINITY;
                for (slope, offset, min, max) in [(sg.u.x, dy * sg.u.y, -sg.ext0, sg.len + sg.ext1), (n.x, dy * n.y, -sg.r, sg.r)] {
                    if slope.abs() > 1e-12 {
                        let (a, c) = ((min - offset) / slope, (max - offset) / slope);
                        lo = lo.max(a.min(c));
                        hi = hi.min(a.max(c));
                    } else if offset < min || offset > max {
                        hi = f64::NEG_INFINITY;
                    }
                }
                let row = j * grid.nx;
                for i in grid.cols_between(lo + sg.p.x - 1e-9, hi + sg.p.x + 1e-9) {
                    let p = grid.center(i, j);
                    let Some((along, d2)) = sg.foot(p) else { continue };
                    let cell = row + i;
                    if scratch.stamp[cell] != epoch {
                        scratch.stamp[cell] = epoch;
                        scratch.best[cell] = (d2, k as u32, along);
                        scratch.touched.push(cell as u32);
                    } else if d2 < scratch.best[cell].0 {
                        scratch.best[cell] = (d2, k as u32, along);
                    }
                }
            }
        }
        for &cell in &scratch.touched {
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
        let pts: Vec<Vec2> = (0..40).map(|k| {
            let t = k as f64 * 0.15;
            v2(10.0 * t.cos() + t * 3.0, 10.0 * t.sin())
        }).collect();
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
