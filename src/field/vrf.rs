//! Vulnerable-road-user field (VRF): a forward-biased anisotropic kernel,
//! `VRF = H / ((d_par / (gamma_v + k_pl |v_par|))^2 + (d_perp / (delta_v + k_pw |v_perp|))^2 + 1)`,
//! centred `mu_f = lambda_f |v_par|` ahead of the VRU along its heading.

use crate::config::VrfParams;
use crate::geometry::{heading, left_normal, Mat2, Vec2};
use crate::scene::{AgentClass, AgentState};

use super::grid::Grid;

/// The field of one VRU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VrfField {
    /// Kernel centre (shifted forward) [m].
    pub centre: Vec2,
    /// Heading unit vector t_k.
    pub t: Vec2,
    /// Longitudinal and lateral extents [m].
    pub length: f64,
    pub width: f64,
    pub h: f64,
    /// World velocity [m/s], for moving the kernel in time.
    pub vel: Vec2,
}

impl VrfField {
    pub fn new(state: &AgentState, class: AgentClass, p: &VrfParams) -> VrfField {
        let t = heading(state.yaw);
        let v_par = state.vel.dot(&t);
        let v_perp = (state.vel - t * v_par).norm();
        let shape = if class == AgentClass::Bicycle { p.bicycle } else { p.pedestrian };
        VrfField {
            centre: state.pos + t * (p.lambda_f * v_par.abs()),
            t,
            length: shape.gamma_v + p.k_pl * v_par.abs(),
            width: shape.delta_v + p.k_pw * v_perp,
            h: p.h,
            vel: state.vel,
        }
    }

    /// The field `tau` seconds ahead: the kernel moved along the VRU's velocity.
    pub fn at_time(&self, tau: f64) -> VrfField {
        VrfField { centre: self.centre + self.vel * tau, ..*self }
    }

    #[inline]
    pub fn value(&self, p: Vec2) -> f64 {
        let d = p - self.centre;
        let a = d.dot(&self.t) / self.length;
        let b = (d.y * self.t.x - d.x * self.t.y) / self.width;
        self.h / (a * a + b * b + 1.0)
    }

    pub fn value_grad(&self, p: Vec2) -> (f64, Vec2) {
        let d = p - self.centre;
        let n = left_normal(self.t);
        let (a, b) = (d.dot(&self.t), d.dot(&n));
        let (l2, w2) = (self.length * self.length, self.width * self.width);
        let den = a * a / l2 + b * b / w2 + 1.0;
        let v = self.h / den;
        let grad_q = self.t * (2.0 * a / l2) + n * (2.0 * b / w2);
        (v, grad_q * (-v / den))
    }

    /// Hessian at `p`: with `den = 1 + d^T M d` (`M = t t^T / l^2 + n n^T / w^2`), the value
    /// `H / den` has Hessian `2 H g g^T / den^3 - 2 H M / den^2`, `g = 2 M d`.
    pub fn hessian(&self, p: Vec2) -> Mat2 {
        let d = p - self.centre;
        let n = left_normal(self.t);
        let (l2, w2) = (self.length * self.length, self.width * self.width);
        let m = self.t * self.t.transpose() / l2 + n * n.transpose() / w2;
        let den = 1.0 + d.dot(&(m * d));
        let g = m * d * 2.0;
        g * g.transpose() * (2.0 * self.h / (den * den * den)) - m * (2.0 * self.h / (den * den))
    }

    pub fn raster_add(&self, grid: &Grid, out: &mut [f64]) {
        let (tx, ty) = (self.t.x / self.length, self.t.y / self.length);
        let (nx, ny) = (-self.t.y / self.width, self.t.x / self.width);
        for j in 0..grid.ny {
            let dy = grid.y0 + (j as i64 as f64 + 0.5) * grid.resolution - self.centre.y;
            let row = &mut out[j * grid.nx..(j + 1) * grid.nx];
            let dx0 = grid.x0 + 0.5 * grid.resolution - self.centre.x;
            for (i, cell) in row.iter_mut().enumerate() {
                let dx = dx0 + i as i64 as f64 * grid.resolution;
                let a = dx * tx + dy * ty;
                let b = dx * nx + dy * ny;
                *cell += self.h / (a * a + b * b + 1.0);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::v2;
    use approx::assert_relative_eq;

    #[test]
    fn standing_pedestrian_hand_values() {
        let s = AgentState { t: 0.0, pos: v2(0.0, 0.0), yaw: 0.0, v: 0.0, vel: Vec2::zeros(), acc: 0.0 };
        let f = VrfField::new(&s, AgentClass::Pedestrian, &VrfParams::default());
        assert_relative_eq!(f.value(v2(0.0, 0.0)), 150.0);
        // One gamma_v ahead: H / 2; one delta_v aside: H / 2.
        assert_relative_eq!(f.value(v2(1.0, 0.0)), 75.0);
        assert_relative_eq!(f.value(v2(0.0, 0.8)), 75.0);
        // (2/1)^2 + (1.6/0.8)^2 + 1 = 9.
        assert_relative_eq!(f.value(v2(2.0, 1.6)), 150.0 / 9.0);
    }

    #[test]
    fn walking_pedestrian_peak_is_shifted_forward() {
        // 1.4 m/s along +y: centre shifted by 0.5 * 1.4 = 0.7 m, length 1 + 1.4 = 2.4 m.
        let s = AgentState {
            t: 0.0,
            pos: v2(3.0, 4.0),
            yaw: std::f64::consts::FRAC_PI_2,
            v: 1.4,
            vel: v2(0.0, 1.4),
            acc: 0.0,
        };
        let f = VrfField::new(&s, AgentClass::Pedestrian, &VrfParams::default());
        assert_relative_eq!(f.centre, v2(3.0, 4.7), epsilon = 1e-12);
        assert_relative_eq!(f.value(v2(3.0, 4.7)), 150.0);
        assert_relative_eq!(f.value(v2(3.0, 4.7 + 2.4)), 75.0, epsilon = 1e-9);
    }
}
