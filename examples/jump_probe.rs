use planner::plan::model::Input;
use planner::plan::{Perception, Planner, Snapshot};
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let sc = planner::io::scenario::load(std::path::Path::new(&args[1])).unwrap();
    let cfg = planner::Config::load(std::path::Path::new(&args[2])).unwrap();
    let perception = Perception::observe(&sc, &sc.agents, 0.0, &cfg, None);
    let mut planner = Planner::new(&sc.ego, &sc.map, &cfg);
    let snap = Snapshot { t: 0.0, state: sc.ego.start, u_prev: Input::zeros(), perception: &perception };
    let plan = planner.plan(&snap, None);
    let ipopt: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&args[3]).unwrap()).unwrap();
    let ui: Vec<Input> = ipopt["inputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| Input::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect();
    let p = planner.problem(&snap);
    let up = plan.model_inputs();
    // Walk from the plan to IPOPT's inputs and report cost jumps.
    let mut prev = p.evaluate(up.clone());
    for i in 1..=200 {
        let a = i as f64 / 200.0;
        let us: Vec<Input> = up.iter().zip(&ui).map(|(x, y)| x + (y - x) * a).collect();
        let t = p.evaluate(us);
        let d = t.cost.total - prev.cost.total;
        if d.abs() > 0.05 {
            // which step?
            let (k, dk) = (1..=50)
                .map(|k| (k, t.steps[k].risk.total.value - prev.steps[k].risk.total.value))
                .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
                .unwrap();
            let da = t.steps[k].risk.agents.value - prev.steps[k].risk.agents.value;
            println!(
                "alpha {a:.3}: cost {:.4} (jump {d:+.4}) at step {k}: risk {dk:+.2} (agents {da:+.2}) peak {:.1}",
                t.cost.total, t.steps[k].risk.total.peak
            );
        }
        prev = t;
    }
    println!("final {:.4}", prev.cost.total);
}
