//! The paper's planning interface made real: the MC-Risk field as the cost density of a model
//! predictive controller over a kinematic bicycle, convexified and solved by sequential convex
//! programming with a trust region, each subproblem a sparse QP solved by clarabel.
//!
//! - [`model`]: the bicycle, RK4 discretisation, exact Jacobians.
//! - [`footprint`]: the field over the ego footprint, with gradient and PSD curvature.
//! - [`profile`]: drivable extents and speed caps along the route; [`placement`]: the route
//!   bent through a goal region the lane centre misses.
//! - [`obstacles`]: the predicted agents' keep-out circles.
//! - [`snapshot`]: what the ego perceives at a planning instant.
//! - [`problem`]: one planning problem; [`trajectory`]: a trajectory on it, with its cost.
//! - [`terms`]: the cost terms, each with its value and its QP model.
//! - [`layout`], [`qp`], [`clarabel`]: the QP's variables, its assembly and its solver.
//! - [`trust`], [`guess`], [`scp`]: trust region, initial guesses and the SCP loop.
//! - [`safety`]: the exact check of a plan against the predicted agents, and its alternatives.
//! - [`planner`]: the planner that owns all of it; [`speed`]: the speed it aims for.

pub mod clarabel;
pub mod footprint;
pub mod guess;
pub mod layout;
pub mod model;
pub mod obstacles;
pub mod placement;
pub mod planner;
pub mod problem;
pub mod profile;
pub mod qp;
pub mod safety;
pub mod scp;
pub mod snapshot;
pub mod speed;
pub mod terms;
pub mod trajectory;
pub mod trust;

pub use guess::SpeedTarget;
pub use planner::Planner;
pub use problem::Problem;
pub use scp::{Plan, PlanStatus};
pub use snapshot::{Observer, Perception, Snapshot};
