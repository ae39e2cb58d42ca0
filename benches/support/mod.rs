//! The benchmark scene: the shipped four-way intersection map with 20 motorized agents on its
//! approaches (6 lane-graph modes of 60 steps each) and 10 walking pedestrians.

use planner::config::Config;
use planner::field::Field;
use planner::geometry::{heading, v2, Vec2};
use planner::predict::{predict_all, Prediction};
use planner::scene::{Agent, AgentClass, AgentState, Scenario, Track};

#[allow(dead_code)]
pub struct BenchScene {
    pub scenario: Scenario,
    pub predictions: Vec<Prediction>,
    pub field: Field,
    pub cfg: Config,
}

fn agent(id: String, class: AgentClass, pos: Vec2, yaw: f64, v: f64) -> Agent {
    let vel = heading(yaw) * v;
    let s0 = AgentState { t: 0.0, pos, yaw, v, vel, acc: 0.0 };
    let s1 = AgentState { t: 1.0, pos: pos + vel, ..s0 };
    let (length, width) = planner::scene::default_size(class);
    Agent { id, class, length, width, track: Track { states: vec![s0, s1] }, sizes: Vec::new(), shapes: Vec::new() }
}

pub fn intersection() -> BenchScene {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/intersection_left_turn.toml");
    let mut scenario = planner::io::scenario::load(std::path::Path::new(path)).expect("bench scenario");
    let mut agents = Vec::new();
    // Five cars per approach on the inbound lanes, 12 m apart, 8 to 14 m/s.
    let approaches = [
        ("S", v2(1.75, -12.0), v2(0.0, -1.0)),
        ("N", v2(-1.75, 12.0), v2(0.0, 1.0)),
        ("E", v2(12.0, 1.75), v2(1.0, 0.0)),
        ("W", v2(-12.0, -1.75), v2(-1.0, 0.0)),
    ];
    for (name, start, back) in approaches {
        for k in 0..5 {
            let pos = start + back * (12.0 * k as f64);
            let yaw = (-back).y.atan2((-back).x);
            let class = if k == 2 { AgentClass::Truck } else { AgentClass::Car };
            agents.push(agent(format!("{name}{k}"), class, pos, yaw, 8.0 + k as f64 * 1.5));
        }
    }
    // Ten pedestrians near the corners, walking across the arms.
    for k in 0..10 {
        let corner = [v2(9.5, 9.5), v2(-9.5, 9.5), v2(-9.5, -9.5), v2(9.5, -9.5)][k % 4];
        let yaw = k as f64 * 0.7;
        agents.push(agent(
            format!("P{k}"),
            AgentClass::Pedestrian,
            corner + v2(k as f64 * 0.3, -(k as f64) * 0.2),
            yaw,
            1.2 + 0.05 * k as f64,
        ));
    }
    scenario.agents = agents;
    let cfg = Config::default();
    let predictions = predict_all(&scenario.map, &scenario.agents, 0.0, &cfg.prediction, None);
    let field = Field::of_scenario(&scenario, &scenario.agents, &predictions, &cfg);
    BenchScene { scenario, predictions, field, cfg }
}
