//! Reading input files.

pub mod scenario;
pub mod source;
