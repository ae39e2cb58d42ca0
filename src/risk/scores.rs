//! Actor-level risk scores r_{i,t} on RiskBench states, by method: MC-Risk (actor i's own field
//! over the ego footprint), and the baselines Range (box gap), Kalman (constant-velocity Kalman
//! forecast, smallest gap discounted with lead time) and Random (seeded).
//!
//! RiskBench states carry no classes, sizes or speeds: every actor is taken as a car (4.5 x 1.8 m),
//! predicted with constant velocity relative to the ego, and its MAF uses that relative speed.
//! A full recording also gives class, size, heading and relative velocity: MC-Risk then weighs
//! the MAF by class and scores VRUs with their VRF, and the baselines use the real boxes.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::config::Config;
use crate::field::maf::ModeField;
use crate::field::vrf::VrfField;
use crate::geometry::{v2, Vec2};
use crate::plan::footprint::Footprint;
use crate::predict::{Mode, ModePoint};
use crate::scene::{AgentClass, AgentState};
use crate::sim::contact::{distance, Box2};

use super::riskbench::{tracks, Observed, States, HZ};

/// Scoring method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    McRisk,
    Range,
    Kalman,
    Random,
}

/// The paper's ablations of MC-Risk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Ablation {
    None,
    NoVelocityWidth,
    NoVrf,
    NoRpf,
}

/// Scores of one scenario and what was skipped.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ScenarioScores {
    pub scores: BTreeMap<String, BTreeMap<String, f64>>,
    /// Actor-frames scored from a single observation (no velocity yet).
    pub single_observation: usize,
}

const CAR: (f64, f64) = (4.5, 1.8);

fn ego_box() -> Box2 {
    Box2 { c: Vec2::zeros(), yaw: 0.0, length: CAR.0, width: CAR.1 }
}

fn actor_box(p: Vec2, vel: Vec2, known: Option<&Observed>) -> Box2 {
    if let Some(o) = known {
        return Box2 { c: p, yaw: o.yaw, length: o.length, width: o.width };
    }
    let yaw = if vel.norm() > 0.5 { vel.y.atan2(vel.x) } else { 0.0 };
    Box2 { c: p, yaw, length: CAR.0, width: CAR.1 }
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

/// Constant-velocity Kalman filter on (x, y, vx, vy), white-noise acceleration.
#[derive(Debug, Clone)]
struct Kalman {
    x: [f64; 4],
    p: [[f64; 4]; 4],
    t: f64,
}

impl Kalman {
    const ACCEL_NOISE: f64 = 2.0;
    const POS_NOISE: f64 = 0.3;

    fn new(z: Vec2, t: f64) -> Kalman {
        let mut p = [[0.0; 4]; 4];
        p[0][0] = Self::POS_NOISE.powi(2);
        p[1][1] = Self::POS_NOISE.powi(2);
        p[2][2] = 100.0;
        p[3][3] = 100.0;
        Kalman { x: [z.x, z.y, 0.0, 0.0], p, t }
    }

    fn update(&mut self, z: Vec2, t: f64) {
        let dt = (t - self.t).max(0.0);
        self.t = t;
        let f = nalgebra::Matrix4::new(1.0, 0.0, dt, 0.0, 0.0, 1.0, 0.0, dt, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
        let q = Self::ACCEL_NOISE.powi(2);
        let (d2, d3, d4) = (dt * dt, dt * dt * dt / 2.0, dt.powi(4) / 4.0);
        let qm = nalgebra::Matrix4::new(d4, 0.0, d3, 0.0, 0.0, d4, 0.0, d3, d3, 0.0, d2, 0.0, 0.0, d3, 0.0, d2) * q;
        let x = f * nalgebra::Vector4::from(self.x);
        let p = f * nalgebra::Matrix4::from(self.p) * f.transpose() + qm;
        let h = nalgebra::Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0);
        let s = h * p * h.transpose() + nalgebra::Matrix2::identity() * Self::POS_NOISE.powi(2);
        let Some(s_inv) = s.try_inverse() else { return };
        let k = p * h.transpose() * s_inv;
        let y = nalgebra::Vector2::new(z.x, z.y) - h * x;
        let x = x + k * y;
        let p = (nalgebra::Matrix4::identity() - k * h) * p;
        self.x = [x[0], x[1], x[2], x[3]];
        self.p = p.into();
    }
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
            let known = if states.observed.is_empty() { None } else { states.observed.get(&(frame, id.clone())) };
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
        out.scores.insert(frame.to_string(), row);
    }
    out
}
