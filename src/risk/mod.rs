//! Risk identification and its evaluation (the paper's experiments): actor scores from the
//! field and baselines, the RiskBench input, and the metric suite.

pub mod boxes;
pub mod cv;
pub mod dataset;
pub mod kalman;
pub mod mc_risk;
pub mod method;
pub mod metrics;
pub mod recording;
pub mod riskbench;
pub mod scene;
pub mod scope;
pub mod scores;
pub mod search;
pub mod states;
pub mod table;
pub mod tracks;
pub mod visibility;
