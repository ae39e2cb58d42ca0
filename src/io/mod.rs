//! Reading input files.

pub mod commonroad;
pub mod scenario;
pub mod solution;
pub mod source;
