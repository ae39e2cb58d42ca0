//! Actor-level risk scores r_{i,t} on RiskBench states, by method: MC-Risk (actor i's own field
//! over the ego footprint), and the baselines Range (box gap), Kalman (constant-velocity Kalman
//! forecast, smallest gap discounted with lead time) and Random (seeded).
//!
//! RiskBench states carry no classes, sizes or speeds: every actor is taken as a car (4.5 x 1.8 m),
//! predicted with constant velocity relative to the ego, and its MAF uses that relative speed.
//! A full recording also gives class, size, heading and relative velocity: MC-Risk then weighs
//! the MAF by class and scores VRUs with their VRF, and the baselines use the real boxes.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::config::Config;
use crate::field::maf::ModeField;
use crate::field::vrf::VrfField;
use crate::geometry::v2;
use crate::plan::footprint::Footprint;
use crate::predict::{Mode, ModePoint};
use crate::scene::{AgentClass, AgentState};
use crate::sim::contact::distance;

use super::boxes::{actor_box, ego_box, CAR};
use super::kalman::Kalman;
use super::method::{Ablation, Method};
use super::states::{States, HZ};
use super::tracks::tracks;

/// Scores of one scenario and what was skipped.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ScenarioScores {
    pub scores: BTreeMap<i64, BTreeMap<String, f64>>,
    /// Actor-frames scored from a single observation (no velocity yet).
    pub single_observation: usize,
}

/// A SplitMix64 hash of the inputs, as a uniform number in [0, 1).
fn uniform(seed: u64, parts: &[&str]) -> f64 {
    let mut h = seed ^ 0x9E37_79B9_7F4A_7C15;
    for p in parts {
        for b in p.bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01B3);
        }
        h = h.rotate_left(17) ^ 0xA5;
    }
    h = h.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = h;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64
}

/// Scores every (frame, actor) of `states` with `method`.
pub fn score(states: &States, method: Method, ablation: Ablation, cfg: &Config) -> ScenarioScores {
    let s = &cfg.risk;
    let mut cfg = cfg.clone();
    match ablation {
        Ablation::NoVelocityWidth => cfg.field.ablation.no_velocity_width = true,
        Ablation::NoVrf => cfg.field.ablation.no_vrf = true,
        Ablation::NoRpf => cfg.field.ablation.no_rpf = true,
        Ablation::None => {}
    }
    let maf = cfg.effective_maf();
    // The ego footprint, grown by the score margin, sampled a little more densely when grown.
    let grow = cfg.risk.score_margin;
    let extra = if grow > 0.0 { 2 } else { 0 };
    let footprint = Footprint::new(
        CAR.0 + 2.0 * grow,
        CAR.1 + 2.0 * grow,
        0.0,
        cfg.plan.footprint_samples_long + extra,
        cfg.plan.footprint_samples_lat + extra,
    );
    let steps = (cfg.prediction.horizon / cfg.prediction.dt).round() as usize;
    let mut out = ScenarioScores::default();
    let mut filters: BTreeMap<String, Kalman> = BTreeMap::new();
    // Score memory: (time, held score) per actor.
    let mut held: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    for (frame, actors) in tracks(states, s.velocity_window) {
        let t = frame as f64 / HZ;
        let mut row = BTreeMap::new();
        for (id, mut tr) in actors {
            // Only recordings know more than positions (no key built for state files).
            let known = states.observed(frame, &id);
            if let Some(o) = known {
                // The recording's velocity, not one estimated from positions.
                tr.vel = o.vel;
            } else if tr.observations < 2 {
                out.single_observation += 1;
            }
            let value = match method {
                Method::McRisk => {
                    let class = known.map_or(AgentClass::Car, |o| o.class);
                    if class.is_vru() && !cfg.field.ablation.no_vrf {
                        let st = AgentState {
                            t,
                            pos: tr.pos,
                            yaw: known.map_or(0.0, |o| o.yaw),
                            v: tr.vel.norm(),
                            vel: tr.vel,
                            acc: 0.0,
                        };
                        let f = VrfField::new(&st, class, &cfg.field.vrf);
                        footprint.samples.iter().map(|b| f.value(v2(b.x, b.y))).fold(0.0, f64::max)
                    } else {
                        let points = (0..=steps)
                            .map(|k| {
                                let tau = k as f64 * cfg.prediction.dt;
                                ModePoint { t: tau, pos: tr.pos + tr.vel * tau, v: tr.vel.norm() }
                            })
                            .collect();
                        let (m_v, t_factor) = (maf.mass.get(class), maf.type_factor.get(class));
                        match ModeField::new(&Mode { probability: 1.0, points }, m_v, t_factor, &maf) {
                            Some(f) => footprint.samples.iter().map(|b| f.value(v2(b.x, b.y))).fold(0.0, f64::max),
                            None => 0.0,
                        }
                    }
                }
                Method::Range => 1.0 / (1.0 + distance(&ego_box(), &actor_box(tr.pos, tr.vel, known))),
                Method::Kalman => {
                    let kf = filters.entry(id.clone()).or_insert_with(|| Kalman::new(tr.pos, t));
                    if kf.t < t {
                        kf.update(tr.pos, t);
                    }
                    let (p, v) = (v2(kf.x[0], kf.x[1]), v2(kf.x[2], kf.x[3]));
                    let n = (s.kalman_horizon / 0.1).round() as usize;
                    (0..=n)
                        .map(|k| {
                            let tau = k as f64 * 0.1;
                            (-tau / s.kalman_discount).exp()
                                / (1.0 + distance(&ego_box(), &actor_box(p + v * tau, v, known)))
                        })
                        .fold(0.0, f64::max)
                }
                Method::Random => uniform(s.seed, &[&states.name, &frame.to_string(), &id]),
            };
            let value = if s.hold_time > 0.0 && method != Method::Random {
                let prev = held.get(&id).map_or(0.0, |&(tp, v)| v * (-(t - tp) / s.hold_time).exp());
                let v = value.max(prev);
                held.insert(id.clone(), (t, v));
                v
            } else {
                value
            };
            row.insert(id, value);
        }
        out.scores.insert(frame, row);
    }
    out
}
