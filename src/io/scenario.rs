//! The scenario TOML format and its validation into a [`Scenario`].
//!
//! ```toml
//! name = "cut_in"
//! dt = 0.1          # s, simulation and planning step
//! duration = 8.0    # s
//!
//! [[map.lanes]]
//! id = "main"
//! centerline = [[0.0, 0.0], [200.0, 0.0]]   # point order = driving direction
//! width = 3.5                                # or left_boundary / right_boundary polylines
//! successors = ["next"]
//! left = { lane = "fast", direction = "same" }
//! speed_limit = 13.9                        # m/s, optional; holds on along a route until another is set
//!
//! [[map.lanes]]
//! id = "turn"
//! connect = ["main", "side"]   # smooth connector from the end of one lane to the start of another
//! width = 3.5
//!
//! [[agents]]
//! id = "car1"
//! class = "car"                # car | truck | bus | motorcycle | bicycle | pedestrian
//! length = 4.6                 # optional: class defaults
//! width = 1.9
//! track = [ { t = 0.0, x = 10.0, y = 3.5, yaw = 0.0, v = 12.0 }, { t = 4.0, x = 58.0, y = 0.0 } ]
//!
//! [ego]
//! x = 0.0
//! y = 0.0
//! yaw = 0.0
//! v = 10.0
//! length = 4.5
//! width = 1.8
//! wheelbase = 2.7
//! desired_speed = 12.0
//! route = ["main", "next"]     # or goal = { x = 150.0, y = 0.0, radius = 3.0 }, or neither
//! ```
//! In a track, `yaw` and `v` may be left out and are then derived from the motion; `vx, vy`
//! (world velocity) and `a` (acceleration) are optional. States between keyframes are linearly
//! interpolated. A single-state track is a static obstacle.

use std::path::Path;

use super::build::build;
use super::raw::RawScenario;
use crate::config::CommonRoadParams;
use crate::error::InputError;
use crate::scene::Scenario;
use crate::source::Source;

/// Reads and validates a scenario file: TOML, or CommonRoad XML when the name ends in `.xml`
/// (imported with the default `[commonroad]` parameters).
pub fn load(path: &Path) -> Result<Scenario, InputError> {
    load_with(path, &CommonRoadParams::default()).map(|(s, _)| s)
}

/// Reads and validates a scenario file, CommonRoad files imported with `params`; also returns the
/// importer's notes for the user (empty for TOML).
pub fn load_with(path: &Path, params: &CommonRoadParams) -> Result<(Scenario, Vec<String>), InputError> {
    if crate::io::commonroad::is_commonroad(path) {
        let import = crate::io::commonroad::load(path, params)?;
        let scenario = build(import.raw, &Source::detached(&path.display().to_string()))?;
        return Ok((scenario, import.notes));
    }
    let (raw, src): (RawScenario, Source) = Source::load(path)?;
    Ok((build(raw, &src)?, vec![]))
}

/// Parses and validates CommonRoad XML text (`file` names it in errors, `name` becomes the
/// scenario's name); also returns the importer's notes.
pub fn parse_commonroad(
    file: &str,
    name: &str,
    text: &str,
    params: &CommonRoadParams,
) -> Result<(Scenario, Vec<String>), InputError> {
    let import = crate::io::commonroad::parse(file, name, text, params)?;
    Ok((build(import.raw, &Source::detached(file))?, import.notes))
}

/// A CommonRoad file as scenario TOML text, with the importer's notes as a header comment.
pub fn commonroad_to_toml(path: &Path, params: &CommonRoadParams) -> Result<(String, Vec<String>), InputError> {
    let import = crate::io::commonroad::load(path, params)?;
    // Validate before writing: what is written must load.
    build(import.raw.clone(), &Source::detached(&path.display().to_string()))?;
    let mut text = format!("# Imported from {} by `planner import commonroad`.\n", path.display());
    for n in &import.notes {
        text.push_str(&format!("# note: {n}\n"));
    }
    text.push('\n');
    text.push_str(
        &toml::to_string(&import.raw)
            .map_err(|e| InputError::new(path.display().to_string(), "", format!("cannot write TOML: {e}")))?,
    );
    Ok((text, import.notes))
}

/// Parses and validates scenario text (`file` names it in errors).
pub fn parse(file: &str, text: &str) -> Result<Scenario, InputError> {
    let (raw, src): (RawScenario, Source) = Source::parse(file, text)?;
    build(raw, &src)
}
