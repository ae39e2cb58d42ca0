//! Field benchmarks on the four-way intersection scene (see `support`): rasterising the whole
//! field on 200 x 200 cells at 0.5 m, building it from predictions, and one point query.

mod support;

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

use planner::field::{EgoRoute, Field, Grid, Layers, Scratch};
use planner::geometry::v2;

fn benches(c: &mut Criterion) {
    let s = support::intersection();
    let modes: usize =
        s.predictions.iter().filter(|p| s.scenario.agents[p.agent].class.is_motorized()).map(|p| p.modes.len()).sum();
    let steps = s.predictions.iter().flat_map(|p| &p.modes).map(|m| m.points.len() - 1).max().unwrap_or(0);
    let peds = s.scenario.agents.iter().filter(|a| a.class.is_vru()).count();
    eprintln!(
        "bench scene: {} agents, {modes} motorized modes of {steps} steps, {peds} pedestrians, {} lanes",
        s.scenario.agents.len(),
        s.scenario.map.lanes.len()
    );

    let grid = Grid::centred(v2(0.0, 0.0), 100.0, 100.0, 0.5);
    let mut layers = Layers::new(grid);
    let mut scratch = Scratch::default();
    c.bench_function("field_grid_200x200", |b| {
        b.iter(|| {
            s.field.rasterize(&mut layers, &mut scratch);
            black_box(layers.total[20_100])
        })
    });

    let ego = &s.scenario.ego;
    c.bench_function("field_build", |b| {
        b.iter(|| {
            black_box(Field::build(
                &s.scenario.map,
                &s.scenario.agents,
                &s.predictions,
                Some(EgoRoute { route: &ego.route, reference: &ego.reference }),
                &s.cfg,
            ))
        })
    });

    c.bench_function("field_point_index_build", |b| {
        b.iter(|| {
            let f = s.field.clone();
            f.prepare_point_queries();
            black_box(f)
        })
    });

    // At the ego, where the planner samples the field: 41 of the 120 modes reach this point.
    s.field.prepare_point_queries();
    let ego_pos = s.scenario.ego.start_centre();
    c.bench_function("field_point_gradient", |b| b.iter(|| black_box(s.field.value_grad(black_box(ego_pos)))));
    // The centre of the intersection, the worst case: 81 modes and most lane terms overlap.
    let centre = v2(0.5, -1.0);
    c.bench_function("field_point_gradient_centre", |b| b.iter(|| black_box(s.field.value_grad(black_box(centre)))));
}

criterion_group! {
    name = field;
    config = Criterion::default().sample_size(60);
    targets = benches
}
criterion_main!(field);
