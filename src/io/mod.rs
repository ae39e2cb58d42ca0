//! Reading and writing scenario files: the scenario TOML format ([`scenario`], the document in
//! [`raw`], validated by [`build`] and [`map`]), CommonRoad XML ([`commonroad`]) and CommonRoad
//! solution files ([`solution`]).

pub mod build;
pub mod commonroad;
pub mod limits;
pub mod map;
pub mod raw;
pub mod scenario;
pub mod solution;
