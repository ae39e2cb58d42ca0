//! The Kalman baseline's filter: constant velocity on (x, y, vx, vy) with white-noise
//! acceleration, updated with each ego-frame position.

use crate::geometry::Vec2;

/// Constant-velocity Kalman filter on (x, y, vx, vy), white-noise acceleration.
#[derive(Debug, Clone)]
pub struct Kalman {
    /// State (x, y, vx, vy) in the ego frame [m, m/s].
    pub x: [f64; 4],
    p: [[f64; 4]; 4],
    /// Time of the last update [s].
    pub t: f64,
    /// White-noise acceleration [m/s^2] and position measurement noise [m].
    accel_noise: f64,
    pos_noise: f64,
}

impl Kalman {
    /// Initial velocity variance [m^2/s^2]: the first velocity is unknown.
    const VEL_VARIANCE: f64 = 100.0;

    /// A filter at rest at the first measurement `z` at time `t`.
    pub fn new(z: Vec2, t: f64, accel_noise: f64, pos_noise: f64) -> Kalman {
        let mut p = [[0.0; 4]; 4];
        p[0][0] = pos_noise.powi(2);
        p[1][1] = pos_noise.powi(2);
        p[2][2] = Self::VEL_VARIANCE;
        p[3][3] = Self::VEL_VARIANCE;
        Kalman { x: [z.x, z.y, 0.0, 0.0], p, t, accel_noise, pos_noise }
    }

    pub fn update(&mut self, z: Vec2, t: f64) {
        let dt = (t - self.t).max(0.0);
        self.t = t;
        let f = nalgebra::Matrix4::new(1.0, 0.0, dt, 0.0, 0.0, 1.0, 0.0, dt, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let q = self.accel_noise.powi(2);
        let (d2, d3, d4) = (dt * dt, dt * dt * dt / 2.0, dt.powi(4) / 4.0);
        let qm = nalgebra::Matrix4::new(d4, 0.0, d3, 0.0, 0.0, d4, 0.0, d3, d3, 0.0, d2, 0.0, 0.0, d3, 0.0, d2) * q;
        let x = f * nalgebra::Vector4::from(self.x);
        let p = f * nalgebra::Matrix4::from(self.p) * f.transpose() + qm;
        let h = nalgebra::Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let s = h * p * h.transpose() + nalgebra::Matrix2::identity() * self.pos_noise.powi(2);
        let Some(s_inv) = s.try_inverse() else { return };
        let k = p * h.transpose() * s_inv;
        let y = nalgebra::Vector2::new(z.x, z.y) - h * x;
        let x = x + k * y;
        let p = (nalgebra::Matrix4::identity() - k * h) * p;
        self.x = [x[0], x[1], x[2], x[3]];
        self.p = p.into();
    }
}
