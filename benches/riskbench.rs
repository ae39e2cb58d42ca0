//! RiskBench identification benchmarks on the 1,513 training-town state files (read once, outside
//! the timing): MC-Risk's scores of every actor-frame with `configs/riskbench.toml`, the Kalman
//! baseline's, and the visibility masks of `--visibility`. One thread, so the figures do not
//! depend on the machine's other load as much as the command's two-thread wall clock does.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::Path;

use planner::config::Config;
use planner::risk::dataset::{load_scenario, scenario_paths};
use planner::risk::method::{Ablation, Method};
use planner::risk::scope::mask;
use planner::risk::scores::score;
use planner::risk::states::States;

fn benches(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = Config::load(&root.join("configs/riskbench.toml")).expect("config");
    let states: Vec<States> = scenario_paths(&root.join("../shared/data/riskbench/states"))
        .expect("states")
        .iter()
        .filter_map(|p| load_scenario(p).ok())
        .collect();
    let mut group = c.benchmark_group("riskbench");
    group.sample_size(10);
    for (name, method) in [("riskbench_mc_risk_1513", Method::McRisk), ("riskbench_kalman_1513", Method::Kalman)] {
        group.bench_function(name, |b| {
            b.iter(|| {
                for s in &states {
                    black_box(score(s, method, Ablation::None, &cfg));
                }
            })
        });
    }
    group.bench_function("riskbench_visibility_1513", |b| {
        b.iter(|| {
            for s in &states {
                black_box(mask(s, &cfg.risk));
            }
        })
    });
    group.finish();
}

criterion_group!(riskbench_benches, benches);
criterion_main!(riskbench_benches);
