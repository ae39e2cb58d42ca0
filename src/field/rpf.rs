//! Road penalty field (RPF), topology-aware:
//! `RPF = lambda_off 1[outside the drivable area] + sum_same lambda_same exp(-dist^2 / (2 sigma_same^2))
//!  + sum_opp lambda_opp exp(-dist^2 / (2 sigma_opp^2))`.
//!
//! The ego's route lanes carry no lane term. Every other lane is split segment by segment into
//! same- or opposite-direction by the sign of its direction against the ego reference path's
//! direction at the reference point nearest to the segment, which keeps the split right at
//! intersections where lanes cross and turn. `dist` is the lateral distance to the centerline
//! (zero term beyond a lane's ends, where its successors take over). Segments of other lanes
//! that run along the ego's own reference path (within a quarter lane width, heading within
//! about 18 degrees), where lanes merge into or split from the route, belong to the ego's lane
//! and carry no term either.

use crate::config::RpfParams;
use crate::geometry::{Mat2, Polygon, Polyline, Vec2};
use crate::scene::Map;

use super::exp::exp_neg;
use super::grid::Grid;
use super::tube::{Foot, Scratch, Tube};

/// How a lane segment relates to the ego's direction of travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    Same,
    Opposite,
    /// The segment runs along the ego's own reference path (a lane merging into or splitting
    /// from the route): part of the ego's lane, no term.
    Ego,
}

/// The lane term of one lane.
#[derive(Debug, Clone, PartialEq)]
pub struct LaneTerm {
    /// Index of the lane in the map.
    pub lane: usize,
    pub tube: Tube,
    /// Per segment: its direction class.
    pub direction: Vec<Direction>,
}

/// The road field.
#[derive(Debug, Clone, PartialEq)]
pub struct RpfField {
    pub lanes: Vec<LaneTerm>,
    pub drivable: Vec<Polygon>,
    /// Non-drivable areas inside it (cut out).
    pub blocked: Vec<Polygon>,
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
                let direction: Vec<Direction> = pts
                    .windows(2)
                    .map(|w| {
                        let mid = (w[0] + w[1]) / 2.0;
                        let pr = reference.project(mid);
                        let cos = (w[1] - w[0]).normalize().dot(&reference.tangent_at(pr.s));
                        if pr.d.abs() < lane.width / 4.0 && cos > 0.95 {
                            Direction::Ego
                        } else if cos >= 0.0 {
                            Direction::Same
                        } else {
                            Direction::Opposite
                        }
                    })
                    .collect();
                let sigma = |k: usize| match direction[k] {
                    Direction::Same => p.sigma_same,
                    Direction::Opposite => p.sigma_opp,
                    Direction::Ego => 0.0,
                };
                let r = |k: usize| p.cutoff_sigmas * sigma(k);
                let rv = |k: usize| p.cutoff_sigmas * sigma(k).max(sigma(k - 1));
                LaneTerm { lane: i, tube: Tube::new(pts, r, rv), direction }
            })
            .collect();
        RpfField {
            lanes,
            drivable: map.drivable_polygons().cloned().collect(),
            blocked: map.blocked.clone(),
            p: p.clone(),
        }
    }

    /// Height and spread of a segment's term (`None` for the ego's own lane).
    fn shape(&self, d: Direction) -> Option<(f64, f64)> {
        match d {
            Direction::Same => Some((self.p.lambda_same, self.p.sigma_same)),
            Direction::Opposite => Some((self.p.lambda_opp, self.p.sigma_opp)),
            Direction::Ego => None,
        }
    }

    fn lane_value(&self, term: &LaneTerm, f: &Foot) -> f64 {
        match self.shape(term.direction[f.seg]) {
            Some((lambda, sigma)) if f.d2 <= (self.p.cutoff_sigmas * sigma).powi(2) => {
                lambda * exp_neg(-f.d2 / (2.0 * sigma * sigma))
            }
            _ => 0.0,
        }
    }

    /// The off-road indicator term at `p`.
    pub fn off_road(&self, p: Vec2) -> f64 {
        if self.drivable.iter().any(|poly| poly.contains(p)) && !self.blocked.iter().any(|b| b.contains(p)) {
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
                let (lv, lg) = self.lane_value_grad_at(term, p, &f);
                v += lv;
                g += lg;
            }
        }
        (v, g)
    }

    /// One lane term's value and gradient at `p`, whose foot on that lane is `f`.
    pub fn lane_value_grad_at(&self, term: &LaneTerm, p: Vec2, f: &Foot) -> (f64, Vec2) {
        let val = self.lane_value(term, f);
        match (val > 0.0, self.shape(term.direction[f.seg])) {
            (true, Some((_, sigma))) => {
                let (_, grad_d2) = term.tube.segs[f.seg].foot_gradients(p, f);
                (val, grad_d2 * (-val / (2.0 * sigma * sigma)))
            }
            _ => (0.0, Vec2::zeros()),
        }
    }

    /// One lane term's Hessian at `p`, whose foot on that lane is `f`: `lambda exp(-D / (2
    /// sigma^2))` chained through the squared distance `D`.
    pub fn lane_hessian_at(&self, term: &LaneTerm, p: Vec2, f: &Foot) -> Mat2 {
        let val = self.lane_value(term, f);
        match (val > 0.0, self.shape(term.direction[f.seg])) {
            (true, Some((_, sigma))) => {
                let seg = &term.tube.segs[f.seg];
                let (_, gd) = seg.foot_gradients(p, f);
                let inv_s2 = 1.0 / (sigma * sigma);
                gd * gd.transpose() * (0.25 * val * inv_s2 * inv_s2) - seg.foot_hessian_d2(f) * (0.5 * val * inv_s2)
            }
            _ => Mat2::zeros(),
        }
    }

    /// Adds the road field to `out` over `grid`.
    pub fn raster_add(&self, grid: &Grid, scratch: &mut Scratch, out: &mut [f64]) {
        // Off-road: mark cells inside any drivable polygon by scanline fill, unmark those inside a
        // blocked area, then penalise the rest.
        let mut inside = vec![false; grid.len()];
        for poly in &self.drivable {
            fill(poly, grid, &mut inside, true);
        }
        for poly in &self.blocked {
            fill(poly, grid, &mut inside, false);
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

/// Sets `mask` to `value` at the cells whose centres `poly` contains (the rule of
/// [`Polygon::contains`]: inside when c0 <= x < c1 for a pair of crossings).
fn fill(poly: &Polygon, grid: &Grid, mask: &mut [bool], value: bool) {
    let mut xs = Vec::new();
    for j in grid.rows_between(poly.bbox().min.y, poly.bbox().max.y) {
        let y = grid.y0 + (j as f64 + 0.5) * grid.resolution;
        poly.crossings(y, &mut xs);
        xs.sort_by(f64::total_cmp);
        for pair in xs.chunks_exact(2) {
            for i in grid.cols_between(pair[0] - grid.resolution, pair[1] + grid.resolution) {
                let x = grid.center(i, j).x;
                if pair[0] <= x && x < pair[1] {
                    mask[j * grid.nx + i] = value;
                }
            }
        }
    }
}
