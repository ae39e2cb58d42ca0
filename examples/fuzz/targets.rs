//! What is fuzzed: the seed files of each input kind, and the readers and pipelines each mutated
//! input goes through in-process (parse, then some of: plan, field, replay, risk, plots, score).

use std::path::{Path, PathBuf};

use planner::config::Config;
use planner::field::{Field, Grid, Layers, Scratch};
use planner::plan::model::Input;
use planner::plan::{Perception, Planner, Snapshot};
use planner::predict::{predict_all, FilePredictions};
use planner::risk::method::{Ablation, Method};
use planner::scene::Scenario;
use planner::sim::{replay, ReplayOptions};

use crate::mutate::{mutate, Rng, Syntax};

/// An input kind: its seed files and how its text is read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Kind {
    Scenario,
    Config,
    CommonRoad,
    RiskBench,
    Predictions,
}

impl Kind {
    pub const ALL: [Kind; 5] = [Kind::Scenario, Kind::Config, Kind::CommonRoad, Kind::RiskBench, Kind::Predictions];

    pub fn name(self) -> &'static str {
        match self {
            Kind::Scenario => "scenario",
            Kind::Config => "config",
            Kind::CommonRoad => "commonroad",
            Kind::RiskBench => "riskbench",
            Kind::Predictions => "predictions",
        }
    }

    pub fn extension(self) -> &'static str {
        match self {
            Kind::Scenario | Kind::Config => "toml",
            Kind::CommonRoad => "xml",
            Kind::RiskBench | Kind::Predictions => "json",
        }
    }

    fn syntax(self) -> Syntax {
        match self {
            Kind::Scenario | Kind::Config => Syntax::Toml,
            Kind::CommonRoad => Syntax::Xml,
            Kind::RiskBench | Kind::Predictions => Syntax::Json,
        }
    }

    /// How often this kind is drawn, relative to the others (by how cheap and varied it is).
    fn weight(self) -> usize {
        match self {
            Kind::Scenario => 6,
            Kind::Config => 3,
            Kind::CommonRoad => 2,
            Kind::RiskBench => 3,
            Kind::Predictions => 2,
        }
    }
}

/// Named file contents.
type Files = Vec<(String, Vec<u8>)>;

/// The seed files, per kind, read once (never copied anywhere).
pub struct Corpus {
    pub files: Vec<(Kind, Files)>,
    /// The scenario configs and prediction files are tried on.
    base: Scenario,
}

fn sorted(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(dir).map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect()).unwrap_or_default();
    v.retain(|p| p.extension().is_some_and(|e| e == ext));
    v.sort();
    v
}

fn read_all(paths: &[PathBuf]) -> Files {
    paths.iter().filter_map(|p| Some((p.file_name()?.to_string_lossy().to_string(), std::fs::read(p).ok()?))).collect()
}

impl Corpus {
    /// Reads the project's scenarios, configs and prediction sample, and the shared CommonRoad
    /// and RiskBench files at `shared` (missing ones are left out).
    pub fn load(root: &Path, shared: &Path) -> Corpus {
        let cr = shared.join("commonroad");
        let mut commonroad = sorted(&cr, "xml");
        // A few small files of the corpus: the big ones make each execution slow.
        let mut small: Vec<PathBuf> = sorted(&cr.join("corpus"), "xml")
            .into_iter()
            .filter(|p| std::fs::metadata(p).is_ok_and(|m| m.len() < 64 << 10))
            .collect();
        small.truncate(8);
        commonroad.extend(small);
        let mut states = sorted(&shared.join("riskbench/states"), "json");
        // An even spread over the towns (the files are sorted by name).
        let every = (states.len() / 24).max(1);
        states = states.into_iter().step_by(every).collect();
        let files = vec![
            (Kind::Scenario, read_all(&sorted(&root.join("scenarios"), "toml"))),
            (Kind::Config, read_all(&sorted(&root.join("configs"), "toml"))),
            (Kind::CommonRoad, read_all(&commonroad)),
            (Kind::RiskBench, read_all(&states)),
            (Kind::Predictions, read_all(&[root.join("tests/data/predictions_sample.json")])),
        ];
        let base = planner::io::scenario::load(&root.join("scenarios/cut_in.toml")).expect("the shipped cut_in loads");
        Corpus { files: files.into_iter().filter(|(_, f)| !f.is_empty()).collect(), base }
    }

    /// The input of iteration `i` of a run with `seed`: its kind, the seed file's name and the
    /// mutated text. The same on every call (workers and the supervisor agree on it).
    pub fn input(&self, seed: u64, i: u64) -> (Kind, String, Vec<u8>, Rng) {
        let mut rng = Rng::new(seed ^ i.wrapping_mul(0xd134_2543_de82_ef95));
        let total: usize = self.files.iter().map(|(k, _)| k.weight()).sum();
        let mut w = rng.below(total);
        let mut pick = 0;
        for (n, (k, _)) in self.files.iter().enumerate() {
            if w < k.weight() {
                pick = n;
                break;
            }
            w -= k.weight();
        }
        let (kind, files) = &self.files[pick];
        let (name, text) = rng.pick(files);
        let (_, other) = rng.pick(files);
        let out = mutate(&mut rng, text, other, kind.syntax());
        (*kind, name.clone(), out, rng)
    }
}

/// A config that keeps each pipeline cheap: a short horizon, few iterations, a small grid.
fn cheap(mut cfg: Config) -> Config {
    cfg.plan.steps = cfg.plan.steps.min(10);
    cfg.plan.max_iterations = cfg.plan.max_iterations.min(3);
    cfg.plan.qp_max_iterations = cfg.plan.qp_max_iterations.min(50);
    cfg.prediction.horizon = cfg.prediction.horizon.min(cfg.plan.horizon().max(cfg.prediction.dt));
    cfg.grid.size_x = cfg.grid.size_x.min(30.0);
    cfg.grid.size_y = cfg.grid.size_y.min(30.0);
    cfg.grid.resolution = cfg.grid.resolution.clamp(0.5, cfg.grid.size_x.min(cfg.grid.size_y));
    cfg
}

/// Runs `input` through its reader and, sometimes, pipelines; returns the stages run (for the
/// execution counts). Errors are the expected outcome of most inputs; panics propagate.
pub fn run(corpus: &Corpus, kind: Kind, name: &str, text: &[u8], rng: &mut Rng) -> Vec<&'static str> {
    let text = String::from_utf8_lossy(text);
    let mut stages = vec!["parse"];
    let default = cheap(Config::default());
    match kind {
        Kind::Scenario => {
            if let Ok(s) = planner::io::scenario::parse(name, &text) {
                scene_pipelines(s, &default, rng, &mut stages);
            }
        }
        Kind::CommonRoad => {
            let stem = name.strip_suffix(".xml").unwrap_or(name);
            if let Ok((s, _)) = planner::io::scenario::parse_commonroad(name, stem, &text, &default.commonroad) {
                scene_pipelines(s, &default, rng, &mut stages);
            }
        }
        Kind::Config => {
            if let Ok(cfg) = Config::parse(name, &text) {
                let cfg = cheap(cfg);
                scene_pipelines(corpus.base.clone(), &cfg, rng, &mut stages);
            }
        }
        Kind::RiskBench => {
            if let Ok(states) = planner::risk::riskbench::parse_state_file(name, "fuzz", &text) {
                let method = *rng.pick(Method::ALL);
                let ablation = *rng.pick(Ablation::ALL);
                planner::risk::scores::score(&states, method, ablation, &default);
                stages.push("score");
            }
        }
        Kind::Predictions => {
            if let Ok(file) = FilePredictions::parse(name, &text) {
                let s = &corpus.base;
                let t0 = if rng.chance(1, 2) { file.t0 } else { 0.0 };
                let preds = predict_all(&s.map, &s.agents, t0, &default.prediction, Some(&file));
                let field = Field::of_scenario(s, &s.agents, &preds, &default);
                raster(s, &field, &default);
                stages.push("field");
            }
        }
    }
    stages
}

fn raster(s: &Scenario, field: &Field, cfg: &Config) -> Layers {
    let grid = Grid::centred(s.ego.start_centre(), cfg.grid.size_x, cfg.grid.size_y, cfg.grid.resolution);
    let mut layers = Layers::new(grid);
    field.rasterize(&mut layers, &mut Scratch::default());
    layers
}

/// The cheap pipelines on a scene: the planner's set-up always, then one of plan, field (with its
/// picture), a short replay (with risk identification and its picture).
fn scene_pipelines(mut s: Scenario, cfg: &Config, rng: &mut Rng, stages: &mut Vec<&'static str>) {
    let perception = Perception::observe(&s, &s.agents, 0.0, cfg, None);
    let mut planner = Planner::new(&s.ego, &s.map, cfg);
    stages.push("setup");
    match rng.below(6) {
        0 => {
            let snap = Snapshot { t: 0.0, state: s.ego.start, u_prev: Input::zeros(), perception: &perception };
            planner.plan(&snap, None);
            stages.push("plan");
        }
        1 => {
            let layers = raster(&s, &perception.field, cfg);
            let _ = planner::plot::field::render(&s, &perception.predictions, &layers, 0.0, "fuzz", None);
            stages.push("field");
        }
        2 => {
            // A very short replay: a few steps from the ego's start.
            s.duration = (s.ego.start_time + 3.0 * s.dt).min(s.duration).max(s.dt);
            let opts = ReplayOptions { keep_perceptions: true, ..ReplayOptions::default() };
            if let Ok((report, trace)) = replay(&s, cfg, &opts, "fuzz") {
                stages.push("replay");
                if !s.map.is_empty() {
                    planner::risk::scene::identify(&s, cfg, &trace);
                    stages.push("risk");
                }
                if rng.chance(1, 2) {
                    let _ = planner::plot::replay::render(&s, &report, &trace, None);
                    stages.push("plot");
                }
            }
        }
        _ => {}
    }
}
