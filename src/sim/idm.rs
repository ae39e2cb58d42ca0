//! Reactive agents: motorized agents on the map follow their lane (the straightest successors
//! from where they start) under the Intelligent Driver Model, reacting to the ego and to each
//! other; VRUs and agents off the map follow their logs.

use crate::geometry::{box_corners, heading, Polyline};
use crate::scene::{Agent, AgentState, Map};

/// IDM constants (Treiber et al.): acceleration, comfortable braking, time headway, jam gap.
const A_MAX: f64 = 1.5;
const B_COMF: f64 = 2.0;
const HEADWAY: f64 = 1.5;
const GAP0: f64 = 2.0;
/// A road user whose box comes within this much of a driver's own half width beside its path is
/// in its way [m]: the box, not its centre, so that a car merging or crossing at an angle is seen
/// as soon as its nose enters the lane, and a car in the next lane is not.
const LATERAL_MARGIN: f64 = 0.3;

/// A road user as the drivers see it: its box's centre, speed along its heading, heading,
/// length and width.
pub type Mover = (crate::geometry::Vec2, f64, f64, f64, f64);

/// One reactive agent.
#[derive(Debug, Clone)]
struct Driver {
    path: Polyline,
    s: f64,
    v: f64,
    v_desired: f64,
}

/// The reactive traffic.
#[derive(Debug, Clone)]
pub struct Traffic {
    drivers: Vec<Option<Driver>>,
    /// Simulated history of every agent (states so far).
    pub history: Vec<Vec<AgentState>>,
}

/// The gap [m] from a driver at station `s` of `path` (its box `length` x `width`) to a road
/// user `m` ahead whose box reaches into its way, with that user's speed along the path; None when
/// `m` is behind, beyond 150 m or beside the way.
fn in_the_way(path: &Polyline, s: f64, length: f64, width: f64, m: Mover) -> Option<(f64, f64)> {
    let (p, v, yaw, len, w) = m;
    let centre = path.project(p);
    if centre.s - s <= 0.0 || centre.s - s >= 150.0 {
        return None;
    }
    // The box's extent along and across the path, from its corners.
    let (mut s_min, mut d_min, mut d_max) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for c in box_corners(p, yaw, len, w) {
        let q = path.project(c);
        (s_min, d_min, d_max) = (s_min.min(q.s), d_min.min(q.d), d_max.max(q.d));
    }
    let reach = width / 2.0 + LATERAL_MARGIN;
    (d_min < reach && d_max > -reach).then(|| (s_min - s - length / 2.0, v * (yaw - path.heading_at(centre.s)).cos()))
}

impl Traffic {
    pub fn new(map: &Map, agents: &[Agent]) -> Traffic {
        let drivers = agents
            .iter()
            .map(|a| {
                let s0 = a.track.state_at(a.track.start())?;
                if a.class.is_vru() {
                    return None;
                }
                let lane = map.match_lane(s0.pos, s0.yaw)?;
                let seq = crate::routing::straightest(map, lane, 500.0);
                let path = Polyline::new(seq.iter().flat_map(|&i| map.lanes[i].centerline.points().iter().copied()))?;
                let v_desired = a.track.states.iter().map(|s| s.v).fold(s0.v, f64::max).max(1.0);
                Some(Driver { s: path.project(s0.pos).s, path, v: s0.v, v_desired })
            })
            .collect();
        Traffic { drivers, history: vec![Vec::new(); agents.len()] }
    }

    /// States of every agent at time `t` (None when absent), recorded into the history.
    pub fn states(&mut self, agents: &[Agent], t: f64) -> Vec<Option<AgentState>> {
        let out: Vec<Option<AgentState>> = agents
            .iter()
            .zip(&self.drivers)
            .map(|(a, d)| match d {
                Some(d) if t >= a.track.start() - 1e-9 => {
                    let yaw = d.path.heading_at(d.s);
                    Some(AgentState { t, pos: d.path.point_at(d.s), yaw, v: d.v, vel: heading(yaw) * d.v, acc: 0.0 })
                }
                Some(_) => None,
                None => a.track.state_at(t),
            })
            .collect();
        for (h, s) in self.history.iter_mut().zip(&out) {
            if let Some(s) = s {
                h.push(*s);
            }
        }
        out
    }

    /// Advances the IDM drivers by `dt`, given everyone's current boxes (the agents by index, None
    /// when absent, then the ego and any other road users): (box centre, speed along heading,
    /// heading, length, width).
    pub fn advance(&mut self, agents: &[Agent], others: &[Option<Mover>], dt: f64) {
        let n = self.drivers.len();
        let mut acc = vec![0.0; n];
        for (i, d) in self.drivers.iter().enumerate() {
            let Some(d) = d else { continue };
            let mut gap = f64::INFINITY;
            let mut v_lead = d.v;
            for (j, other) in others.iter().enumerate() {
                let Some(m) = *other else { continue };
                if j == i {
                    continue;
                }
                if let Some((g, v)) = in_the_way(&d.path, d.s, agents[i].length, agents[i].width, m) {
                    if g < gap {
                        (gap, v_lead) = (g, v);
                    }
                }
            }
            let free = 1.0 - (d.v / d.v_desired).powi(4);
            let interaction = if gap.is_finite() {
                let s_star = GAP0 + d.v * HEADWAY + d.v * (d.v - v_lead) / (2.0 * (A_MAX * B_COMF).sqrt());
                (s_star.max(0.0) / gap.max(0.1)).powi(2)
            } else {
                0.0
            };
            acc[i] = (A_MAX * (free - interaction)).max(-9.0);
        }
        for (d, a) in self.drivers.iter_mut().zip(acc) {
            if let Some(d) = d {
                let v_next = (d.v + a * dt).max(0.0);
                d.s += 0.5 * (d.v + v_next) * dt;
                d.v = v_next;
            }
        }
    }

    /// The agents with their simulated history as tracks (for causal prediction). A simulated
    /// agent no longer follows an occupancy set's boxes and shapes: it is seen with its own box
    /// (the one covering them) and predicted like any other; an occupancy set that follows its
    /// log keeps it, the file's own prediction.
    pub fn as_agents(&self, agents: &[Agent]) -> Vec<Agent> {
        agents
            .iter()
            .zip(&self.history)
            .zip(&self.drivers)
            .map(|((a, h), d)| {
                let mut a = a.clone();
                match d {
                    _ if h.is_empty() => {}
                    Some(_) => {
                        a.track.states = h.clone();
                        a.sizes.clear();
                        a.shapes.clear();
                    }
                    None if a.sizes.is_empty() => a.track.states = h.clone(),
                    // An occupancy set followed as logged: the file's prediction stays whole.
                    None => {}
                }
                a
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::v2;

    #[test]
    fn a_box_in_the_way_is_seen_by_its_corners_not_its_centre() {
        let path = Polyline::new([v2(0.0, 0.0), v2(200.0, 0.0)]).unwrap();
        let (length, width) = (4.5, 1.8);
        // Merging at 0.5 rad with its centre 2.2 m beside the path: its nose is in the lane; the
        // gap runs to the box's nearest extent along the path.
        let merging = (v2(30.0, 2.2), 8.0, -0.5, 4.5, 1.8);
        let (gap, v) = in_the_way(&path, 10.0, length, width, merging).unwrap();
        let near_s = 30.0 - 2.25 * 0.5f64.cos() - 0.9 * 0.5f64.sin();
        assert!((gap - (near_s - 10.0 - 2.25)).abs() < 0.3, "gap {gap}");
        assert!((v - 8.0 * 0.5f64.cos()).abs() < 1e-9);
        // A car in the next lane, 3.5 m beside the path, is not in the way; nor one behind.
        assert!(in_the_way(&path, 10.0, length, width, (v2(30.0, 3.5), 8.0, 0.0, 4.5, 1.8)).is_none());
        assert!(in_the_way(&path, 10.0, length, width, (v2(5.0, 0.0), 8.0, 0.0, 4.5, 1.8)).is_none());
        // One ahead in the lane: the gap between the boxes.
        let (gap, _) = in_the_way(&path, 10.0, length, width, (v2(30.0, 0.3), 5.0, 0.0, 4.0, 1.8)).unwrap();
        assert!((gap - (30.0 - 2.0 - 10.0 - 2.25)).abs() < 1e-9, "gap {gap}");
    }
}
