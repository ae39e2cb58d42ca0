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

use crate::config::{Config, Tracker};
use crate::contact::distance;
use crate::geometry::{v2, Vec2};

use super::boxes::{actor_box, ego_box};
use super::kalman::Kalman;
use super::mc_risk::McRisk;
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
    let mut h = seed ^ crate::rng::GOLDEN;
    for p in parts {
        for b in p.bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01B3);
        }
        h = h.rotate_left(17) ^ 0xA5;
    }
    crate::rng::unit(crate::rng::mix(h.wrapping_add(crate::rng::GOLDEN)))
}

/// Frame competition: each score times (score / the frame's largest)^`w`.
fn share(row: &mut BTreeMap<String, f64>, w: f64) {
    let top = row.values().copied().fold(0.0, f64::max);
    if top > 0.0 {
        for v in row.values_mut() {
            *v *= (*v / top).powf(w);
        }
    }
}

/// The actor's Kalman filter with `noise` (white-noise acceleration, position noise), updated
/// with its position `p` at `t`.
fn filter<'a>(filters: &'a mut BTreeMap<String, Kalman>, id: &str, p: Vec2, t: f64, noise: (f64, f64)) -> &'a Kalman {
    let kf = filters.entry(id.to_string()).or_insert_with(|| Kalman::new(p, t, noise.0, noise.1));
    if kf.t < t {
        kf.update(p, t);
    }
    kf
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
    let mc = McRisk::new(&cfg);
    let mut out = ScenarioScores::default();
    let mut filters: BTreeMap<String, Kalman> = BTreeMap::new();
    // Score memory: (time, held score) per actor.
    let mut held: BTreeMap<String, (f64, f64)> = BTreeMap::new();
    for (frame, actors) in tracks(states, s.velocity_window, s.motion_window) {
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
                    if s.tracker == Tracker::Kalman && known.is_none() {
                        let kf =
                            filter(&mut filters, &id, tr.pos, t, (s.tracker_accel_noise, s.tracker_position_noise));
                        (tr.pos, tr.vel) = (v2(kf.x[0], kf.x[1]), v2(kf.x[2], kf.x[3]));
                    }
                    mc.score(&tr, known, t)
                }
                Method::Range => 1.0 / (1.0 + distance(&ego_box(), &actor_box(tr.pos, tr.vel, known))),
                Method::Kalman => {
                    let kf = filter(&mut filters, &id, tr.pos, t, (s.kalman_accel_noise, s.kalman_position_noise));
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
        let exponent = match method {
            Method::Kalman => s.kalman_frame_share,
            Method::Range => s.range_frame_share,
            Method::Random => 0.0,
            Method::McRisk => s.frame_share,
        };
        if exponent > 0.0 {
            share(&mut row, exponent);
        }
        out.scores.insert(frame, row);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two actors standing still in the ego frame, one 6 m ahead, one 12 m ahead.
    fn two_actors() -> States {
        let frames = (1..=4)
            .map(|f| (f, vec![("near".to_string(), v2(6.0, 0.0)), ("far".to_string(), v2(12.0, 0.0))]))
            .collect();
        States { name: "1_test".into(), frames, observed: BTreeMap::new() }
    }

    #[test]
    fn each_method_reads_its_own_frame_competition() {
        let s = two_actors();
        let ratio = |method: Method, cfg: &Config| {
            let row = &score(&s, method, Ablation::None, cfg).scores[&4];
            row["far"] / row["near"]
        };
        let base = Config::default();
        let (range0, kalman0) = (ratio(Method::Range, &base), ratio(Method::Kalman, &base));
        assert!(range0 > 0.0 && range0 < 1.0 && kalman0 > 0.0 && kalman0 < 1.0, "{range0} {kalman0}");
        // `frame_share` (MC-Risk's) damps neither baseline.
        let mut c = base.clone();
        c.risk.frame_share = 2.0;
        assert!((ratio(Method::Range, &c) - range0).abs() < 1e-12);
        assert!((ratio(Method::Kalman, &c) - kalman0).abs() < 1e-12);
        // `kalman_frame_share` damps the outscored actor for Kalman only.
        let mut c = base.clone();
        c.risk.kalman_frame_share = 2.0;
        assert!((ratio(Method::Kalman, &c) - kalman0.powi(3)).abs() < 1e-12);
        assert!((ratio(Method::Range, &c) - range0).abs() < 1e-12);
        // `range_frame_share` for Range only.
        let mut c = base.clone();
        c.risk.range_frame_share = 2.0;
        assert!((ratio(Method::Range, &c) - range0.powi(3)).abs() < 1e-12);
        assert!((ratio(Method::Kalman, &c) - kalman0).abs() < 1e-12);
    }

    /// An actor closing in from 20 m ahead, with jitter across the lane.
    fn approaching() -> States {
        let frames = (1..=12)
            .map(|f| {
                let jitter = if f % 2 == 0 { 0.3 } else { -0.3 };
                (f, vec![("a".to_string(), v2(20.0 - 1.2 * f as f64, 1.0 + jitter))])
            })
            .collect();
        States { name: "1_test".into(), frames, observed: BTreeMap::new() }
    }

    #[test]
    fn mc_risks_tracker_and_the_kalman_baseline_each_read_their_own_filter_noise() {
        let s = approaching();
        let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs/riskbench.toml"));
        let base = Config::load(path).expect("the shipped RiskBench config");
        assert_eq!(base.risk.tracker, Tracker::Kalman);
        let scores = |method: Method, cfg: &Config| -> Vec<f64> {
            score(&s, method, Ablation::None, cfg).scores.values().map(|row| row["a"]).collect()
        };
        let differ = |a: &[f64], b: &[f64]| a.iter().zip(b).any(|(x, y)| (x - y).abs() > 1e-9);
        let (mc0, kf0) = (scores(Method::McRisk, &base), scores(Method::Kalman, &base));
        assert!(mc0.iter().any(|&v| v > 0.0) && kf0.iter().any(|&v| v > 0.0), "{mc0:?} {kf0:?}");
        let mut tracker = base.clone();
        (tracker.risk.tracker_accel_noise, tracker.risk.tracker_position_noise) = (0.5, 1.0);
        let mut baseline = base.clone();
        (baseline.risk.kalman_accel_noise, baseline.risk.kalman_position_noise) = (0.5, 1.0);
        assert!(differ(&scores(Method::McRisk, &tracker), &mc0), "MC-Risk reads its tracker's noise");
        assert!(!differ(&scores(Method::McRisk, &baseline), &mc0), "MC-Risk ignores the baseline's noise");
        assert!(differ(&scores(Method::Kalman, &baseline), &kf0), "the baseline reads its own noise");
        assert!(!differ(&scores(Method::Kalman, &tracker), &kf0), "the baseline ignores the tracker's noise");
    }
}
