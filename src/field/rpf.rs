//! Road penalty field (RPF), topology-aware:
//! `RPF = lambda_off 1[outside the drivable area] + sum_same lambda_same exp(-dist^2 / (2 sigma_same^2))
//!  + sum_opp lambda_opp exp(-dist^2 / (2 sigma_opp^2))`.
//!
//! The ego's route lanes carry no lane term. Every other lane is split segment by segment into
//! same- or opposite-direction by the sign of its direction against the ego reference path's
//! direction at the reference point nearest to the segment, which keeps the split right at
//! intersections where lanes cross and turn. `dist` is the lateral distance to the centerline
//! (zero term beyond a lane's ends, where its successors take over).

use crate::config::RpfParams;
use crate::geometry::{Polygon, Polyline, Vec2};
use crate::scene::Map;

use super::grid::Grid;
use super::tube::{Foot, Scratch, Tube};

/// The lane term of one lane.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneTerm {
    /// Index of the lane in the map.
    pub lane: usize,
    pub tube: Tube,
    /// Per segment: true when same-direction as the ego.
    pub same: Vec<bool>,
}

/// The road field.
#[derive(Debug, Clone, PartialEq)]
pub struct RpfField {
    pub lanes: Vec<LaneTerm>,
    pub drivable: Vec<Polygon>,
    p: RpfParams,
}

impl RpfField {
    /// The road field of `map` for an ego following `route` along `reference`.
    pub fn new(map: &Map, route: &[usize], reference: &Polyline, p: &RpfParams) -> RpfField {
        let lanes = map
            .lanes
            .iter()
            .enumerate()
            .filter(|(i, _)| !route.contains(i))
            .map(|(i, lane)| {
                let pts = lane.centerline.points();
                let same: Vec<bool> = pts
                    .windows(2)
                    .map(|w| {
                        let mid = (w[0] + w[1]) / 2.0;
                        let tref = reference.tangent_at(reference.project(mid).s);
                        (w[1] - w[0]).dot(&tref) >= 0.0
                    })
                    .collect();
                let sigma = |k: usize| if same[k] { p.sigma_same } else { p.sigma_opp };
                let r = |k: usize| p.cutoff_sigmas * sigma(k);
                let rv = |k: usize| p.cutoff_sigmas * sigma(k).max(sigma(k - 1));
                LaneTerm { lane: i, tube: Tube::new(pts, r, rv), same }
            })
            .collect();
        RpfField { lanes, drivable: map.drivable_polygons().cloned().collect(), p: p.clone() }
    }

    fn lane_value(&self, term: &LaneTerm, f: &Foot) -> f64 {
        let (lambda, sigma) = if term.same[f.seg] { (self.p.lambda_same, self.p.sigma_same) } else { (self.p.lambda_opp, self.p.sigma_opp) };
        if f.d2 > (self.p.cutoff_sigmas * sigma).powi(2) {
            return 0.0;
        }
        lambda * (-f.d2 / (2.0 * sigma * sigma)).exp()
    }

    /// The off-road indicator term at `p`.
    pub fn off_road(&self, p: Vec2) -> f64 {
        if self.drivable.iter().any(|poly| poly.contains(p)) {
            0.0
        } else {
            self.p.lambda_off
        }
    }

    pub fn value(&self, p: Vec2) -> f64 {
        self.value_grad(p).0
    }

    /// Value and gradient (the indicator contributes no gradient).
    pub fn value_grad(&self, p: Vec2) -> (f64, Vec2) {
        let mut v = self.off_road(p);
        let mut g = Vec2::zeros();
        for term in &self.lanes {
            if let Some(f) = term.tube.nearest(p) {
                let val = self.lane_value(term, &f);
                if val > 0.0 {
                    let sigma = if term.same[f.seg] { self.p.sigma_same } else { self.p.sigma_opp };
                    let (_, grad_d2) = term.tube.segs[f.seg].foot_gradients(p, &f);
                    v += val;
                    g += grad_d2 * (-val / (2.0 * sigma * sigma));
                }
            }
        }
        (v, g)
    }

    /// Adds the road field to `out` over `grid`.
    pub fn raster_add(&self, grid: &Grid, scratch: &mut Scratch, out: &mut [f64]) {
        // Off-road: mark cells inside any drivable polygon by scanline fill, then penalise the rest.
        let mut inside = vec![false; grid.len()];
        let mut xs = Vec::new();
        for poly in &self.drivable {
            for j in grid.rows_between(poly.bbox.min.y, poly.bbox.max.y) {
                let y = grid.y0 + (j as f64 + 0.5) * grid.resolution;
                poly.crossings(y, &mut xs);
                xs.sort_by(f64::total_cmp);
                for pair in xs.chunks_exact(2) {
                    for i in grid.cols_between(pair[0], pair[1]) {
                        inside[j * grid.nx + i] = true;
                    }
                }
            }
        }
        for (o, &ins) in out.iter_mut().zip(&inside) {
            if !ins {
                *o += self.p.lambda_off;
            }
        }
        for term in &self.lanes {
            term.tube.raster(grid, scratch, |cell, f| out[cell] += self.lane_value(term, f));
        }
    }
}
