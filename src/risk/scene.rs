//! Risk identification on a scenario with a map, frame by frame along the ego's closed-loop path:
//! each visible actor's score is the largest value of its own field over the ego footprint, and
//! it is flagged when the score exceeds the threshold.

use serde::Serialize;

use crate::config::{Config, VisibilityShape};
use crate::field::Field;
use crate::geometry::{heading, left_normal, v2};
use crate::predict::predict_all;
use crate::scene::Scenario;
use crate::sim::contact::Box2;
use crate::sim::Trace;

use super::visibility::{occluders, Shape, Visibility};

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ActorRisk {
    pub id: String,
    /// None when the actor is absent or not visible.
    pub score: Option<f64>,
    pub flagged: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameRisk {
    pub t: f64,
    pub actors: Vec<ActorRisk>,
}

/// Scores every actor at every step of `trace` (the ego's driven path).
pub fn identify(scenario: &Scenario, cfg: &Config, trace: &Trace) -> Vec<FrameRisk> {
    let fp = &trace.footprint;
    let shape = match cfg.risk.visibility {
        VisibilityShape::Convex => Shape::Convex,
        VisibilityShape::Exact => Shape::Exact,
    };
    trace
        .steps
        .iter()
        .zip(&trace.agents)
        .map(|(s, states)| {
            let preds = predict_all(&scenario.map, &scenario.agents, s.t, &cfg.prediction, None);
            let field = Field::of_scenario(scenario, &scenario.agents, &preds, cfg);
            let boxes: Vec<_> = scenario
                .agents
                .iter()
                .zip(states)
                .filter_map(|(a, st)| {
                    st.map(|st| (a.class, Box2 { c: st.pos, yaw: st.yaw, length: a.length, width: a.width }))
                })
                .collect();
            let vis = Visibility::new(
                &scenario.map,
                v2(s.x, s.y),
                &occluders(&boxes),
                cfg.risk.rays,
                cfg.risk.max_range,
                shape,
            );
            let (h, n) = (heading(s.yaw), left_normal(heading(s.yaw)));
            let actors = scenario
                .agents
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    let visible = states[i].is_some_and(|st| vis.contains(st.pos));
                    let score = field.agents.iter().find(|f| f.agent == i).filter(|_| visible).map(|f| {
                        fp.samples
                            .iter()
                            .map(|b| f.value_at(v2(s.x, s.y) + h * (b.x - fp.center_offset) + n * b.y, None))
                            .fold(0.0, f64::max)
                    });
                    ActorRisk { id: a.id.clone(), score, flagged: score.is_some_and(|v| v > cfg.risk.threshold) }
                })
                .collect();
            FrameRisk { t: s.t, actors }
        })
        .collect()
}
