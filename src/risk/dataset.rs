//! A RiskBench states folder: which scenarios it holds (state files and recording folders) and
//! reading one in whichever format it is.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::InputError;

use super::recording::{self, is_recording};
use super::riskbench::load_state_file;
use super::states::States;

/// Every scenario under `dir`: the state files (`*.json`) in it and the recording folders in or
/// below it (or `dir` itself when it is one), sorted.
pub fn scenario_paths(dir: &Path) -> Result<Vec<PathBuf>, InputError> {
    if is_recording(dir) {
        return Ok(vec![dir.to_path_buf()]);
    }
    let mut out = Vec::new();
    let mut stack = vec![(dir.to_path_buf(), 0usize)];
    while let Some((d, depth)) = stack.pop() {
        let entries = std::fs::read_dir(&d)
            .map_err(|e| InputError::new(d.display().to_string(), "", format!("cannot read the folder: {e}")))?;
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                if is_recording(&p) {
                    out.push(p);
                } else if depth < 6 {
                    stack.push((p, depth + 1));
                }
            } else if depth == 0 && p.extension().is_some_and(|x| x == "json") {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}

/// Reads a scenario: a recording folder (full format, see [`super::recording`]) or a state file.
pub fn load_scenario(path: &Path) -> Result<States, InputError> {
    if is_recording(path) {
        recording::load(path)
    } else {
        load_state_file(path)
    }
}

/// Counts of what was skipped or degraded.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct Counts {
    pub scenarios_read: usize,
    pub scenarios_failed: Vec<String>,
    pub scenarios_without_ground_truth: Vec<String>,
    pub single_observation_actor_frames: usize,
    /// Actor-frames scored.
    #[serde(default)]
    pub actor_frames: usize,
    /// Actor-frames inside the visibility scope, with `--visibility` (the rest are not evaluated).
    #[serde(default)]
    pub actor_frames_visible: Option<usize>,
}

/// The scenarios read from a folder, in path order, and the ones that failed.
#[derive(Debug, Clone, Default)]
pub struct Loaded {
    pub states: Vec<States>,
    pub counts: Counts,
}

impl Loaded {
    /// Collects per-path results; with none read at all (and some paths) the first failure
    /// becomes an error naming the folder.
    pub fn collect(dir: &Path, results: Vec<Result<States, InputError>>) -> Result<Loaded, InputError> {
        let mut out = Loaded::default();
        for r in results {
            match r {
                Ok(s) => out.states.push(s),
                Err(e) => out.counts.scenarios_failed.push(e.to_string()),
            }
        }
        out.counts.scenarios_read = out.states.len();
        if out.states.is_empty() && !out.counts.scenarios_failed.is_empty() {
            return Err(InputError::new(
                dir.display().to_string(),
                "",
                format!(
                    "no scenario could be read ({} failed; the first: {})",
                    out.counts.scenarios_failed.len(),
                    out.counts.scenarios_failed[0]
                ),
            ));
        }
        Ok(out)
    }
}
