//! Planning benchmark: one full replanning cycle of the risk-aware MPC (N = 50 at 0.1 s) on the
//! shipped intersection scenario with its full field, warm-started from the previous cycle's
//! plan shifted by one step, as in the closed loop; cold plans on two NGSIM files; a warm cycle,
//! perception included, on the three most expensive corpus files; and the whole closed-loop
//! replay.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

use planner::config::Config;
use planner::plan::model::{to_state, vehicle_state, Input};
use planner::plan::{Perception, Planner, Snapshot};

/// The corpus files with the highest p95 compute per cycle in a corpus run at the default config.
const CORPUS_HEAVIEST: [&str; 3] =
    ["C-DEU_MONAEast-2_320_T-399", "USA_US101-24_1_T-1", "ZAM_TestReadingIntersectionTrafficSign-1_1_T-1"];

fn benches(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/intersection_left_turn.toml");
    let sc = planner::io::scenario::load(std::path::Path::new(path)).expect("bench scenario");
    let cfg = Config::default();
    let perception = Perception::observe(&sc, &sc.agents, 0.0, &cfg, None);
    let mut planner = Planner::new(&sc.ego, &sc.map, &cfg);
    // The previous cycle: plan, apply the first input, step the ego.
    let snap0 = Snapshot { t: 0.0, state: sc.ego.start, u_prev: Input::zeros(), perception: &perception };
    let first = planner.plan(&snap0, None);
    let u0 = first.model_inputs()[0];
    let x1 = planner.model().step(&to_state(&sc.ego.start), &u0, cfg.plan.dt);
    // One scenario step later: the traffic has moved on too.
    let perception1 = Perception::observe(&sc, &sc.agents, cfg.plan.dt, &cfg, None);
    let snap1 = Snapshot { t: cfg.plan.dt, state: vehicle_state(&x1), u_prev: u0, perception: &perception1 };
    let inputs = first.model_inputs();
    let warm: Vec<Input> = (1..=inputs.len()).map(|k| inputs[k.min(inputs.len() - 1)]).collect();
    let problem = planner.problem(&snap1);
    let warm_clean = problem.is_clean(&problem.evaluate(warm.clone()));
    let runs: Vec<(usize, u32, f64, f64)> = (0..20)
        .map(|_| {
            let p = planner.plan(&snap1, Some(&warm));
            (p.qp_solves, p.ipm_iterations, p.solve_ms, p.qp_ms)
        })
        .collect();
    let median = |mut v: Vec<u64>| {
        v.sort();
        v[v.len() / 2]
    };
    eprintln!(
        "warm-started cycle: median {} QP solves, median {} interior-point iterations, median {} us of {} us in \
         QP solves; warm start clean: {}",
        median(runs.iter().map(|r| r.0 as u64).collect()),
        median(runs.iter().map(|r| r.1 as u64).collect()),
        median(runs.iter().map(|r| (r.3 * 1e3) as u64).collect()),
        median(runs.iter().map(|r| (r.2 * 1e3) as u64).collect()),
        warm_clean
    );
    c.bench_function("mpc_cycle_n50", |b| b.iter(|| black_box(planner.plan(&snap1, Some(&warm)))));

    // Cold plans (no warm start: initial guesses, iterations to convergence with the analytic
    // curvature) on the two NGSIM files whose cold plans are the most expensive.
    for name in ["USA_US101-4_1_T-1", "USA_US101-3_1_T-1"] {
        let path = format!("{}/../shared/data/commonroad/{name}.xml", env!("CARGO_MANIFEST_DIR"));
        let sc = planner::io::scenario::load(std::path::Path::new(&path)).expect("bench scenario");
        let perception = Perception::observe(&sc, &sc.agents, 0.0, &cfg, None);
        let mut planner = Planner::new(&sc.ego, &sc.map, &cfg);
        let snap = Snapshot { t: 0.0, state: sc.ego.start, u_prev: Input::zeros(), perception: &perception };
        let id = format!("cold_plan_{}", name.trim_end_matches("_T-1").trim_start_matches("USA_").to_lowercase());
        c.bench_function(&id, |b| b.iter(|| black_box(planner.plan(&snap, None))));
    }

    // One warm replanning cycle as the closed loop runs it (perceive with the field indexed over
    // the ego's reach, then plan warm-started from the previous plan) on the corpus files whose
    // cycles are the most expensive (the p95 of a corpus run's `timing.json`).
    for name in CORPUS_HEAVIEST {
        let path = format!("{}/../shared/data/commonroad/corpus/{name}.xml", env!("CARGO_MANIFEST_DIR"));
        let sc = planner::io::scenario::load(std::path::Path::new(&path)).expect("bench scenario");
        let mut planner = Planner::new(&sc.ego, &sc.map, &cfg);
        // The road term is built once per ego, as the closed loop does.
        let road = Perception::road(&sc.map, &sc.ego, &cfg);
        let perceive = |t: f64, state: &planner::scene::VehicleState| {
            let near = Perception::reach(state, &sc.ego, &cfg);
            Perception::observe_for(&sc.map, &road, &sc.agents, t, &cfg, None, Some(near))
        };
        let perception = perceive(0.0, &sc.ego.start);
        let snap0 = Snapshot { t: 0.0, state: sc.ego.start, u_prev: Input::zeros(), perception: &perception };
        let first = planner.plan(&snap0, None);
        let inputs = first.model_inputs();
        let x1 = vehicle_state(&planner.model().step(&to_state(&sc.ego.start), &inputs[0], cfg.plan.dt));
        let warm: Vec<Input> = (1..=inputs.len()).map(|k| inputs[k.min(inputs.len() - 1)]).collect();
        c.bench_function(&format!("corpus_cycle/{name}"), |b| {
            b.iter(|| {
                let perception = perceive(cfg.plan.dt, &x1);
                let snap = Snapshot { t: cfg.plan.dt, state: x1, u_prev: inputs[0], perception: &perception };
                black_box(planner.plan(&snap, Some(&warm)))
            })
        });
    }

    // The whole closed-loop replay of the same scenario (9 s of simulated time, 90 replans).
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
