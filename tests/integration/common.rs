//! Helpers shared by the integration tests.

use std::path::{Path, PathBuf};
use std::process::Command;

use planner::geometry::{v2, Vec2};

/// The project root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every file with extension `ext` in `dir` (relative to the root), sorted.
pub fn files(dir: &str, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join(dir))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    v.sort();
    v
}

/// Loads a shipped scenario by name.
pub fn scenario(name: &str) -> planner::scene::Scenario {
    planner::io::scenario::load(&root().join("scenarios").join(format!("{name}.toml"))).unwrap()
}

/// A shipped scenario perceived at time 0, with its planner.
pub struct Planning {
    pub scenario: planner::scene::Scenario,
    pub cfg: planner::Config,
    pub perception: planner::plan::Perception,
    pub planner: planner::plan::Planner,
}

impl Planning {
    pub fn new(name: &str, cfg: planner::Config) -> Planning {
        Planning::of(scenario(name), cfg)
    }

    pub fn of(scenario: planner::scene::Scenario, cfg: planner::Config) -> Planning {
        let perception = planner::plan::Perception::observe(&scenario, &scenario.agents, 0.0, &cfg, None);
        let planner = planner::plan::Planner::new(&scenario.ego, &scenario.map, &cfg);
        Planning { scenario, cfg, perception, planner }
    }

    /// The snapshot at time 0 (at rest input).
    pub fn snapshot(&self) -> planner::plan::Snapshot<'_> {
        planner::plan::Snapshot {
            t: 0.0,
            state: self.scenario.ego.start,
            u_prev: planner::plan::model::Input::zeros(),
            perception: &self.perception,
        }
    }

    /// A cold plan at time 0.
    pub fn plan(&mut self) -> planner::plan::Plan {
        let snap = planner::plan::Snapshot {
            t: 0.0,
            state: self.scenario.ego.start,
            u_prev: planner::plan::model::Input::zeros(),
            perception: &self.perception,
        };
        self.planner.plan(&snap, None)
    }
}

/// The library's seeded generator, with a point sampler for property tests.
pub use planner::rng::Rng;

/// A point uniform in the box `min`..`max`.
pub fn point(rng: &mut Rng, min: Vec2, max: Vec2) -> Vec2 {
    v2(rng.uniform(min.x, max.x), rng.uniform(min.y, max.y))
}

/// Central finite-difference gradient of `f` at `p`.
pub fn fd_grad(f: impl Fn(Vec2) -> f64, p: Vec2, h: f64) -> Vec2 {
    v2((f(p + v2(h, 0.0)) - f(p - v2(h, 0.0))) / (2.0 * h), (f(p + v2(0.0, h)) - f(p - v2(0.0, h))) / (2.0 * h))
}

pub fn path_str(p: &Path) -> String {
    p.display().to_string()
}

/// The Python interpreter of a virtual environment for `name`: the one the environment variable
/// `override_var` names, else `target/<name>-venv`, created here when missing with the pinned
/// versions of `tests/<name>/requirements.txt` (rebuilt when that file changes).
pub fn venv(name: &str, override_var: &str) -> PathBuf {
    if let Ok(p) = std::env::var(override_var) {
        return PathBuf::from(p);
    }
    // Several tests (and test processes) ask for the same environment at once: one builds it
    // while the others wait, so none sees it half made or removed under it.
    static BUILDING: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _in_process = BUILDING.lock().unwrap_or_else(|e| e.into_inner());
    let root = root();
    std::fs::create_dir_all(root.join("target")).unwrap();
    let lock = std::fs::File::create(root.join(format!("target/{name}-venv.lock"))).unwrap();
    lock.lock().unwrap();
    let venv = root.join(format!("target/{name}-venv"));
    let python = venv.join("bin/python");
    let requirements = root.join(format!("tests/{name}/requirements.txt"));
    let wanted = std::fs::read_to_string(&requirements).unwrap();
    // The marker holds the requirements the environment was built from; a change rebuilds it.
    let marker = venv.join("planner-requirements.txt");
    if std::fs::read_to_string(&marker).ok().as_deref() != Some(wanted.as_str()) {
        let run = |cmd: &mut Command| {
            let out = cmd.output().unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
            assert!(out.status.success(), "{cmd:?} failed:\n{}", String::from_utf8_lossy(&out.stderr));
        };
        let _ = std::fs::remove_dir_all(&venv);
        run(Command::new("python3").args(["-m", "venv", &path_str(&venv)]));
        run(Command::new(&python).args(["-m", "pip", "install", "--quiet", "-r"]).arg(&requirements));
        std::fs::write(&marker, &wanted).unwrap();
    }
    python
}
