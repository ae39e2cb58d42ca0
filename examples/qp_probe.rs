use planner::config::Config;
use planner::plan::clarabel::Clarabel;
use planner::plan::model::Input;
use planner::plan::qp::{Qp, QpBackend};
use planner::plan::scp::build_qp;
use planner::plan::trust::TrustRegion;
use planner::plan::{Perception, Planner, Snapshot, SpeedTarget};
use std::time::Instant;
fn main() {
    let name = std::env::args().nth(1).unwrap_or("scenarios/cut_in.toml".into());
    let sc = planner::io::scenario::load(std::path::Path::new(&name)).unwrap();
    let cfg = Config::default();
    let perception = Perception::observe(&sc, &sc.agents, 0.0, &cfg, None);
    let planner = Planner::new(&sc.ego, &sc.map, &cfg);
    let snap = Snapshot { t: 0.0, state: sc.ego.start, u_prev: Input::zeros(), perception: &perception };
    let p = planner.problem(&snap);
    let t0 = Instant::now();
    let t = p.evaluate(p.follow_route(SpeedTarget::Desired));
    println!("evaluate {:.3} ms", t0.elapsed().as_secs_f64() * 1e3);
    let mut qp = Qp::default();
    let t0 = Instant::now();
    build_qp(&p, &t, &TrustRegion::new(&cfg.plan), &mut qp);
    println!(
        "build {:.3} ms  n {} rows {} nnzP {} nnzA {}",
        t0.elapsed().as_secs_f64() * 1e3,
        qp.n,
        qp.b.len(),
        qp.p.vals.len(),
        qp.a.vals.len()
    );
    let mut c = Clarabel::new(100);
    for i in 0..5 {
        let t0 = Instant::now();
        let s = c.solve(&qp).unwrap();
        println!("solve {i}: {:.3} ms, {} iterations", t0.elapsed().as_secs_f64() * 1e3, s.iterations);
    }
}
