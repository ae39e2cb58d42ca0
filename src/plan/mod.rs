//! The paper's planning interface made real: the MC-Risk field as the cost density of a model
//! predictive controller over a kinematic bicycle, convexified and solved by sequential convex
//! programming with a trust region, each subproblem a sparse QP solved by clarabel.
//!
//! - [`model`]: the bicycle, RK4 discretisation, exact Jacobians.
//! - [`footprint`]: the field over the ego footprint, with gradient and PSD curvature.
//! - [`profile`]: drivable extents and speed caps along the route.
//! - [`qp`]: the QP layout and the persistent clarabel solver.
//! - [`scp`]: the SCP loop, its acceptance test and the braking fallback.

pub mod footprint;
pub mod model;
pub mod obstacles;
pub mod profile;
pub mod qp;
pub mod scp;
pub mod setup;

pub use scp::{plan, Plan, PlanStatus, Problem, SpeedTarget};
