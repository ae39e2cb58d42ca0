use planner::plan::model::Input;
use planner::plan::{Perception, Planner, Snapshot};
use std::time::Instant;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sc = planner::io::scenario::load(std::path::Path::new(&args[1])).unwrap();
    let cfg = planner::Config::load(std::path::Path::new(&args[2])).unwrap();
    let perception = Perception::observe(&sc, &sc.agents, 0.0, &cfg, None);
    let mut planner = Planner::new(&sc.ego, &sc.map, &cfg);
    let snap = Snapshot { t: 0.0, state: sc.ego.start, u_prev: Input::zeros(), perception: &perception };
    let p = planner.problem(&snap);
    let us = p.follow_route(planner::plan::SpeedTarget::Desired);
    let t0 = Instant::now();
    for _ in 0..20 {
        std::hint::black_box(p.evaluate(us.clone()));
    }
    println!("evaluate {:.3} ms", t0.elapsed().as_secs_f64() * 1e3 / 20.0);
    for _ in 0..3 {
        let plan = planner.plan(&snap, None);
        println!(
            "{:?} {} it, {:.1} ms ({:.1} QP), cost {:.3}",
            plan.status, plan.iterations, plan.solve_ms, plan.qp_ms, plan.cost.total
        );
    }
}
