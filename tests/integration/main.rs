//! All integration tests, built as one binary to keep link time low.

mod architecture;
mod cli;
mod common;
mod commonroad;
mod corpus;
mod fields;
mod fuzz_regressions;
mod inputs;
mod pictures;
mod plan;
mod predict;
mod reference;
mod replay;
mod risk;
mod risk_eval;
mod routing;
mod safety;
