//! RiskBench input files: the per-scenario state files (ego-frame positions at 20 Hz, no classes,
//! no speeds), the ground truth and the prediction files.
//!
//! A state file is `{ "<frame>": { "<actor>": [u, v] } }`, u to the ego's right and v ahead, in
//! metres. In our frame the ego sits at the origin heading +x: x = v, y = -u.

use std::collections::BTreeMap;
use std::path::Path;

use crate::bounds as b;
use crate::error::InputError;
use crate::geometry::v2;

use super::metrics::{GroundTruth, PerTriple};
use super::states::States;

fn read(path: &Path) -> Result<String, InputError> {
    std::fs::read_to_string(path)
        .map_err(|e| InputError::new(path.display().to_string(), "", format!("cannot read file: {e}")))
}

fn json_error(file: &str, e: serde_json::Error) -> InputError {
    InputError {
        file: file.to_string(),
        position: Some((e.line(), e.column())),
        field: String::new(),
        message: e.to_string(),
    }
}

/// Reads a state file; the scenario name is the file stem.
pub fn load_state_file(path: &Path) -> Result<States, InputError> {
    let text = read(path)?;
    let name = path.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    parse_state_file(&path.display().to_string(), &name, &text)
}

/// Parses state-file text; a malformed frame is an error naming the frame and actor.
pub fn parse_state_file(file: &str, name: &str, text: &str) -> Result<States, InputError> {
    b::at(file, "", b::text_size(text))?;
    let raw: BTreeMap<String, BTreeMap<String, serde_json::Value>> =
        serde_json::from_str(text).map_err(|e| json_error(file, e))?;
    b::at(file, String::new(), b::count(raw.len(), b::MAX_FRAMES, "frames"))?;
    let mut frames = Vec::with_capacity(raw.len());
    for (fk, actors) in raw {
        let frame: i64 =
            fk.parse().map_err(|_| InputError::new(file, fk.clone(), "expected an integer frame number as the key"))?;
        b::at(file, fk.clone(), b::within(frame as f64, 0.0, b::MAX_FRAME as f64, "a frame number").map(|_| ()))?;
        b::at(file, fk.clone(), b::count(actors.len(), b::MAX_ITEMS, "actors"))?;
        let mut list = Vec::with_capacity(actors.len());
        for (id, v) in actors {
            let pos = v.as_array().filter(|a| a.len() == 2).and_then(|a| Some((a[0].as_f64()?, a[1].as_f64()?)));
            match pos {
                Some((u, fwd)) if b::coordinate(u).is_ok() && b::coordinate(fwd).is_ok() => {
                    list.push((id, v2(fwd, -u)))
                }
                _ => {
                    return Err(InputError::new(
                        file,
                        format!("{fk}.{id}"),
                        "expected a position [u, v] of two numbers within 100 km of the ego",
                    ))
                }
            }
        }
        frames.push((frame, list));
    }
    frames.sort_by_key(|f| f.0);
    Ok(States { name: name.to_string(), frames, observed: BTreeMap::new() })
}

/// Reads the ground truth: risky ids and critical frames.
pub fn load_ground_truth(risk: &Path, critical: &Path) -> Result<GroundTruth, InputError> {
    let (rf, cf) = (risk.display().to_string(), critical.display().to_string());
    let r: BTreeMap<String, Vec<String>> = serde_json::from_str(&read(risk)?).map_err(|e| json_error(&rf, e))?;
    let c: BTreeMap<String, i64> = serde_json::from_str(&read(critical)?).map_err(|e| json_error(&cf, e))?;
    Ok(GroundTruth { risky: r.into_iter().map(|(k, v)| (k, v.into_iter().collect())).collect(), critical: c })
}

/// Reads a RiskBench prediction file `{scenario: {"<frame>": {actor: bool}}}` (frame keys must be
/// integers).
pub fn load_predictions(path: &Path) -> Result<PerTriple<bool>, InputError> {
    serde_json::from_str(&read(path)?).map_err(|e| json_error(&path.display().to_string(), e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_into_the_ego_frame() {
        let text = r#"{"2": {"a": [1.0, 11.0]}, "1": {"a": [1.0, 10.0], "b": [0.0, 5.0]}, "3": {"a": [1.0, 12.0]}}"#;
        let s = parse_state_file("s.json", "s", text).unwrap();
        assert_eq!(s.frames.iter().map(|f| f.0).collect::<Vec<_>>(), [1, 2, 3]);
        assert_eq!(s.frames[0].1[0].1, v2(10.0, -1.0));
    }

    #[test]
    fn malformed_frames_are_named() {
        let e = parse_state_file("s.json", "s", r#"{"1": {"a": [1.0]}}"#).unwrap_err();
        assert_eq!(e.field, "1.a");
        let e = parse_state_file("s.json", "s", r#"{"x": {}}"#).unwrap_err();
        assert_eq!(e.field, "x");
        let e = parse_state_file("s.json", "s", r#"{"1": {"a": [1.0, "z"]}}"#).unwrap_err();
        assert!(e.to_string().contains("two numbers within 100 km"));
    }
}
