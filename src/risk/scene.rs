//! Risk identification on a scenario with a map, frame by frame along the ego's closed-loop path:
//! each visible actor's score is the largest value of its own field over the ego footprint, and
//! it is flagged when the score exceeds the threshold.

use serde::Serialize;

use crate::config::{Config, ScoreVariant, VisibilityShape};
use crate::contact::Box2;
use crate::field::maf::ModeField;
use crate::field::{Grid, Scratch};
use crate::plan::Observer;
use crate::predict::{Mode, ModePoint};
use crate::scene::Scenario;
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

/// Scores every actor at every step of `trace` (the ego's driven path) with the field the closed
/// loop planned on at that step (the trace's kept perceptions; a step without one, such as the
/// last, is perceived anew).
pub fn identify(scenario: &Scenario, cfg: &Config, trace: &Trace) -> Vec<FrameRisk> {
    let fp = &trace.footprint;
    let shape = match cfg.risk.visibility {
        VisibilityShape::Convex => Shape::Convex,
        VisibilityShape::Exact => Shape::Exact,
    };
    let mut scratch = Scratch::default();
    let observer = Observer::new(scenario, cfg);
    trace
        .steps
        .iter()
        .zip(&trace.agents)
        .enumerate()
        .map(|(k, (s, states))| {
            let ego_field = (cfg.risk.score == ScoreVariant::Interaction)
                .then(|| ego_plan_field(&trace.plans[k], trace.dt, cfg))
                .flatten();
            let pose = s.state.pose;
            let centre = pose.centre(&trace.body);
            let grid = Grid::centred(centre, cfg.grid.size_x, cfg.grid.size_y, cfg.grid.resolution);
            let ego_grid = ego_field.as_ref().map(|f| {
                let mut g = vec![0.0; grid.len()];
                f.raster_add(&grid, &mut scratch, &mut g);
                g
            });
            let fresh;
            let perception = match trace.perception_at(k) {
                Some(p) if s.since_plan.abs() < 1e-9 => p,
                _ => {
                    fresh = observer.at(s.t);
                    &fresh
                }
            };
            let field = &perception.field;
            let boxes: Vec<_> = scenario
                .agents
                .iter()
                .zip(states)
                .filter_map(|(a, st)| {
                    st.map(|st| (a.class, Box2 { c: st.pos, yaw: st.yaw, length: a.length, width: a.width }))
                })
                .collect();
            let vis =
                Visibility::new(&scenario.map, centre, &occluders(&boxes), cfg.risk.rays, cfg.risk.max_range, shape);
            let actors = scenario
                .agents
                .iter()
                .enumerate()
                .map(|(i, a)| {
                    let visible = states[i].is_some_and(|st| vis.contains(st.pos));
                    let score =
                        field.agents.iter().find(|f| f.agent == i).filter(|_| visible).map(|f| match &ego_grid {
                            Some(eg) => {
                                let mut own = vec![0.0; grid.len()];
                                f.raster_add(&grid, &mut scratch, &mut own);
                                own.iter().zip(eg).map(|(a, b)| a * b).fold(0.0, f64::max)
                            }
                            None => {
                                fp.samples.iter().map(|b| f.value_at(pose.world_from_ego(*b), None)).fold(0.0, f64::max)
                            }
                        });
                    ActorRisk { id: a.id.clone(), score, flagged: score.is_some_and(|v| v > cfg.risk.threshold) }
                })
                .collect();
            FrameRisk { t: s.t, actors }
        })
        .collect()
}

/// The MAF of the ego's planned path (footprint centres every `dt`), as a car.
fn ego_plan_field(plan: &[crate::geometry::Vec2], dt: f64, cfg: &Config) -> Option<ModeField> {
    let points: Vec<ModePoint> = plan
        .iter()
        .enumerate()
        .map(|(j, p)| {
            let v = if j + 1 < plan.len() {
                (plan[j + 1] - p).norm() / dt
            } else if j > 0 {
                (p - plan[j - 1]).norm() / dt
            } else {
                0.0
            };
            ModePoint { t: j as f64 * dt, pos: *p, v }
        })
        .collect();
    let maf = cfg.effective_maf();
    ModeField::new(&Mode { probability: 1.0, points }, maf.mass.car, maf.type_factor.car, &maf)
}
