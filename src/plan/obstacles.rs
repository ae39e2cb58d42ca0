//! Predicted occupancy of the other agents, for collision avoidance: at every plan step, the
//! footprints each likely mode puts its agent in, covered by circles. The MAF of a standing agent
//! vanishes (a(s) = q (s - s_pt)^2 with s_pt = 0), so risk alone does not keep the ego off a
//! stopped car; these keep-out constraints do.

use crate::contact::Box2;
use crate::geometry::{heading, Vec2};
use crate::predict::Prediction;
use crate::scene::Agent;

/// A disc [m].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    pub c: Vec2,
    pub r: f64,
    /// The agent it covers (scenario index).
    pub agent: usize,
}

/// Offsets along the body and the radius of the circles covering a `length` x `width` box.
pub fn cover(length: f64, width: f64) -> (Vec<f64>, f64) {
    let n = (length / width).ceil().clamp(1.0, 5.0) as usize;
    let piece = length / n as f64;
    let offsets = (0..n).map(|i| -length / 2.0 + piece * (i as f64 + 0.5)).collect();
    (offsets, ((piece / 2.0).powi(2) + (width / 2.0).powi(2)).sqrt())
}

/// Per plan step k (time k dt), the circles of every agent mode with probability at least
/// `min_probability` (the most likely mode of each agent always counts), and the boxes they
/// cover (for the exact check of [`super::safety`]). Each box is the agent's at that time (an
/// occupancy set's grows with the time ahead).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Obstacles {
    pub steps: Vec<Vec<Circle>>,
    /// Per plan step, (agent, its box) of the same modes.
    pub boxes: Vec<Vec<(usize, Box2)>>,
}

impl Obstacles {
    pub fn from_predictions<'a>(
        agents: &[Agent],
        predictions: impl IntoIterator<Item = &'a Prediction>,
        steps: usize,
        dt: f64,
        min_probability: f64,
    ) -> Obstacles {
        let mut out = vec![Vec::new(); steps + 1];
        let mut boxes = vec![Vec::new(); steps + 1];
        for pr in predictions {
            let a = &agents[pr.agent];
            // An occupancy set's box changes along its track; any other agent's is fixed.
            let set = !a.sizes.is_empty();
            let fixed = cover(a.length, a.width);
            let best = pr.modes.iter().map(|m| m.probability).fold(0.0, f64::max);
            for m in pr.modes.iter().filter(|m| m.probability >= min_probability || m.probability >= best) {
                let mut facing = pr.state.yaw;
                for (k, (circles, at)) in out.iter_mut().zip(boxes.iter_mut()).enumerate() {
                    let t = k as f64 * dt;
                    let Some((pos, yaw)) = pose_at(m, t, facing) else { continue };
                    facing = yaw;
                    let (length, width) = a.size_at(pr.state.t + t);
                    // An occupancy's box has its own heading (its covering box's), which the
                    // motion between occupancy centres need not follow.
                    let yaw = if set { a.track.state_at(pr.state.t + t).map_or(yaw, |s| s.yaw) } else { yaw };
                    let own = set.then(|| cover(length, width));
                    let (offsets, r) = own.as_ref().unwrap_or(&fixed);
                    let h = heading(yaw);
                    circles.extend(offsets.iter().map(|o| Circle { c: pos + h * *o, r: *r, agent: pr.agent }));
                    at.push((pr.agent, Box2 { c: pos, yaw, length, width }));
                }
            }
        }
        Obstacles { steps: out, boxes }
    }
}

/// Below this speed along a mode [m/s] its motion does not tell the agent's heading: a standing
/// car's mode that eases it onto its lane's centre moves it sideways, a creeping car's follows
/// the lane where the car stands turned against it (one reversing out of a space), and a box
/// turned along that motion lies across the lane (USA_Peach-4_1: a car standing in the goal
/// lane was kept out of as a box square to it, and the ego merged into its side).
const HEADING_SPEED: f64 = 1.0;

/// Position and heading of a mode at time `t` (None past its end); the heading follows the
/// motion where the mode moves at [`HEADING_SPEED`] or more, else it is `facing` (the heading
/// the agent had before).
fn pose_at(m: &crate::predict::Mode, t: f64, facing: f64) -> Option<(Vec2, f64)> {
    let pts = &m.points;
    if pts.last().is_none_or(|last| t > last.t + 1e-9) {
        return None;
    }
    let i = pts.partition_point(|p| p.t <= t).clamp(1, pts.len().max(2) - 1);
    if pts.len() < 2 {
        return Some((pts[0].pos, facing));
    }
    let (a, b) = (&pts[i - 1], &pts[i]);
    let w = ((t - a.t) / (b.t - a.t)).clamp(0.0, 1.0);
    let d = b.pos - a.pos;
    let moving = d.norm() >= HEADING_SPEED * (b.t - a.t);
    let yaw = if moving { d.y.atan2(d.x) } else { facing };
    Some((a.pos + d * w, yaw))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

    #[test]
    fn a_box_faces_along_its_modes_motion_only_where_the_mode_moves() {
        use crate::geometry::v2;
        use crate::predict::{Mode, ModePoint, Prediction};
        use crate::scene::{AgentClass, AgentState, Track};
        // A car standing at the origin facing south (-pi/2), predicted by two modes: one eases
        // it 0.2 m/s sideways (west) onto its lane's centre, the other drives it south-west at
        // 5 m/s for 0.3 s (turning out of a space), then stops.
        let state = AgentState { t: 0.0, pos: v2(0.0, 0.0), yaw: -FRAC_PI_2, v: 0.0, vel: v2(0.0, 0.0), acc: 0.0 };
        let agent = Agent {
            id: "car".into(),
            class: AgentClass::Car,
            length: 5.0,
            width: 2.0,
            track: Track { states: vec![state] },
            sizes: vec![],
            shapes: vec![],
        };
        let mode = |f: &dyn Fn(f64) -> Vec2| Mode {
            probability: 0.5,
            points: (0..=10).map(|k| k as f64 * 0.1).map(|t| ModePoint { t, pos: f(t), v: 0.0 }).collect(),
        };
        let sideways = mode(&|t| v2(-0.2 * t, 0.0));
        let south_west_then_stop = mode(&|t| v2(-1.0, -1.0) * (5.0 * t.min(0.3) / 2f64.sqrt()));
        let pr = Prediction { agent: 0, state, source: "test".into(), modes: vec![sideways, south_west_then_stop] };
        let obs = Obstacles::from_predictions(&[agent], [&pr], 10, 0.1, 0.0);
        for (k, step) in obs.boxes.iter().enumerate() {
            assert_eq!(step.len(), 2);
            // Easing sideways the car still faces south; having turned south-west and stopped,
            // it faces south-west (the heading its motion last gave), not its start heading.
            let (eased, turned) = (step[0].1.yaw, step[1].1.yaw);
            assert!((eased + FRAC_PI_2).abs() < 1e-9, "step {k}: box yaw {eased} where the car faces south");
            assert!(
                (turned + 3.0 * FRAC_PI_4).abs() < 1e-9,
                "step {k}: box yaw {turned} where the car faces south-west"
            );
        }
        // The eased mode's circles (the first three) lie along the heading (south), not across it.
        let xs: Vec<f64> = obs.steps[5].iter().take(3).map(|c| c.c.x).collect();
        assert_eq!(xs.len(), 3);
        assert!(xs.iter().all(|x| (x - xs[0]).abs() < 0.2), "circles across the car: {xs:?}");
    }

    #[test]
    fn circles_cover_the_box() {
        let (o, r) = cover(4.5, 1.8);
        assert_eq!(o.len(), 3);
        assert!((o[0] + 1.5).abs() < 1e-12 && (o[2] - 1.5).abs() < 1e-12);
        // Each corner of the box lies within a circle.
        assert!((0.75f64.powi(2) + 0.9f64.powi(2)).sqrt() <= r + 1e-12);
    }
}
