//! CommonRoad benchmarks: importing the largest shipped NGSIM scenario (USA_US101-3_1_T-1.xml,
//! 1.16 MB) and the largest corpus file (DEU_Reutlingen-4_1_T-1.xml, 3.0 MB): XML parse, lanelets
//! to lanes, obstacles to agents, route to the goal, validation; and the whole closed-loop replay
//! of the first (8 s of recorded NGSIM traffic, 35 vehicles).

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::Path;

use planner::config::Config;

fn benches(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/commonroad/USA_US101-3_1_T-1.xml");
    let path = Path::new(path);
    c.bench_function("commonroad_import_us101_3_1", |b| {
        b.iter(|| black_box(planner::io::scenario::load(path).expect("import")))
    });
    let largest = concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data/commonroad/corpus/DEU_Reutlingen-4_1_T-1.xml");
    let largest = Path::new(largest);
    c.bench_function("commonroad_import_largest_corpus_file", |b| {
        b.iter(|| black_box(planner::io::scenario::load(largest).expect("import")))
    });
    let sc = planner::io::scenario::load(path).expect("import");
    let cfg = Config::default();
    let mut group = c.benchmark_group("replay");
    group.sample_size(10);
    group.bench_function("replay_commonroad_us101_3_1", |b| {
        b.iter(|| {
            black_box(
                planner::sim::replay(&sc, &cfg, &planner::sim::ReplayOptions::default(), "bench").expect("replay"),
            )
        })
    });
    group.finish();
}

criterion_group! {
    name = commonroad_benches;
    config = Criterion::default().sample_size(30);
    targets = benches
}
criterion_main!(commonroad_benches);
