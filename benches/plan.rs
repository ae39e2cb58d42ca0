//! Planning benchmark: one full replanning cycle of the risk-aware MPC (N = 50 at 0.1 s) on the
//! shipped intersection scenario with its full field, warm-started from the previous cycle's
//! plan shifted by one step, as in the closed loop.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

use planner::config::Config;
use planner::plan::model::Input;
use planner::plan::qp::QpSolver;
use planner::plan::setup::Setup;
use planner::plan::{plan, Problem};

fn benches(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/intersection_left_turn.toml");
    let sc = planner::io::scenario::load(std::path::Path::new(path)).expect("bench scenario");
    let setup = Setup::new(sc, Config::default());
    let p0 = setup.problem();
    let mut solver = QpSolver::new(setup.cfg.plan.qp_max_iterations);
    // The previous cycle: plan, apply the first input, step the ego.
    let first = plan(&p0, None, &mut solver);
    let u0 = Input::new(first.inputs[0][0], first.inputs[0][1]);
    let p1 = Problem { x0: p0.model.step(&p0.x0, &u0, setup.cfg.plan.dt), u_prev: u0, ..setup.problem() };
    let warm = first.shifted_inputs();
    let mut ipm = solver.ipm_iterations;
    let mut solves = vec![];
    let mut iters = vec![];
    for _ in 0..20 {
        let cycle = plan(&p1, Some(&warm), &mut solver);
        solves.push(cycle.qp_solves);
        iters.push(solver.ipm_iterations - ipm);
        ipm = solver.ipm_iterations;
    }
    solves.sort();
    iters.sort();
    eprintln!("warm-started cycle: median {} QP solves, median {} interior-point iterations", solves[10], iters[10]);
    c.bench_function("mpc_cycle_n50", |b| b.iter(|| black_box(plan(&p1, Some(&warm), &mut solver))));

    // The whole closed-loop replay of the same scenario (9 s of simulated time, 90 replans).
    let sc = planner::io::scenario::load(std::path::Path::new(path)).expect("bench scenario");
    let cfg = Config::default();
    let mut group = c.benchmark_group("replay");
    group.sample_size(10);
    group.bench_function("replay_intersection_9s", |b| {
        b.iter(|| {
            black_box(
                planner::sim::replay(&sc, &cfg, &planner::sim::ReplayOptions::default(), "bench").expect("replay"),
            )
        })
    });
    group.finish();
}

criterion_group! {
    name = plan_benches;
    config = Criterion::default().sample_size(30);
    targets = benches
}
criterion_main!(plan_benches);
