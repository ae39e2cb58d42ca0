//! Closed-loop replay: the [`ClosedLoop`] steps a scenario at its own time step, replanning on a
//! cadence; [`metrics`] turns the [`Trace`] into a report; [`idm`] makes traffic react.

pub mod closed_loop;
pub mod idm;
pub mod metrics;
pub mod multi;
pub mod trace;

pub use closed_loop::{ClosedLoop, ReplayOptions};
pub use metrics::{Report, Timing};
pub use multi::replay_all;
pub use trace::{StepLog, Trace};

use crate::config::Config;
use crate::error::InputError;
use crate::scene::Scenario;

/// Runs the closed loop from start to end (`source` names the scenario in errors).
pub fn replay(
    scenario: &Scenario,
    cfg: &Config,
    opts: &ReplayOptions,
    source: &str,
) -> Result<(Report, Trace), InputError> {
    Ok(ClosedLoop::new(scenario, cfg, *opts, source)?.run())
}
