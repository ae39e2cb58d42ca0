//! RiskBench input: the per-scenario state files (ego-frame positions at 20 Hz, no classes, no
//! speeds), the ground truth and prediction files, and the causal tracks built from the states.
//!
//! A state file is `{ "<frame>": { "<actor>": [u, v] } }`, u to the ego's right and v ahead, in
//! metres. In our frame the ego sits at the origin heading +x: x = v, y = -u.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::InputError;
use crate::geometry::{v2, Vec2};

use super::metrics::{GroundTruth, PerTriple};

/// Frame rate of RiskBench [Hz].
pub const HZ: f64 = 20.0;

/// One scenario's observations: frames in increasing order, each with its actors' ego-frame
/// positions; and, from the full recording format only, what else is known per (frame, actor).
#[derive(Debug, Clone, PartialEq)]
pub struct States {
    pub name: String,
    pub frames: Vec<(i64, Vec<(String, Vec2)>)>,
    pub observed: BTreeMap<(i64, String), Observed>,
}

/// What a full recording tells about an actor at a frame, in the ego frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observed {
    pub class: crate::scene::AgentClass,
    /// Velocity relative to the ego [m/s].
    pub vel: Vec2,
    /// Heading relative to the ego's [rad].
    pub yaw: f64,
    pub length: f64,
    pub width: f64,
}

fn read(path: &Path) -> Result<String, InputError> {
    std::fs::read_to_string(path)
        .map_err(|e| InputError::new(path.display().to_string(), "", format!("cannot read file: {e}")))
}

fn json_error(path: &Path, e: serde_json::Error) -> InputError {
    InputError {
        file: path.display().to_string(),
        position: Some((e.line(), e.column())),
        field: String::new(),
        message: e.to_string(),
    }
}

impl States {
    /// Reads a scenario: a recording folder (full format, see [`super::recording`]) or a state file.
    pub fn load_any(path: &Path) -> Result<States, InputError> {
        if super::recording::is_recording(path) {
            super::recording::load(path)
        } else {
            Self::load(path)
        }
    }

    /// Reads a state file; the scenario name is the file stem.
    pub fn load(path: &Path) -> Result<States, InputError> {
        let text = read(path)?;
        let name = path.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        Self::parse(&path.display().to_string(), &name, &text)
    }

    /// Parses state-file text; a malformed frame is an error naming the frame and actor.
    pub fn parse(file: &str, name: &str, text: &str) -> Result<States, InputError> {
        let raw: BTreeMap<String, BTreeMap<String, serde_json::Value>> =
            serde_json::from_str(text).map_err(|e| InputError {
                file: file.to_string(),
                position: Some((e.line(), e.column())),
                field: String::new(),
                message: e.to_string(),
            })?;
        let mut frames = Vec::with_capacity(raw.len());
        for (fk, actors) in raw {
            let frame: i64 = fk
                .parse()
                .map_err(|_| InputError::new(file, fk.clone(), "expected an integer frame number as the key"))?;
            let mut list = Vec::with_capacity(actors.len());
            for (id, v) in actors {
                let pos = v.as_array().filter(|a| a.len() == 2).and_then(|a| Some((a[0].as_f64()?, a[1].as_f64()?)));
                match pos {
                    Some((u, fwd)) if u.is_finite() && fwd.is_finite() => list.push((id, v2(fwd, -u))),
                    _ => {
                        return Err(InputError::new(
                            file,
                            format!("{fk}.{id}"),
                            "expected a position [u, v] of two finite numbers",
                        ))
                    }
                }
            }
            frames.push((frame, list));
        }
        frames.sort_by_key(|f| f.0);
        Ok(States { name: name.to_string(), frames, observed: BTreeMap::new() })
    }
}

/// Reads the ground truth: risky ids and critical frames.
pub fn load_ground_truth(risk: &Path, critical: &Path) -> Result<GroundTruth, InputError> {
    let r: BTreeMap<String, Vec<String>> = serde_json::from_str(&read(risk)?).map_err(|e| json_error(risk, e))?;
    let c: BTreeMap<String, i64> = serde_json::from_str(&read(critical)?).map_err(|e| json_error(critical, e))?;
    Ok(GroundTruth { risky: r.into_iter().map(|(k, v)| (k, v.into_iter().collect())).collect(), critical: c })
}

/// Reads a RiskBench prediction file `{scenario: {frame: {actor: bool}}}`.
pub fn load_predictions(path: &Path) -> Result<PerTriple<bool>, InputError> {
    serde_json::from_str(&read(path)?).map_err(|e| json_error(path, e))
}

/// What a tracker knows of one actor at one frame, causally.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    pub pos: Vec2,
    /// Velocity relative to the ego frame [m/s] (zero with a single observation).
    pub vel: Vec2,
    /// Observations used.
    pub observations: usize,
}

/// Causal tracks: at each frame, for each actor seen, its position and a velocity fitted by
/// least squares over its observations in the last `window` seconds (frames <= t only).
pub fn tracks(states: &States, window: f64) -> Vec<(i64, Vec<(String, Track)>)> {
    let mut history: BTreeMap<&str, Vec<(f64, Vec2)>> = BTreeMap::new();
    let mut out = Vec::with_capacity(states.frames.len());
    for (frame, actors) in &states.frames {
        let t = *frame as f64 / HZ;
        let mut now = Vec::with_capacity(actors.len());
        for (id, p) in actors {
            let h = history.entry(id.as_str()).or_default();
            h.push((t, *p));
            h.retain(|(ti, _)| t - ti <= window + 1e-9);
            now.push((id.clone(), Track { pos: *p, vel: fit_velocity(h), observations: h.len() }));
        }
        out.push((*frame, now));
    }
    out
}

/// Least-squares slope of position over time.
fn fit_velocity(h: &[(f64, Vec2)]) -> Vec2 {
    if h.len() < 2 {
        return Vec2::zeros();
    }
    let n = h.len() as f64;
    let tm = h.iter().map(|x| x.0).sum::<f64>() / n;
    let pm = h.iter().map(|x| x.1).sum::<Vec2>() / n;
    let (mut num, mut den) = (Vec2::zeros(), 0.0);
    for (t, p) in h {
        num += (p - pm) * (t - tm);
        den += (t - tm) * (t - tm);
    }
    if den > 0.0 {
        num / den
    } else {
        Vec2::zeros()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_tracks() {
        let text = r#"{"2": {"a": [1.0, 11.0]}, "1": {"a": [1.0, 10.0], "b": [0.0, 5.0]}, "3": {"a": [1.0, 12.0]}}"#;
        let s = States::parse("s.json", "s", text).unwrap();
        assert_eq!(s.frames[0].0, 1);
        assert_eq!(s.frames[0].1[0].1, v2(10.0, -1.0));
        let tr = tracks(&s, 0.5);
        // 1 m per frame at 20 Hz ahead: 20 m/s along +x.
        let a = &tr[2].1[0].1;
        assert!((a.vel - v2(20.0, 0.0)).norm() < 1e-9 && a.observations == 3);
        let b = &tr[0].1[1].1;
        assert_eq!((b.vel, b.observations), (Vec2::zeros(), 1));
    }

    #[test]
    fn malformed_frames_are_named() {
        let e = States::parse("s.json", "s", r#"{"1": {"a": [1.0]}}"#).unwrap_err();
        assert_eq!(e.field, "1.a");
        let e = States::parse("s.json", "s", r#"{"x": {}}"#).unwrap_err();
        assert_eq!(e.field, "x");
        let e = States::parse("s.json", "s", r#"{"1": {"a": [1.0, "z"]}}"#).unwrap_err();
        assert!(e.to_string().contains("two finite numbers"));
    }
}
