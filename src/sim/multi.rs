//! Every ego of a scenario at once (CommonRoad files with several planning problems): one closed
//! loop per ego, stepped together on the scenario's clock; before each step every ego sees the
//! others, as they have driven so far, as traffic.

use super::closed_loop::{ClosedLoop, ReplayOptions};
use super::metrics::Report;
use super::trace::Trace;
use crate::config::Config;
use crate::error::InputError;
use crate::scene::{Agent, Scenario};

/// The name another ego goes by in a run: `ego <planning problem id>` (or its position).
pub fn ego_name(problem: Option<i64>, index: usize) -> String {
    match problem {
        Some(id) => format!("ego {id}"),
        None => format!("ego {index}"),
    }
}

/// Runs every ego of `scenario` (the main one first) and reports on each.
pub fn replay_all(
    scenario: &Scenario,
    cfg: &Config,
    opts: &ReplayOptions,
    source: &str,
) -> Result<Vec<(Report, Trace)>, InputError> {
    let egos = scenario.egos();
    let mut loops = egos
        .iter()
        .map(|(e, ..)| ClosedLoop::for_ego(scenario, e, cfg, *opts, source))
        .collect::<Result<Vec<_>, _>>()?;
    if loops.len() == 1 {
        return Ok(loops.into_iter().map(ClosedLoop::run).collect());
    }
    let names: Vec<String> = egos.iter().enumerate().map(|(i, (_, id, _))| ego_name(*id, i)).collect();
    let others = |agents: &[Agent], i: usize| -> Vec<Agent> {
        agents.iter().enumerate().filter(|(j, _)| *j != i).map(|(_, a)| a.clone()).collect()
    };
    let n_steps = (scenario.duration / scenario.dt).round() as usize;
    for k in 0..=n_steps {
        let agents: Vec<Agent> = loops.iter().zip(&names).map(|(l, n)| l.as_agent(n)).collect();
        for (i, l) in loops.iter_mut().enumerate() {
            if !l.is_done() && l.next_step() == k {
                l.set_companions(others(&agents, i));
                l.step();
            }
        }
        if loops.iter().all(ClosedLoop::is_done) {
            break;
        }
    }
    // Each report sees the others' whole drives.
    let agents: Vec<Agent> = loops.iter().zip(&names).map(|(l, n)| l.as_agent(n)).collect();
    Ok(loops
        .into_iter()
        .enumerate()
        .map(|(i, mut l)| {
            l.set_companions(others(&agents, i));
            l.finish()
        })
        .collect())
}
