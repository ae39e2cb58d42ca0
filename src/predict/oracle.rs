//! The oracle: the agent's logged future. For analysis only; always labelled `oracle`.

use super::{Context, Mode, ModePoint, Predictor};
use crate::scene::Agent;

pub struct Oracle;

impl Predictor for Oracle {
    fn name(&self) -> &'static str {
        "oracle"
    }

    fn predict(&self, ctx: &Context<'_>, agent: &Agent) -> Vec<Mode> {
        let points: Vec<ModePoint> = (0..=ctx.steps())
            .map_while(|i| {
                let t = i as f64 * ctx.params.dt;
                agent.track.state_at(ctx.t0 + t).map(|s| ModePoint { t, pos: s.pos, v: s.v })
            })
            .collect();
        if points.is_empty() {
            vec![]
        } else {
            vec![Mode { probability: 1.0, points }]
        }
    }
}
