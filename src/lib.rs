//! planner: the MC-Risk multi-component risk field (motorized agents, vulnerable road users,
//! road topology) and the tools around it.
//!
//! - [`scene`]: map, agents and ego; [`io`] reads scenario and config files.
//! - [`predict`]: multimodal prediction behind one trait.
//! - [`field`]: MAF, VRF, RPF and their composition, as values, gradients and grids.
//! - [`plot`]: SVG pictures.

pub mod bounds;
pub mod config;
pub mod contact;
pub mod error;
pub mod field;
pub mod geometry;
pub mod hull;
pub mod io;
pub mod plan;
pub mod plot;
pub mod predict;
pub mod record;
pub mod risk;
pub mod rng;
pub mod routing;
pub mod scene;
pub mod sim;
pub mod source;

pub use config::Config;
pub use error::InputError;
