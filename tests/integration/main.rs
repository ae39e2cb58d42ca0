//! All integration tests, built as one binary to keep link time low.

mod cli;
mod common;
mod commonroad;
mod fields;
mod inputs;
mod plan;
mod predict;
mod replay;
mod risk;
mod risk_eval;
