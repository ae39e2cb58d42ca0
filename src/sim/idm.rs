//! Reactive agents: motorized agents on the map follow their lane (the straightest successors
//! from where they start) under the Intelligent Driver Model, reacting to the ego and to each
//! other; VRUs and agents off the map follow their logs.

use crate::geometry::{heading, Polyline};
use crate::scene::{Agent, AgentState, Map};

/// IDM constants (Treiber et al.): acceleration, comfortable braking, time headway, jam gap.
const A_MAX: f64 = 1.5;
const B_COMF: f64 = 2.0;
const HEADWAY: f64 = 1.5;
const GAP0: f64 = 2.0;
/// Agents and the ego within this lateral distance of a path count as on it [m].
const LANE_HALF_WIDTH: f64 = 1.8;

/// A road user as the drivers see it: position, speed along its heading, heading, length.
pub type Mover = (crate::geometry::Vec2, f64, f64, f64);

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
    /// when absent, then the ego and any other road users): (position, speed along heading,
    /// heading, length).
    pub fn advance(&mut self, agents: &[Agent], others: &[Option<Mover>], dt: f64) {
        let n = self.drivers.len();
        let mut acc = vec![0.0; n];
        for (i, d) in self.drivers.iter().enumerate() {
            let Some(d) = d else { continue };
            let mut gap = f64::INFINITY;
            let mut v_lead = d.v;
            for (j, other) in others.iter().enumerate() {
                let Some((p, v, yaw, len)) = *other else { continue };
                if j == i {
                    continue;
                }
                let pr = d.path.project(p);
                let ds = pr.s - d.s;
                if pr.d.abs() < LANE_HALF_WIDTH && ds > 0.0 && ds < 150.0 {
                    let g = ds - (agents[i].length + len) / 2.0;
                    if g < gap {
                        gap = g;
                        v_lead = v * (yaw - d.path.heading_at(pr.s)).cos();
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
