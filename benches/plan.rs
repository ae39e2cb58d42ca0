//! Planning benchmark: one full replanning cycle of the risk-aware MPC (N = 50 at 0.1 s) on the
//! shipped intersection scenario with its full field, warm-started from the previous cycle's
//! plan shifted by one step, as in the closed loop.

use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

use planner::config::Config;
use planner::field::{EgoRoute, Field};
use planner::plan::footprint::Footprint;
use planner::plan::model::{Bicycle, Input};
use planner::plan::qp::QpSolver;
use planner::plan::route::RouteProfile;
use planner::plan::scp::rear_axle_state;
use planner::plan::{plan, Problem};
use planner::predict::predict_all;

fn benches(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/intersection_left_turn.toml");
    let sc = planner::io::scenario::load(std::path::Path::new(path)).expect("bench scenario");
    let cfg = Config::default();
    let preds = predict_all(&sc.map, &sc.agents, 0.0, &cfg.prediction, None);
    let ego = &sc.ego;
    let field = Field::build(&sc.map, &sc.agents, &preds, Some(EgoRoute { route: &ego.route, reference: &ego.reference }), &cfg);
    field.prepare_point_queries();
    let route = RouteProfile::new(&sc.map, &ego.reference, cfg.vehicle.comfort_lat_accel);
    let fp = Footprint::new(ego.length, ego.width, ego.wheelbase / 2.0, cfg.plan.footprint_samples_long, cfg.plan.footprint_samples_lat);
    let model = Bicycle { wheelbase: ego.wheelbase };
    let x0 = rear_axle_state(ego.state.x, ego.state.y, ego.state.yaw, ego.state.v, ego.state.steer, fp.center_offset);
    let problem = |x0, u_prev| Problem {
        x0,
        u_prev,
        model,
        footprint: &fp,
        route: &route,
        desired_speed: ego.desired_speed,
        field: &field,
        vehicle: &cfg.vehicle,
        params: &cfg.plan,
    };
    let mut solver = QpSolver::default();
    // The previous cycle: plan, apply the first input, step the ego.
    let first = plan(&problem(x0, Input::zeros()), None, &mut solver);
    let u0 = Input::new(first.inputs[0][0], first.inputs[0][1]);
    let x1 = model.step(&x0, &u0, cfg.plan.dt);
    let warm = first.shifted_inputs();
    let p1 = problem(x1, u0);
    let cycle = plan(&p1, Some(&warm), &mut solver);
    eprintln!("warm-started cycle: {:?}, {} SCP iterations, {} QP solves, {} IPM iterations in all so far", cycle.status, cycle.iterations, cycle.qp_solves, solver.ipm_iterations);
    c.bench_function("mpc_cycle_n50", |b| b.iter(|| black_box(plan(&p1, Some(&warm), &mut solver))));
}

criterion_group! {
    name = plan_benches;
    config = Criterion::default().sample_size(30);
    targets = benches
}
criterion_main!(plan_benches);
