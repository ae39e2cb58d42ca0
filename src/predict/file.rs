//! External predictions from a JSON file, in the shape of QCNet / Argoverse 2 output:
//!
//! ```json
//! {
//!   "t0": 0.0,
//!   "dt": 0.1,
//!   "agents": {
//!     "car1": {
//!       "trajectories": [ [[x, y], [x, y], ...], ... ],
//!       "probabilities": [0.7, 0.3],
//!       "scales": [ [[sx, sy], ...], ... ]
//!     }
//!   }
//! }
//! ```
//! `trajectories` holds K modes of T future steps in the world frame (step k at time
//! `t0 + (k + 1) dt`, so the current position is not repeated); `probabilities` K non-negative
//! weights, renormalised to sum 1; `scales` (optional) the per-step spread, kept for reference.
//! The file applies at time `t0`; at another time the agents fall back to the built-in predictors.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use super::{Context, Mode, ModePoint};
use crate::bounds as b;
use crate::error::InputError;
use crate::geometry::v2;
use crate::scene::AgentState;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAgent {
    trajectories: Vec<Vec<[f64; 2]>>,
    probabilities: Vec<f64>,
    #[serde(default)]
    scales: Option<Vec<Vec<[f64; 2]>>>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    t0: f64,
    dt: f64,
    agents: BTreeMap<String, RawAgent>,
}

/// One agent's modes from a file: normalised probabilities and world-frame trajectories.
#[derive(Debug, Clone, PartialEq)]
pub struct FileAgent {
    pub probabilities: Vec<f64>,
    pub trajectories: Vec<Vec<[f64; 2]>>,
}

/// Predictions read from a file, validated.
#[derive(Debug, Clone, PartialEq)]
pub struct FilePredictions {
    pub t0: f64,
    pub dt: f64,
    pub agents: BTreeMap<String, FileAgent>,
}

impl FilePredictions {
    pub fn load(path: &Path) -> Result<Self, InputError> {
        let file = path.display().to_string();
        let text =
            std::fs::read_to_string(path).map_err(|e| InputError::new(&file, "", format!("cannot read file: {e}")))?;
        Self::parse(&file, &text)
    }

    pub fn parse(file: &str, text: &str) -> Result<Self, InputError> {
        b::at(file, "", b::text_size(text))?;
        let raw: RawFile = serde_json::from_str(text).map_err(|e| InputError {
            file: file.to_string(),
            position: Some((e.line(), e.column())),
            field: String::new(),
            message: e.to_string(),
        })?;
        let err = |field: String, msg: &str| InputError::new(file, field, msg);
        b::at(file, "dt", b::within(raw.dt, b::MIN_PREDICTION_DT, b::MAX_PREDICTION_DT, "a prediction step [s]"))?;
        b::at(file, "t0", b::within(raw.t0, -b::MAX_TIME, b::MAX_TIME, "a time [s]"))?;
        b::at(file, "agents", b::count(raw.agents.len(), b::MAX_ITEMS, "agents"))?;
        let mut agents = BTreeMap::new();
        for (id, a) in raw.agents {
            let base = format!("agents.{id}");
            if a.trajectories.is_empty() {
                return Err(err(format!("{base}.trajectories"), "expected at least one mode"));
            }
            b::at(file, format!("{base}.trajectories"), b::count(a.trajectories.len(), b::MAX_MODES, "modes"))?;
            if a.probabilities.len() != a.trajectories.len() {
                return Err(err(format!("{base}.probabilities"), "expected one probability per trajectory"));
            }
            if a.probabilities.iter().any(|&p| !(p >= 0.0 && p.is_finite()))
                || a.probabilities.iter().sum::<f64>() <= 0.0
            {
                return Err(err(format!("{base}.probabilities"), "expected finite weights >= 0 with a positive sum"));
            }
            let steps = a.trajectories[0].len();
            for (k, tr) in a.trajectories.iter().enumerate() {
                if tr.is_empty() || tr.len() != steps {
                    return Err(err(
                        format!("{base}.trajectories[{k}]"),
                        "expected every mode to have the same, non-zero number of steps",
                    ));
                }
                if tr.iter().flatten().any(|c| !c.is_finite()) {
                    return Err(err(format!("{base}.trajectories[{k}]"), "expected finite coordinates"));
                }
                b::at(file, format!("{base}.trajectories[{k}]"), b::count(tr.len(), b::MAX_MODE_STEPS, "steps"))?;
                for (j, p) in tr.iter().enumerate() {
                    let at = format!("{base}.trajectories[{k}][{j}]");
                    b::at(file, at, b::coordinate(p[0]).and(b::coordinate(p[1])))?;
                }
            }
            if let Some(sc) = &a.scales {
                if sc.len() != a.trajectories.len() || sc.iter().any(|s| s.len() != steps) {
                    return Err(err(format!("{base}.scales"), "expected the same shape as trajectories"));
                }
            }
            let total: f64 = a.probabilities.iter().sum();
            let probabilities = a.probabilities.iter().map(|p| p / total).collect();
            agents.insert(id, FileAgent { probabilities, trajectories: a.trajectories });
        }
        Ok(Self { t0: raw.t0, dt: raw.dt, agents })
    }

    /// The modes for agent `id` when predicting at `ctx.t0`, cut to the horizon; `None` when the
    /// file does not cover this agent or time.
    pub fn modes_for(&self, id: &str, ctx: &Context<'_>, now: &AgentState) -> Option<Vec<Mode>> {
        if (ctx.t0 - self.t0).abs() > 1e-6 {
            return None;
        }
        let a = self.agents.get(id)?;
        let modes = a
            .probabilities
            .iter()
            .zip(&a.trajectories)
            .map(|(&p, tr)| {
                let mut points = vec![ModePoint { t: 0.0, pos: now.pos, v: now.v }];
                for (k, xy) in tr.iter().enumerate() {
                    let t = (k + 1) as f64 * self.dt;
                    if t > ctx.params.horizon + 1e-9 {
                        break;
                    }
                    let pos = v2(xy[0], xy[1]);
                    let v = (pos - points.last().expect("starts with the observed point").pos).norm() / self.dt;
                    points.push(ModePoint { t, pos, v });
                }
                // The first speed is the observed one; later speeds from the point spacing.
                Mode { probability: p, points }
            })
            .collect();
        Some(super::top_k(modes, ctx.params.modes))
    }
}
