//! A recording of a closed-loop replay for Foxglove: an MCAP file with JSON-encoded messages in
//! Foxglove's well-known schemas, so a run can be scrubbed in Foxglove's 3D and plot panels.
//!
//! Topics (all in frame `map`, log time = scenario time):
//! - `/map` (foxglove.SceneUpdate, once): lane centerlines and drivable-area outlines;
//! - `/agents`, `/ego`, `/plan` (foxglove.SceneUpdate, every step): boxes with labels, and the
//!   plan in force as a line;
//! - `/field` (foxglove.Grid, every [`FIELD_PERIOD`] of scenario time): the field the plan in
//!   force was made from, on a 1 m grid around the ego: `agents` (MAF + VRF) and `road` (RPF) as
//!   float32 (Foxglove shows the latest grid until the next; one per step made the 8 s cut-in's
//!   file 9.2 MB, 95 % of it fields);
//! - `/ego/state` (planner.EgoState, every step): speed, acceleration, steering, risk, for plots.

pub mod schemas;

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::Path;

use serde_json::{json, Value};

use crate::config::Config;
use crate::field::{Grid, Layers, Scratch};
use crate::geometry::Vec2;
use crate::plan::{Observer, Perception};
use crate::scene::Scenario;
use crate::sim::Trace;

/// Side of the recorded field grid [m] and its cell size [m].
pub const FIELD_SIZE: f64 = 100.0;
pub const FIELD_RESOLUTION: f64 = 1.0;
/// Scenario time between two recorded fields [s] (every step when steps are longer); the same
/// as the animation's field frames.
pub const FIELD_PERIOD: f64 = 0.5;

/// The steps whose field is recorded: every [`FIELD_PERIOD`] from the first.
pub fn field_every(dt: f64) -> usize {
    (FIELD_PERIOD / dt).round().max(1.0) as usize
}

/// The topics, in the order their channels are written.
pub const TOPICS: [(&str, &str); 6] = [
    ("/map", schemas::SCENE_UPDATE),
    ("/agents", schemas::SCENE_UPDATE),
    ("/ego", schemas::SCENE_UPDATE),
    ("/plan", schemas::SCENE_UPDATE),
    ("/field", schemas::GRID),
    ("/ego/state", schemas::EGO_STATE),
];

fn ns(t: f64) -> u64 {
    (t.max(0.0) * 1e9).round() as u64
}

fn time(t: f64) -> Value {
    let n = ns(t);
    json!({"sec": n / 1_000_000_000, "nsec": n % 1_000_000_000})
}

/// `v` to a millimetre (or a millionth of a quaternion): shorter JSON, no visible change.
fn mm(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

fn pose(p: Vec2, z: f64, yaw: f64) -> Value {
    let q = |v: f64| (v * 1e6).round() / 1e6;
    json!({"position": {"x": mm(p.x), "y": mm(p.y), "z": z}, "orientation": {"x": 0.0, "y": 0.0, "z": q((yaw / 2.0).sin()), "w": q((yaw / 2.0).cos())}})
}

fn color(c: [f64; 4]) -> Value {
    json!({"r": c[0], "g": c[1], "b": c[2], "a": c[3]})
}

fn line(points: &[Vec2], z: f64, thickness: f64, c: [f64; 4], loop_: bool) -> Value {
    json!({
        "type": if loop_ { 1 } else { 0 },
        "pose": pose(Vec2::zeros(), 0.0, 0.0),
        "thickness": thickness,
        "scale_invariant": false,
        "points": points.iter().map(|p| json!({"x": mm(p.x), "y": mm(p.y), "z": z})).collect::<Vec<_>>(),
        "color": color(c),
        "colors": [],
        "indices": [],
    })
}

fn entity(t: f64, id: &str, cubes: Vec<Value>, lines: Vec<Value>, texts: Vec<Value>) -> Value {
    json!({
        "timestamp": time(t), "frame_id": "map", "id": id, "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": false, "metadata": [], "arrows": [], "cubes": cubes, "spheres": [],
        "cylinders": [], "lines": lines, "triangles": [], "texts": texts, "models": [],
    })
}

/// A box with a label above it.
fn labelled_box(t: f64, id: &str, p: Vec2, yaw: f64, size: (f64, f64), c: [f64; 4]) -> Value {
    let cube = json!({"pose": pose(p, 0.75, yaw), "size": {"x": size.0, "y": size.1, "z": 1.5}, "color": color(c)});
    let text = json!({"pose": pose(p, 2.5, 0.0), "billboard": true, "font_size": 14.0, "scale_invariant": true, "color": color([1.0, 1.0, 1.0, 1.0]), "text": id});
    entity(t, id, vec![cube], vec![], vec![text])
}

/// A scene update replacing everything on its topic.
fn replace_all(t: f64, entities: Vec<Value>) -> Value {
    json!({"deletions": [{"timestamp": time(t), "type": 1, "id": ""}], "entities": entities})
}

fn map_update(scenario: &Scenario) -> Value {
    let mut lines: Vec<Value> = scenario
        .map
        .lanes
        .iter()
        .map(|l| line(l.centerline.points(), 0.0, 0.15, [0.7, 0.7, 0.75, 1.0], false))
        .collect();
    lines.extend(scenario.map.drivable_polygons().map(|p| line(p.points(), 0.0, 0.1, [0.3, 0.8, 1.0, 0.6], true)));
    lines.extend(scenario.map.crosswalks.iter().map(|c| line(c.points(), 0.01, 0.2, [1.0, 1.0, 1.0, 0.8], true)));
    json!({"deletions": [], "entities": [entity(0.0, "map", vec![], lines, vec![])]})
}

fn class_rgba(c: crate::scene::AgentClass) -> [f64; 4] {
    let c = crate::plot::class_color(c);
    [c.0 as f64 / 255.0, c.1 as f64 / 255.0, c.2 as f64 / 255.0, 0.9]
}

/// The field grid message of a perception, centred on `centre`.
fn field_grid(t: f64, p: &Perception, centre: Vec2, scratch: &mut Scratch) -> Value {
    let grid = Grid::centred(centre, FIELD_SIZE, FIELD_SIZE, FIELD_RESOLUTION);
    let mut layers = Layers::new(grid);
    p.field.rasterize(&mut layers, scratch);
    let mut data = Vec::with_capacity(grid.len() * 8);
    for c in 0..grid.len() {
        data.extend_from_slice(&((layers.maf[c] + layers.vrf[c]) as f32).to_le_bytes());
        data.extend_from_slice(&(layers.rpf[c] as f32).to_le_bytes());
    }
    json!({
        "timestamp": time(t), "frame_id": "map", "pose": pose(Vec2::new(grid.x0, grid.y0), -0.05, 0.0),
        "column_count": grid.nx, "cell_size": {"x": grid.resolution, "y": grid.resolution},
        "row_stride": grid.nx * 8, "cell_stride": 8,
        "fields": [{"name": "agents", "offset": 0, "type": 7}, {"name": "road", "offset": 4, "type": 7}],
        "data": crate::plot::raster::base64(&data),
    })
}

/// Writes the recording of `trace` (a replay of `scenario`) to `path`; the same run gives the
/// same bytes.
pub fn write(path: &Path, scenario: &Scenario, trace: &Trace, cfg: &Config) -> anyhow::Result<()> {
    let file = std::fs::File::create(path).map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))?;
    let opts = mcap::WriteOptions::new().library("planner").profile("");
    let mut w = opts.create(BufWriter::new(file))?;
    let mut channels = BTreeMap::new();
    for (topic, schema) in TOPICS {
        let text = match schema {
            schemas::GRID => schemas::grid(),
            schemas::EGO_STATE => schemas::ego_state(),
            _ => schemas::scene_update(),
        };
        let sid = w.add_schema(schema, "jsonschema", text.as_bytes())?;
        channels.insert(topic, w.add_channel(sid, topic, "json", &BTreeMap::new())?);
    }
    let mut seq = 0u32;
    let mut put = |w: &mut mcap::Writer<_>, topic: &str, t: f64, v: &Value| -> anyhow::Result<()> {
        seq += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channels[topic],
            sequence: seq,
            log_time: ns(t),
            publish_time: ns(t),
        };
        w.write_to_known_channel(&header, serde_json::to_string(v)?.as_bytes())?;
        Ok(())
    };
    put(&mut w, "/map", 0.0, &map_update(scenario))?;
    let mut scratch = Scratch::default();
    let observer = Observer::new(scenario, cfg);
    let every = field_every(trace.dt);
    for (k, s) in trace.steps.iter().enumerate() {
        let t = s.t;
        let agents: Vec<Value> = scenario
            .agents
            .iter()
            .enumerate()
            .filter_map(|(i, a)| {
                trace.agents[k][i]
                    .map(|st| labelled_box(t, &a.id, st.pos, st.yaw, a.size_at(st.t), class_rgba(a.class)))
            })
            .collect();
        put(&mut w, "/agents", t, &replace_all(t, agents))?;
        let c = trace.centre(k);
        let ego = labelled_box(
            t,
            "ego",
            c,
            s.state.pose.yaw,
            (trace.footprint.length, trace.footprint.width),
            [0.0, 1.0, 0.55, 0.9],
        );
        put(&mut w, "/ego", t, &replace_all(t, vec![ego]))?;
        let plan =
            entity(t, "plan", vec![], vec![line(&trace.plans[k], 0.1, 0.3, [0.0, 1.0, 1.0, 1.0], false)], vec![]);
        put(&mut w, "/plan", t, &replace_all(t, vec![plan]))?;
        if k % every == 0 {
            let fresh;
            let p = match trace.perception_at(k) {
                Some(p) => p,
                None => {
                    fresh = observer.at(t);
                    &fresh
                }
            };
            put(&mut w, "/field", t, &field_grid(t, p, c, &mut scratch))?;
        }
        let state = json!({
            "timestamp": time(t), "t": t, "speed": s.state.v, "acceleration": s.accel, "steering": s.state.steer,
            "risk": s.risk, "agent_risk": s.agent_risk,
            "min_distance": if s.min_distance.is_finite() { s.min_distance } else { -1.0 }, "replanned": s.replanned,
        });
        put(&mut w, "/ego/state", t, &state)?;
    }
    w.finish()?;
    Ok(())
}
