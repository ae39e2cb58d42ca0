//! The bird's-eye-view grid: cell geometry and per-cell storage.

use serde::Serialize;

use crate::geometry::{v2, Aabb, Vec2};

/// A regular grid of square cells; values are sampled at cell centres, row-major from the
/// lower-left corner (`index = j * nx + i`, x grows with i, y with j).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Grid {
    /// Lower-left corner of the grid [m].
    pub x0: f64,
    pub y0: f64,
    /// Cell size [m].
    pub resolution: f64,
    pub nx: usize,
    pub ny: usize,
}

impl Grid {
    /// A grid of `size_x` x `size_y` metres centred on `centre`.
    pub fn centred(centre: Vec2, size_x: f64, size_y: f64, resolution: f64) -> Grid {
        let nx = (size_x / resolution).round().max(1.0) as usize;
        let ny = (size_y / resolution).round().max(1.0) as usize;
        Grid {
            x0: centre.x - nx as f64 * resolution / 2.0,
            y0: centre.y - ny as f64 * resolution / 2.0,
            resolution,
            nx,
            ny,
        }
    }

    pub fn len(&self) -> usize {
        self.nx * self.ny
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Centre of cell (i, j).
    #[inline]
    pub fn center(&self, i: usize, j: usize) -> Vec2 {
        // Signed conversions are one instruction each; unsigned 64-bit ones take several.
        v2(self.x0 + (i as i64 as f64 + 0.5) * self.resolution, self.y0 + (j as i64 as f64 + 0.5) * self.resolution)
    }

    /// The extent covered by the cells.
    pub fn extent(&self) -> Aabb {
        Aabb {
            min: v2(self.x0, self.y0),
            max: v2(self.x0 + self.nx as f64 * self.resolution, self.y0 + self.ny as f64 * self.resolution),
        }
    }

    /// Row range whose centres lie in [ymin, ymax] (empty when outside).
    pub fn rows_between(&self, ymin: f64, ymax: f64) -> std::ops::Range<usize> {
        index_range(ymin, ymax, self.y0, self.resolution, self.ny)
    }

    /// Column range whose centres lie in [xmin, xmax].
    pub fn cols_between(&self, xmin: f64, xmax: f64) -> std::ops::Range<usize> {
        index_range(xmin, xmax, self.x0, self.resolution, self.nx)
    }
}

fn index_range(lo: f64, hi: f64, origin: f64, res: f64, n: usize) -> std::ops::Range<usize> {
    if hi.partial_cmp(&lo).is_none_or(|o| o.is_lt()) {
        return 0..0;
    }
    // Multiplying by the inverse may round differently from dividing; callers pad their
    // bounds and test cells exactly, so a boundary cell is never lost.
    let inv = 1.0 / res;
    let a = ceil((lo - origin) * inv - 0.5).max(0.0);
    let b = floor((hi - origin) * inv - 0.5) + 1.0;
    if b <= 0.0 || a >= n as f64 {
        return 0..0;
    }
    (a as usize)..(b.min(n as f64) as usize).max(a as usize)
}

/// `f64::floor` without a libm call (baseline x86-64 has no rounding instruction); exact for
/// |x| < 2^52, which grid indices always are.
#[inline]
fn floor(x: f64) -> f64 {
    let t = x.clamp(-4.5e15, 4.5e15) as i64 as f64;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

#[inline]
fn ceil(x: f64) -> f64 {
    -floor(-x)
}

/// Summary statistics of a layer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Stats {
    pub min: f64,
    pub max: f64,
    pub mean: f64,
}

impl Stats {
    pub fn of(values: &[f64]) -> Stats {
        let (mut min, mut max, mut sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
        for &v in values {
            min = min.min(v);
            max = max.max(v);
            sum += v;
        }
        Stats { min, max, mean: sum / values.len().max(1) as f64 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn centred_grid_geometry() {
        let g = Grid::centred(v2(10.0, 0.0), 100.0, 50.0, 0.5);
        assert_eq!((g.nx, g.ny), (200, 100));
        assert_eq!(g.center(0, 0), v2(-39.75, -24.75));
        assert_eq!(g.cols_between(-40.0, -39.0), 0..2);
        assert_eq!(g.cols_between(-100.0, -90.0), 0..0);
        assert_eq!(g.rows_between(24.0, 100.0), 98..100);
    }
}
