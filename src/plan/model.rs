//! Kinematic bicycle model at the rear axle: state (x, y, yaw, v, steer), input (acceleration,
//! steering rate); `x' = v cos yaw, y' = v sin yaw, yaw' = v tan(steer) / L, v' = a, steer' = w`.
//! Discretised with one RK4 step; the Jacobians are the exact derivatives of that RK4 map.

use nalgebra::{SMatrix, SVector};

use crate::geometry::Vec2;
use crate::scene::{Pose, VehicleState};

pub type State = SVector<f64, 5>;
pub type Input = SVector<f64, 2>;
pub type StateJac = SMatrix<f64, 5, 5>;
pub type InputJac = SMatrix<f64, 5, 2>;

/// Indices into [`State`].
pub const X: usize = 0;
pub const Y: usize = 1;
pub const YAW: usize = 2;
pub const V: usize = 3;
pub const STEER: usize = 4;

/// The model state of a vehicle state.
pub fn to_state(s: &VehicleState) -> State {
    State::new(s.pose.rear_axle.x, s.pose.rear_axle.y, s.pose.yaw, s.v, s.steer)
}

/// The vehicle state of a model state.
pub fn vehicle_state(x: &State) -> VehicleState {
    VehicleState { pose: pose(x), v: x[V], steer: x[STEER] }
}

/// The pose of a model state.
pub fn pose(x: &State) -> Pose {
    Pose { rear_axle: Vec2::new(x[X], x[Y]), yaw: x[YAW] }
}

/// The kinematic bicycle of wheelbase `wheelbase` [m].
/// Which entries of [`Bicycle::step_jac`]'s state Jacobian can be nonzero (row: next state,
/// column: state). The derivative depends on neither x nor y, so their columns are those of the
/// identity; speed and steering angle are integrators of their inputs. Every other entry is
/// exactly zero for every state and input, so the QP leaves it out of its pattern.
pub const STATE_JAC_PATTERN: [[bool; 5]; 5] = [
    [true, false, true, true, true],
    [false, true, true, true, true],
    [false, false, true, true, true],
    [false, false, false, true, false],
    [false, false, false, false, true],
];
/// The same for the input Jacobian (columns: acceleration, steering rate).
pub const INPUT_JAC_PATTERN: [[bool; 2]; 5] = [[true, true], [true, true], [true, true], [true, false], [false, true]];

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bicycle {
    pub wheelbase: f64,
}

impl Bicycle {
    /// Continuous dynamics.
    pub fn deriv(&self, x: &State, u: &Input) -> State {
        let (yaw, v, steer) = (x[YAW], x[V], x[STEER]);
        State::new(v * yaw.cos(), v * yaw.sin(), v * steer.tan() / self.wheelbase, u[0], u[1])
    }

    /// Jacobians of the continuous dynamics.
    pub fn deriv_jac(&self, x: &State) -> (StateJac, InputJac) {
        let (yaw, v, steer) = (x[YAW], x[V], x[STEER]);
        let mut a = StateJac::zeros();
        a[(X, YAW)] = -v * yaw.sin();
        a[(X, V)] = yaw.cos();
        a[(Y, YAW)] = v * yaw.cos();
        a[(Y, V)] = yaw.sin();
        a[(YAW, V)] = steer.tan() / self.wheelbase;
        a[(YAW, STEER)] = v / (self.wheelbase * steer.cos().powi(2));
        let mut b = InputJac::zeros();
        b[(V, 0)] = 1.0;
        b[(STEER, 1)] = 1.0;
        (a, b)
    }

    /// One RK4 step of length `h`.
    pub fn step(&self, x: &State, u: &Input, h: f64) -> State {
        let k1 = self.deriv(x, u);
        let k2 = self.deriv(&(x + k1 * (h / 2.0)), u);
        let k3 = self.deriv(&(x + k2 * (h / 2.0)), u);
        let k4 = self.deriv(&(x + k3 * h), u);
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
    }

    /// One RK4 step and its exact Jacobians with respect to the state and the input.
    pub fn step_jac(&self, x: &State, u: &Input, h: f64) -> (State, StateJac, InputJac) {
        let i = StateJac::identity();
        let k1 = self.deriv(x, u);
        let (a1, b) = self.deriv_jac(x);
        let x2 = x + k1 * (h / 2.0);
        let k2 = self.deriv(&x2, u);
        let (a2, _) = self.deriv_jac(&x2);
        let x3 = x + k2 * (h / 2.0);
        let k3 = self.deriv(&x3, u);
        let (a3, _) = self.deriv_jac(&x3);
        let x4 = x + k3 * h;
        let k4 = self.deriv(&x4, u);
        let (a4, _) = self.deriv_jac(&x4);
        // Stage sensitivities: dk/dx and dk/du through the intermediate states (b is constant).
        let k1x = a1;
        let k1u = b;
        let k2x = a2 * (i + k1x * (h / 2.0));
        let k2u = a2 * (k1u * (h / 2.0)) + b;
        let k3x = a3 * (i + k2x * (h / 2.0));
        let k3u = a3 * (k2u * (h / 2.0)) + b;
        let k4x = a4 * (i + k3x * h);
        let k4u = a4 * (k3u * h) + b;
        let next = x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        let ax = i + (k1x + k2x * 2.0 + k3x * 2.0 + k4x) * (h / 6.0);
        let bu = (k1u + k2u * 2.0 + k3u * 2.0 + k4u) * (h / 6.0);
        (next, ax, bu)
    }

    /// States from `x0` under `inputs`, `inputs.len() + 1` of them.
    pub fn rollout(&self, x0: &State, inputs: &[Input], h: f64) -> Vec<State> {
        let mut out = Vec::with_capacity(inputs.len() + 1);
        let mut x = *x0;
        out.push(x);
        for u in inputs {
            x = self.step(&x, u, h);
            out.push(x);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn sample() -> (Bicycle, State, Input) {
        (Bicycle { wheelbase: 2.7 }, State::new(1.0, -2.0, 0.4, 8.0, 0.15), Input::new(0.7, -0.2))
    }

    #[test]
    fn jacobians_match_finite_differences() {
        let (m, x, u) = sample();
        let h = 0.1;
        let (_, ax, bu) = m.step_jac(&x, &u, h);
        let eps = 1e-6;
        for j in 0..5 {
            let mut dx = State::zeros();
            dx[j] = eps;
            let col = (m.step(&(x + dx), &u, h) - m.step(&(x - dx), &u, h)) / (2.0 * eps);
            for r in 0..5 {
                assert_relative_eq!(ax[(r, j)], col[r], epsilon = 1e-7);
            }
        }
        for j in 0..2 {
            let mut du = Input::zeros();
            du[j] = eps;
            let col = (m.step(&x, &(u + du), h) - m.step(&x, &(u - du), h)) / (2.0 * eps);
            for r in 0..5 {
                assert_relative_eq!(bu[(r, j)], col[r], epsilon = 1e-7);
            }
        }
    }

    /// The entries outside the patterns are exactly zero, at states and inputs of every sign
    /// (the QP drops them from its pattern), and those inside are not all zero.
    #[test]
    fn jacobians_are_zero_outside_their_patterns() {
        let m = Bicycle { wheelbase: 2.9 };
        let mut rng = crate::rng::Rng::new(7);
        let mut seen = ([[false; 5]; 5], [[false; 2]; 5]);
        for _ in 0..200 {
            let mut r = |a: f64, b: f64| rng.uniform(a, b);
            let x = State::new(r(-50.0, 50.0), r(-50.0, 50.0), r(-4.0, 4.0), r(-2.0, 30.0), r(-0.6, 0.6));
            let u = Input::new(r(-8.0, 4.0), r(-0.5, 0.5));
            let (_, ax, bu) = m.step_jac(&x, &u, r(0.02, 0.3));
            for i in 0..5 {
                for j in 0..5 {
                    assert!(STATE_JAC_PATTERN[i][j] || ax[(i, j)] == 0.0, "state jacobian ({i}, {j}) = {}", ax[(i, j)]);
                    seen.0[i][j] |= ax[(i, j)] != 0.0;
                }
                for j in 0..2 {
                    assert!(INPUT_JAC_PATTERN[i][j] || bu[(i, j)] == 0.0, "input jacobian ({i}, {j}) = {}", bu[(i, j)]);
                    seen.1[i][j] |= bu[(i, j)] != 0.0;
                }
            }
        }
        assert_eq!(seen, (STATE_JAC_PATTERN, INPUT_JAC_PATTERN), "every entry of the patterns occurs");
    }

    #[test]
    fn one_step_matches_a_fine_rk4_rollout() {
        let (m, x, u) = sample();
        let coarse = m.step(&x, &u, 0.1);
        let fine = m.rollout(&x, &[u; 100], 0.001);
        assert!((coarse - fine[100]).norm() < 1e-6, "{}", (coarse - fine[100]).norm());
    }

    #[test]
    fn straight_line_and_circle() {
        let m = Bicycle { wheelbase: 2.5 };
        let xs = m.rollout(&State::new(0.0, 0.0, 0.0, 10.0, 0.0), &[Input::zeros(); 10], 0.1);
        assert_relative_eq!(xs[10][X], 10.0, epsilon = 1e-12);
        // Constant steering: circle of radius L / tan(steer), yaw rate v tan(steer) / L.
        let steer: f64 = 0.2;
        let xs = m.rollout(&State::new(0.0, 0.0, 0.0, 5.0, steer), &[Input::zeros(); 20], 0.1);
        assert_relative_eq!(xs[20][YAW], 2.0 * 5.0 * steer.tan() / 2.5, epsilon = 1e-9);
        let r = 2.5 / steer.tan();
        assert_relative_eq!((xs[20].fixed_rows::<2>(0) - nalgebra::Vector2::new(0.0, r)).norm(), r, epsilon = 1e-6);
    }
}
