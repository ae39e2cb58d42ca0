//! One RiskBench scenario as the identification sees it: per frame, the actors' positions in the
//! ego frame (the ego at the origin heading +x, y to its left), and what a full recording also
//! knows of each actor. Both input formats (state files and recording folders) read into this.

use std::collections::BTreeMap;

use crate::geometry::Vec2;
use crate::scene::AgentClass;

/// Frame rate of RiskBench [Hz].
pub const HZ: f64 = 20.0;

/// One scenario's observations: frames in increasing order, each with its actors' ego-frame
/// positions (sorted by id); and, from the full recording format only, what else is known per
/// (frame, actor).
#[derive(Debug, Clone, PartialEq)]
pub struct States {
    pub name: String,
    pub frames: Vec<(i64, Vec<(String, Vec2)>)>,
    pub observed: BTreeMap<(i64, String), Observed>,
}

/// What a full recording tells about an actor at a frame, in the ego frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observed {
    pub class: AgentClass,
    /// Velocity relative to the ego [m/s].
    pub vel: Vec2,
    /// Heading relative to the ego's [rad].
    pub yaw: f64,
    pub length: f64,
    pub width: f64,
}

impl States {
    /// What the recording knows of `id` at `frame` (always None for state files, without
    /// building a key).
    pub fn observed(&self, frame: i64, id: &str) -> Option<&Observed> {
        if self.observed.is_empty() {
            None
        } else {
            self.observed.get(&(frame, id.to_string()))
        }
    }

    /// The town of the scenario: the prefix of its name up to the first `_` (e.g. `A1`).
    pub fn town(&self) -> &str {
        town_of(&self.name)
    }
}

/// The town of a scenario name: its prefix up to the first `_`.
pub fn town_of(name: &str) -> &str {
    name.split('_').next().unwrap_or(name)
}
