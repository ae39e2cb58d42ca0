//! Causal tracks from RiskBench states: at each frame, each actor's ego-frame position, a
//! velocity relative to the ego fitted by least squares over the last `velocity_window` seconds,
//! and how that velocity changes (relative acceleration and turn rate) over the last
//! `motion_window` seconds; frames <= t only.
//!
//! The ego's own motion is in these relative tracks: when the ego turns, a standing actor's
//! relative velocity turns the other way, which the turn rate captures.

use std::collections::BTreeMap;

use crate::geometry::{wrap_angle, Vec2};

use super::states::{States, HZ};

/// What a tracker knows of one actor at one frame, causally.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    pub pos: Vec2,
    /// Velocity relative to the ego frame [m/s] (zero with a single observation).
    pub vel: Vec2,
    /// Change of `vel` per second over the motion window [m/s^2] (zero without history).
    pub acc: Vec2,
    /// Turn rate of `vel` over the motion window [rad/s] (zero when either speed is below
    /// [`TURN_MIN_SPEED`] or without history).
    pub turn_rate: f64,
    /// Observations used for the velocity.
    pub observations: usize,
}

/// Below this relative speed a velocity has no reliable direction [m/s].
pub const TURN_MIN_SPEED: f64 = 0.5;

/// Per actor: recent positions (for the velocity) and fitted velocities (for its change).
#[derive(Default)]
struct History {
    positions: Vec<(f64, Vec2)>,
    velocities: Vec<(f64, Vec2)>,
}

/// Causal tracks of every actor at every frame (see the module doc).
pub fn tracks(states: &States, velocity_window: f64, motion_window: f64) -> Vec<(i64, Vec<(String, Track)>)> {
    let mut history: BTreeMap<&str, History> = BTreeMap::new();
    let mut out = Vec::with_capacity(states.frames.len());
    for (frame, actors) in &states.frames {
        let t = *frame as f64 / HZ;
        let mut now = Vec::with_capacity(actors.len());
        for (id, p) in actors {
            let h = history.entry(id.as_str()).or_default();
            h.positions.push((t, *p));
            h.positions.retain(|(ti, _)| t - ti <= velocity_window + 1e-9);
            let vel = fit_velocity(&h.positions);
            let observations = h.positions.len();
            if observations >= 2 {
                h.velocities.push((t, vel));
            }
            h.velocities.retain(|(ti, _)| t - ti <= motion_window + 1e-9);
            let (mut acc, mut turn_rate) = (Vec2::zeros(), 0.0);
            if let (Some(&(t0, v0)), true) = (h.velocities.first(), observations >= 2) {
                let dt = t - t0;
                if dt > 1e-9 {
                    acc = (vel - v0) / dt;
                    if v0.norm() > TURN_MIN_SPEED && vel.norm() > TURN_MIN_SPEED {
                        turn_rate = wrap_angle(vel.y.atan2(vel.x) - v0.y.atan2(v0.x)) / dt;
                    }
                }
            }
            now.push((id.clone(), Track { pos: *p, vel, acc, turn_rate, observations }));
        }
        out.push((*frame, now));
    }
    out
}

/// Least-squares slope of position over time.
fn fit_velocity(h: &[(f64, Vec2)]) -> Vec2 {
    if h.len() < 2 {
        return Vec2::zeros();
    }
    let n = h.len() as f64;
    let tm = h.iter().map(|x| x.0).sum::<f64>() / n;
    let pm = h.iter().map(|x| x.1).sum::<Vec2>() / n;
    let (mut num, mut den) = (Vec2::zeros(), 0.0);
    for (t, p) in h {
        num += (p - pm) * (t - tm);
        den += (t - tm) * (t - tm);
    }
    if den > 0.0 {
        num / den
    } else {
        Vec2::zeros()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::v2;

    #[test]
    fn velocity_is_a_causal_least_squares_slope() {
        let text = r#"{"2": {"a": [1.0, 11.0]}, "1": {"a": [1.0, 10.0], "b": [0.0, 5.0]}, "3": {"a": [1.0, 12.0]}}"#;
        let s = super::super::riskbench::parse_state_file("s.json", "s", text).unwrap();
        let tr = tracks(&s, 0.5, 0.25);
        // 1 m per frame at 20 Hz ahead: 20 m/s along +x.
        let a = &tr[2].1[0].1;
        assert!((a.vel - v2(20.0, 0.0)).norm() < 1e-9 && a.observations == 3);
        assert!(a.acc.norm() < 1e-9 && a.turn_rate == 0.0);
        let b = &tr[0].1[1].1;
        assert_eq!((b.vel, b.observations), (Vec2::zeros(), 1));
    }

    #[test]
    fn a_circle_gives_its_turn_rate() {
        // An actor on a circle of radius 10 m at 0.5 rad/s (5 m/s), sampled at 20 Hz.
        let frames: Vec<String> = (1..=40)
            .map(|k| {
                let a = 0.5 * k as f64 / HZ;
                // [u, v] = [-y, x] in the state file.
                format!("\"{k}\": {{\"a\": [{}, {}]}}", -(10.0 * a.sin()), 10.0 * a.cos())
            })
            .collect();
        let s = super::super::riskbench::parse_state_file("s.json", "s", &format!("{{{}}}", frames.join(","))).unwrap();
        let tr = tracks(&s, 0.1, 0.5);
        let last = &tr[39].1[0].1;
        assert!((last.turn_rate - 0.5).abs() < 1e-3, "{}", last.turn_rate);
        // Centripetal: |a| = v w = 2.5 m/s^2 (approximately, over a finite window).
        assert!((last.acc.norm() - 2.5).abs() < 0.05, "{}", last.acc.norm());
    }
}
