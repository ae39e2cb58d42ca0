//! RiskBench's full per-frame recording format (the CARLA logs of the complete dataset), as its
//! public sample shows: a scenario folder holds `ego_data/<frame>.json` and
//! `actors_data/<frame>.json` (frame numbers as file names, e.g. `00000042.json`), and may hold
//! `actor_attribute.json`.
//!
//! - `ego_data`: `location {x, y, z}`, `rotation {pitch, yaw, roll}` (degrees), `velocity {x, y,
//!   z}`, `compass` (degrees, 0 = north = CARLA's -y; used when `rotation` is absent),
//!   `cord_bounding_box {cord_0..cord_7: [x, y, z]}`.
//! - `actors_data`: actor id -> the same fields and a `type`: `vehicle` and `pedestrian` are read
//!   (a pedestrian's heading is its velocity's); `obstacle`, `traffic_light` and the id lists are
//!   not actors here.
//! - `actor_attribute.json`: `{"vehicle": {id: {type_id, attributes: {base_type, special_type,
//!   number_of_wheels}}}, "pedestrian": {...}}` refines vehicle classes (car, truck, bus, van as
//!   car, motorcycle, bicycle). Without it a vehicle is a car, a two-wheeler when narrower than 1 m.
//!
//! CARLA's frame is left-handed (y to the right of x); ours is right-handed, so y and yaw change
//! sign. Each frame becomes ego-frame positions (the ego at the origin heading +x), as the state
//! files give, plus what the recording also knows: class, size, heading and the velocity relative
//! to the ego (the difference of the world velocities, rotated into the ego frame).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::InputError;
use crate::geometry::{v2, Vec2};
use crate::scene::AgentClass;

use super::states::{Observed, States};

/// Whether `dir` is a recording folder (it has `actors_data/` and `ego_data/`).
pub fn is_recording(dir: &Path) -> bool {
    dir.join("actors_data").is_dir() && dir.join("ego_data").is_dir()
}

/// The scenario name RiskBench's ground truth uses: `<basic>_<variant>` for a folder
/// `<basic>/variant_scenario/<variant>`, else the folder's own name.
pub fn scenario_name(dir: &Path) -> String {
    let name = |p: &Path| p.file_name().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
    match dir.parent() {
        Some(parent) if name(parent) == "variant_scenario" => {
            let basic = parent.parent().map(name).unwrap_or_default();
            format!("{basic}_{}", name(dir))
        }
        _ => name(dir),
    }
}

fn read_json(path: &Path) -> Result<Value, InputError> {
    let file = path.display().to_string();
    let text =
        std::fs::read_to_string(path).map_err(|e| InputError::new(&file, "", format!("cannot read file: {e}")))?;
    serde_json::from_str(&text).map_err(|e| InputError {
        file,
        position: Some((e.line(), e.column())),
        field: String::new(),
        message: e.to_string(),
    })
}

/// The frame files of a folder, by frame number.
fn frame_files(dir: &Path) -> Result<BTreeMap<i64, PathBuf>, InputError> {
    let mut out = BTreeMap::new();
    let entries = std::fs::read_dir(dir)
        .map_err(|e| InputError::new(dir.display().to_string(), "", format!("cannot read the folder: {e}")))?;
    for e in entries.flatten() {
        let p = e.path();
        if p.extension().is_none_or(|x| x != "json") {
            continue;
        }
        let stem = p.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_default();
        let frame: i64 = stem.parse().map_err(|_| {
            InputError::new(
                p.display().to_string(),
                "",
                "expected a frame number as the file name (e.g. 00000042.json)",
            )
        })?;
        out.insert(frame, p);
    }
    Ok(out)
}

struct Fields<'a> {
    file: &'a str,
    prefix: String,
}

impl Fields<'_> {
    fn err(&self, field: &str, msg: &str) -> InputError {
        let f = if self.prefix.is_empty() { field.to_string() } else { format!("{}.{field}", self.prefix) };
        InputError::new(self.file, f, msg)
    }

    fn num(&self, v: &Value, path: &[&str]) -> Result<f64, InputError> {
        let mut cur = v;
        for p in path {
            cur = cur.get(p).ok_or_else(|| self.err(&path.join("."), "expected this field (a number)"))?;
        }
        cur.as_f64().filter(|x| x.is_finite()).ok_or_else(|| self.err(&path.join("."), "expected a finite number"))
    }

    /// A CARLA vector as ours (y flipped).
    fn vec(&self, v: &Value, key: &str) -> Result<Vec2, InputError> {
        Ok(v2(self.num(v, &[key, "x"])?, -self.num(v, &[key, "y"])?))
    }

    /// (length, width) from the bottom corners of `cord_bounding_box`, when present.
    fn size(&self, v: &Value) -> Result<Option<(f64, f64)>, InputError> {
        let Some(b) = v.get("cord_bounding_box") else { return Ok(None) };
        let corner = |k: &str| -> Result<Vec2, InputError> {
            let c = b.get(k).and_then(|c| c.as_array()).filter(|a| a.len() >= 2);
            let xy = c.and_then(|a| Some(v2(a[0].as_f64()?, a[1].as_f64()?)));
            xy.ok_or_else(|| self.err(&format!("cord_bounding_box.{k}"), "expected a corner [x, y, z]"))
        };
        let (c0, c2, c4) = (corner("cord_0")?, corner("cord_2")?, corner("cord_4")?);
        let (a, b) = ((c2 - c0).norm(), (c4 - c0).norm());
        Ok(Some((a.max(b), a.min(b))))
    }
}

/// The ego's state in our world frame.
struct Pose {
    pos: Vec2,
    yaw: f64,
    vel: Vec2,
}

fn ego_pose(f: &Fields, v: &Value) -> Result<Pose, InputError> {
    let yaw_deg = match v.get("rotation") {
        Some(_) => f.num(v, &["rotation", "yaw"])?,
        // The compass reads 0 towards CARLA's -y, clockwise: CARLA yaw = compass - 90.
        None => f.num(v, &["compass"])? - 90.0,
    };
    Ok(Pose { pos: f.vec(v, "location")?, yaw: -yaw_deg.to_radians(), vel: f.vec(v, "velocity")? })
}

/// Vehicle classes from `actor_attribute.json` (absent file: none).
fn vehicle_classes(dir: &Path) -> Result<BTreeMap<String, AgentClass>, InputError> {
    let path = dir.join("actor_attribute.json");
    if !path.exists() {
        return Ok(BTreeMap::new());
    }
    let v = read_json(&path)?;
    let mut out = BTreeMap::new();
    if let Some(vehicles) = v.get("vehicle").and_then(|x| x.as_object()) {
        for (id, a) in vehicles {
            let attr = |k: &str| {
                a.pointer(&format!("/attributes/{k}")).and_then(|x| x.as_str()).unwrap_or("").to_ascii_lowercase()
            };
            let class = match (attr("base_type").as_str(), attr("special_type").as_str()) {
                ("truck", _) => AgentClass::Truck,
                ("bus", _) => AgentClass::Bus,
                ("motorcycle", _) | (_, "motorcycle") => AgentClass::Motorcycle,
                ("bicycle", _) => AgentClass::Bicycle,
                _ if attr("number_of_wheels") == "2" => AgentClass::Motorcycle,
                _ => AgentClass::Car,
            };
            out.insert(id.clone(), class);
        }
    }
    Ok(out)
}

/// Reads a recording folder into ego-frame states with what the recording knows of each actor.
pub fn load(dir: &Path) -> Result<States, InputError> {
    let ego_files = frame_files(&dir.join("ego_data"))?;
    let actor_files = frame_files(&dir.join("actors_data"))?;
    if actor_files.is_empty() {
        return Err(InputError::new(dir.join("actors_data").display().to_string(), "", "expected frame files"));
    }
    let classes = vehicle_classes(dir)?;
    let mut states = States { name: scenario_name(dir), frames: Vec::new(), observed: BTreeMap::new() };
    for (frame, apath) in &actor_files {
        let file = apath.display().to_string();
        let Some(epath) = ego_files.get(frame) else {
            return Err(InputError::new(&file, "", format!("no ego_data file for frame {frame}")));
        };
        let efile = epath.display().to_string();
        let ego = ego_pose(&Fields { file: &efile, prefix: String::new() }, &read_json(epath)?)?;
        let (c, s) = (ego.yaw.cos(), ego.yaw.sin());
        // World to ego frame: rotate by -yaw.
        let to_ego = |w: Vec2| v2(c * w.x + s * w.y, -s * w.x + c * w.y);
        let actors = read_json(apath)?;
        let Some(map) = actors.as_object() else {
            return Err(InputError::new(&file, "", "expected an object of actors by id"));
        };
        let mut list = Vec::new();
        for (id, a) in map {
            let kind = a.get("type").and_then(|t| t.as_str());
            let class = match kind {
                Some("vehicle") => classes.get(id).copied().unwrap_or(AgentClass::Car),
                Some("pedestrian") => AgentClass::Pedestrian,
                _ => continue, // obstacles, traffic lights, id lists
            };
            let f = Fields { file: &file, prefix: id.clone() };
            let pos = f.vec(a, "location")?;
            let vel = f.vec(a, "velocity")?;
            let size = f.size(a)?;
            let yaw = match a.get("rotation") {
                Some(_) => -f.num(a, &["rotation", "yaw"])?.to_radians(),
                None if vel.norm() > 1e-3 => vel.y.atan2(vel.x),
                None => ego.yaw,
            };
            let (length, width) = size.unwrap_or_else(|| crate::scene::default_size(class));
            // Without attributes, a narrow vehicle is a two-wheeler.
            let class = if class == AgentClass::Car && !classes.contains_key(id) && width < 1.0 {
                AgentClass::Motorcycle
            } else {
                class
            };
            let rel = to_ego(pos - ego.pos);
            list.push((id.clone(), rel));
            states.observed.insert(
                (*frame, id.clone()),
                Observed {
                    class,
                    vel: to_ego(vel - ego.vel),
                    yaw: crate::geometry::wrap_angle(yaw - ego.yaw),
                    length,
                    width,
                },
            );
        }
        list.sort_by(|a, b| a.0.cmp(&b.0));
        states.frames.push((*frame, list));
    }
    Ok(states)
}
