//! Causal tracks from RiskBench states: at each frame, each actor's ego-frame position and a
//! velocity relative to the ego, fitted on frames <= t only.

use std::collections::BTreeMap;

use crate::geometry::Vec2;

use super::states::{States, HZ};

/// What a tracker knows of one actor at one frame, causally.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    pub pos: Vec2,
    /// Velocity relative to the ego frame [m/s] (zero with a single observation).
    pub vel: Vec2,
    /// Observations used.
    pub observations: usize,
}

/// Causal tracks: at each frame, for each actor seen, its position and a velocity fitted by
/// least squares over its observations in the last `window` seconds (frames <= t only).
pub fn tracks(states: &States, window: f64) -> Vec<(i64, Vec<(String, Track)>)> {
    let mut history: BTreeMap<&str, Vec<(f64, Vec2)>> = BTreeMap::new();
    let mut out = Vec::with_capacity(states.frames.len());
    for (frame, actors) in &states.frames {
        let t = *frame as f64 / HZ;
        let mut now = Vec::with_capacity(actors.len());
        for (id, p) in actors {
            let h = history.entry(id.as_str()).or_default();
            h.push((t, *p));
            h.retain(|(ti, _)| t - ti <= window + 1e-9);
            now.push((id.clone(), Track { pos: *p, vel: fit_velocity(h), observations: h.len() }));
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
        let tr = tracks(&s, 0.5);
        // 1 m per frame at 20 Hz ahead: 20 m/s along +x.
        let a = &tr[2].1[0].1;
        assert!((a.vel - v2(20.0, 0.0)).norm() < 1e-9 && a.observations == 3);
        let b = &tr[0].1[1].1;
        assert_eq!((b.vel, b.observations), (Vec2::zeros(), 1));
    }
}
