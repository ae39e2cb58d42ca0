//! The ego footprint polygon (parry2d) and the field sampled over it: a smooth max
//! (log-mean-exp, so a uniform field gives its own value) or an area average over points inside the footprint, with its gradient and a
//! positive semi-definite curvature model with respect to the pose (x, y, yaw) of the rear axle.

use nalgebra::{Matrix3, Vector3};
use parry2d_f64::math::Vector as PVec;
use parry2d_f64::query::PointQuery;
use parry2d_f64::shape::ConvexPolygon;

use crate::config::FootprintAggregation;
use crate::field::Field;
use crate::geometry::{heading, left_normal, v2, Vec2};

/// Sample points of the footprint in the body frame (origin at the rear axle, x forward).
#[derive(Debug, Clone, PartialEq)]
pub struct Footprint {
    pub length: f64,
    pub width: f64,
    /// Distance from the rear axle forward to the footprint centre [m].
    pub center_offset: f64,
    pub samples: Vec<Vec2>,
}

/// An aggregate of the field over the footprint at one pose, with its derivatives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aggregate {
    /// The aggregated value R_hat.
    pub value: f64,
    /// The largest sampled value.
    pub peak: f64,
    /// d R_hat / d (x, y, yaw).
    pub grad: Vector3<f64>,
    /// A PSD model of the second derivative.
    pub hess: Matrix3<f64>,
}

/// The footprint risk of the whole field, and of the (selected) agents' part alone (MAF + VRF).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootprintRisk {
    pub total: Aggregate,
    pub agents: Aggregate,
}

impl Aggregate {
    /// No risk.
    pub const ZERO: Aggregate = Aggregate {
        value: 0.0,
        peak: 0.0,
        grad: Vector3::new(0.0, 0.0, 0.0),
        hess: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };
}

impl FootprintRisk {
    /// No risk.
    pub const ZERO: FootprintRisk = FootprintRisk { total: Aggregate::ZERO, agents: Aggregate::ZERO };
}

/// Aggregates sample values and pose gradients.
fn aggregate(vals: &[f64], grads: &[Vector3<f64>], agg: FootprintAggregation, sharpness: f64) -> Aggregate {
    let n_s = vals.len();
    let peak = vals.iter().copied().fold(0.0, f64::max);
    // Weights: softmax for the smooth max, uniform for the average.
    let weights: Vec<f64> = match agg {
        FootprintAggregation::Average => vec![1.0 / n_s as f64; n_s],
        FootprintAggregation::SmoothMax => {
            let e: Vec<f64> = vals.iter().map(|v| (sharpness * (v - peak)).exp()).collect();
            let sum: f64 = e.iter().sum();
            e.iter().map(|x| x / sum).collect()
        }
    };
    let value = match agg {
        FootprintAggregation::Average => vals.iter().sum::<f64>() / n_s as f64,
        // Log-mean-exp: between the mean and the max, equal to both for a uniform field.
        FootprintAggregation::SmoothMax => {
            peak + (vals.iter().map(|v| (sharpness * (v - peak)).exp()).sum::<f64>() / n_s as f64).ln() / sharpness
        }
    };
    let grad: Vector3<f64> = weights.iter().zip(grads).map(|(w, g)| g * *w).sum();
    // Gauss-Newton curvature of each sample (R = r^2 gives grad grad^T / (2 R)), plus for the
    // smooth max the (PSD) spread of the sample gradients.
    let mut hess = Matrix3::zeros();
    for ((w, g), v) in weights.iter().zip(grads).zip(vals) {
        hess += g * g.transpose() * (w / (2.0 * v.max(1e-3)));
        if agg == FootprintAggregation::SmoothMax {
            let d = g - grad;
            hess += d * d.transpose() * (w * sharpness);
        }
    }
    Aggregate { value, peak, grad, hess }
}

impl Footprint {
    /// A rectangle `length` x `width` centred `center_offset` ahead of the rear axle, sampled on
    /// an `n_long` x `n_lat` grid of points inside it (cell centres, tested against the parry2d
    /// polygon). A degenerate rectangle (a side under 2 mm, which input validation rejects) gets
    /// no polygon and keeps every grid point.
    pub fn new(length: f64, width: f64, center_offset: f64, n_long: usize, n_lat: usize) -> Footprint {
        let (hl, hw) = (length / 2.0, width / 2.0);
        let corners = [PVec::new(hl, -hw), PVec::new(hl, hw), PVec::new(-hl, hw), PVec::new(-hl, -hw)];
        // parry's hull panics on a (nearly) flat point set, so a degenerate box gets none.
        let sized = hl.min(hw) >= 1e-3;
        let polygon = sized.then(|| ConvexPolygon::from_convex_hull(&corners)).flatten();
        let inside = |p: PVec| match &polygon {
            Some(poly) => poly.contains_local_point(p),
            None => true,
        };
        let mut samples = Vec::with_capacity(n_long * n_lat);
        for i in 0..n_long {
            for j in 0..n_lat {
                let p = PVec::new(
                    -hl + length * (i as f64 + 0.5) / n_long as f64,
                    -hw + width * (j as f64 + 0.5) / n_lat as f64,
                );
                if inside(p) {
                    samples.push(v2(p.x + center_offset, p.y));
                }
            }
        }
        Footprint { length, width, center_offset, samples }
    }

    /// World corners at pose (x, y, yaw) of the rear axle.
    pub fn corners(&self, x: f64, y: f64, yaw: f64) -> [Vec2; 4] {
        crate::geometry::box_corners(self.center(x, y, yaw), yaw, self.length, self.width)
    }

    /// The footprint centre at pose (x, y, yaw).
    pub fn center(&self, x: f64, y: f64, yaw: f64) -> Vec2 {
        v2(x, y) + heading(yaw) * self.center_offset
    }

    /// R_hat at pose (x, y, yaw) with gradient and PSD curvature, for the whole field and for
    /// the agents' part.
    /// `tau` selects the field that many seconds into the prediction (see `Field::value_grad_split_at`).
    #[allow(clippy::too_many_arguments)]
    pub fn risk(
        &self,
        field: &Field,
        x: f64,
        y: f64,
        yaw: f64,
        tau: Option<f64>,
        agg: FootprintAggregation,
        sharpness: f64,
    ) -> FootprintRisk {
        self.risk_selected(field, x, y, yaw, tau, None, agg, sharpness)
    }

    /// As [`Footprint::risk`], the agents' part counting only the agents `selected` marks.
    #[allow(clippy::too_many_arguments)]
    pub fn risk_selected(
        &self,
        field: &Field,
        x: f64,
        y: f64,
        yaw: f64,
        tau: Option<f64>,
        selected: Option<&[bool]>,
        agg: FootprintAggregation,
        sharpness: f64,
    ) -> FootprintRisk {
        self.risk_samples(field, x, y, yaw, tau, selected, None, agg, sharpness).0
    }

    /// As [`Footprint::risk_selected`], with the total's value and world gradient at each sample
    /// (what [`Footprint::risk_curvature`] differentiates). The total counts each agent at its
    /// `cost_weights` entry (indexed like `field.agents`; 1 without).
    #[allow(clippy::too_many_arguments)]
    pub fn risk_samples(
        &self,
        field: &Field,
        x: f64,
        y: f64,
        yaw: f64,
        tau: Option<f64>,
        selected: Option<&[bool]>,
        cost_weights: Option<&[f64]>,
        agg: FootprintAggregation,
        sharpness: f64,
    ) -> (FootprintRisk, Vec<(f64, Vec2)>) {
        let (h, n) = (heading(yaw), left_normal(heading(yaw)));
        let n_s = self.samples.len();
        let (mut tv, mut tg, mut av, mut ag) =
            (Vec::with_capacity(n_s), Vec::with_capacity(n_s), Vec::with_capacity(n_s), Vec::with_capacity(n_s));
        let mut world = Vec::with_capacity(n_s);
        let points = self.samples.iter().map(|b| v2(x, y) + h * b.x + n * b.y);
        let splits = field.value_grad_split_masked_at_points(points, tau, selected, cost_weights);
        for (b, s) in self.samples.iter().zip(splits) {
            // dp/dyaw for a body point b = b.x n - b.y h.
            let dp_dyaw = n * b.x - h * b.y;
            let pose = |g: Vec2| Vector3::new(g.x, g.y, g.dot(&dp_dyaw));
            let (value, grad) = s.cost;
            world.push((value, grad));
            tv.push(value);
            tg.push(pose(grad));
            av.push(s.agents.0);
            ag.push(pose(s.agents.1));
        }
        let risk =
            FootprintRisk { total: aggregate(&tv, &tg, agg, sharpness), agents: aggregate(&av, &ag, agg, sharpness) };
        (risk, world)
    }
}

/// Which second-order model of the footprint risk the QP gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Curvature {
    /// Each sample's analytic Hessian of the field ([`Field::cost_hessian`]) carried through the
    /// pose and the aggregation, PSD-projected ([`Footprint::risk_curvature`]): one more field
    /// pass per sample, a model that is right where the field is curved. Cold plans, which
    /// iterate to convergence, use it.
    Analytic,
    /// The Gauss-Newton model the aggregate carries ([`Aggregate::hess`]), free with the value.
    /// Warm-started cycles, which take one step from the previous cycle's optimum, use it.
    GaussNewton,
}

impl Footprint {
    /// A curvature model of the whole field's R_hat at pose (x, y, yaw) of the rear axle: each
    /// sample's analytic Hessian of the field, carried through the pose (including the samples'
    /// turning with yaw) and the aggregation, then projected onto the positive semi-definite
    /// matrices (negative curvature clipped to zero). `at_samples` are the total's values and
    /// gradients at the samples, as [`Footprint::risk_samples`] gives for the same
    /// `cost_weights`.
    #[allow(clippy::too_many_arguments)]
    pub fn risk_curvature(
        &self,
        field: &Field,
        x: f64,
        y: f64,
        yaw: f64,
        tau: Option<f64>,
        cost_weights: Option<&[f64]>,
        at_samples: &[(f64, Vec2)],
        agg: FootprintAggregation,
        sharpness: f64,
    ) -> Matrix3<f64> {
        let (h, n) = (heading(yaw), left_normal(heading(yaw)));
        let n_s = self.samples.len();
        let (mut vals, mut grads, mut hess) =
            (Vec::with_capacity(n_s), Vec::with_capacity(n_s), Vec::with_capacity(n_s));
        for (b, &(f, g)) in self.samples.iter().zip(at_samples) {
            let p = v2(x, y) + h * b.x + n * b.y;
            let hp = field.cost_hessian(p, tau, cost_weights);
            // p = (x, y) + R(yaw) b: dp/dyaw = n b.x - h b.y, d2p/dyaw2 = -(h b.x + n b.y).
            let dp = n * b.x - h * b.y;
            let ddp = -(h * b.x + n * b.y);
            let jac = nalgebra::Matrix2x3::new(1.0, 0.0, dp.x, 0.0, 1.0, dp.y);
            let mut hs: Matrix3<f64> = jac.transpose() * hp * jac;
            hs[(2, 2)] += g.dot(&ddp);
            vals.push(f);
            grads.push(Vector3::new(g.x, g.y, g.dot(&dp)));
            hess.push(hs);
        }
        let peak = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let weights: Vec<f64> = match agg {
            FootprintAggregation::Average => vec![1.0 / n_s as f64; n_s],
            FootprintAggregation::SmoothMax => {
                let e: Vec<f64> = vals.iter().map(|v| (sharpness * (v - peak)).exp()).collect();
                let sum: f64 = e.iter().sum();
                e.iter().map(|x| x / sum).collect()
            }
        };
        let grad: Vector3<f64> = weights.iter().zip(&grads).map(|(w, g)| g * *w).sum();
        let mut total = Matrix3::zeros();
        for ((w, g), hs) in weights.iter().zip(&grads).zip(&hess) {
            total += hs * *w;
            if agg == FootprintAggregation::SmoothMax {
                let d = g - grad;
                total += d * d.transpose() * (w * sharpness);
            }
        }
        let eig = ((total + total.transpose()) * 0.5).symmetric_eigen();
        let clipped = eig.eigenvalues.map(|l| l.max(0.0));
        eig.eigenvectors * Matrix3::from_diagonal(&clipped) * eig.eigenvectors.transpose()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_lie_inside_the_footprint() {
        let f = Footprint::new(4.5, 1.8, 1.35, 5, 3);
        assert_eq!(f.samples.len(), 15);
        for s in &f.samples {
            assert!((s.x - 1.35).abs() < 2.25 && s.y.abs() < 0.9);
        }
        let c = f.corners(0.0, 0.0, 0.0);
        assert!((c[0] - v2(1.35 + 2.25, -0.9)).norm() < 1e-12);
    }
}
