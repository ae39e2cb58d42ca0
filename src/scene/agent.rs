//! Traffic participants: class, timed states and tracks.

use serde::{Deserialize, Serialize};

use crate::geometry::{box_corners, wrap_angle, Vec2};

/// Traffic participant class.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AgentClass {
    Car,
    Truck,
    Bus,
    Motorcycle,
    Bicycle,
    Pedestrian,
}

impl AgentClass {
    /// Car, truck, bus, motorcycle.
    pub fn is_motorized(self) -> bool {
        !self.is_vru()
    }
    /// Bicycle, pedestrian.
    pub fn is_vru(self) -> bool {
        matches!(self, AgentClass::Bicycle | AgentClass::Pedestrian)
    }
    pub fn name(self) -> &'static str {
        match self {
            AgentClass::Car => "car",
            AgentClass::Truck => "truck",
            AgentClass::Bus => "bus",
            AgentClass::Motorcycle => "motorcycle",
            AgentClass::Bicycle => "bicycle",
            AgentClass::Pedestrian => "pedestrian",
        }
    }
}

/// One timed state of an agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgentState {
    /// Time [s].
    pub t: f64,
    /// Centre position in the world [m].
    pub pos: Vec2,
    /// Heading [rad].
    pub yaw: f64,
    /// Speed along the heading [m/s].
    pub v: f64,
    /// World velocity vector [m/s]; defaults to `v` along the heading.
    pub vel: Vec2,
    /// Longitudinal acceleration [m/s^2].
    pub acc: f64,
}

/// A track: states with strictly increasing time (the readers refuse an empty one; a companion
/// ego's track is empty until it starts, and then is present nowhere).
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    pub states: Vec<AgentState>,
}

impl Track {
    /// The first state's time (infinity for an empty track).
    pub fn start(&self) -> f64 {
        self.states.first().map_or(f64::INFINITY, |s| s.t)
    }
    /// The last state's time (minus infinity for an empty track).
    pub fn end(&self) -> f64 {
        self.states.last().map_or(f64::NEG_INFINITY, |s| s.t)
    }

    /// State at time `t` by linear interpolation (yaw along the shorter arc); `None` outside the
    /// track. A track of a single state is a static obstacle, present at every time.
    pub fn state_at(&self, t: f64) -> Option<AgentState> {
        const EPS: f64 = 1e-9;
        if let [only] = self.states.as_slice() {
            return Some(AgentState { t, ..*only });
        }
        if t < self.start() - EPS || t > self.end() + EPS {
            return None;
        }
        let i = self.states.partition_point(|s| s.t <= t);
        if i == 0 {
            return Some(self.states[0]);
        }
        if i >= self.states.len() {
            return self.states.last().copied();
        }
        let (a, b) = (&self.states[i - 1], &self.states[i]);
        let w = (t - a.t) / (b.t - a.t);
        Some(AgentState {
            t,
            pos: a.pos + (b.pos - a.pos) * w,
            yaw: wrap_angle(a.yaw + wrap_angle(b.yaw - a.yaw) * w),
            v: a.v + (b.v - a.v) * w,
            vel: a.vel + (b.vel - a.vel) * w,
            acc: a.acc + (b.acc - a.acc) * w,
        })
    }
}

/// A traffic participant other than the ego.
#[derive(Debug, Clone, PartialEq)]
pub struct Agent {
    pub id: String,
    pub class: AgentClass,
    /// Footprint length [m].
    pub length: f64,
    /// Footprint width [m].
    pub width: f64,
    pub track: Track,
    /// The box [length, width] at each track state where it changes along the track (an
    /// occupancy set's shapes); empty = `length` x `width` throughout, which then cover them all.
    pub sizes: Vec<[f64; 2]>,
    /// The exact shapes each track state's box covers (an occupancy's convex polygons, world
    /// coordinates), where the file gives them; empty = the boxes are exact.
    pub shapes: Vec<Vec<Vec<Vec2>>>,
}

impl Agent {
    /// The box (length, width) at time `t`: between two states the larger of theirs.
    pub fn size_at(&self, t: f64) -> (f64, f64) {
        if self.sizes.len() != self.track.states.len() || self.sizes.is_empty() {
            return (self.length, self.width);
        }
        let i = self.track.states.partition_point(|s| s.t <= t + 1e-9);
        let (a, b) = (self.sizes[i.saturating_sub(1)], self.sizes[i.min(self.sizes.len() - 1)]);
        let exact = i > 0 && (self.track.states[i - 1].t - t).abs() <= 1e-9;
        if exact {
            (a[0], a[1])
        } else {
            (a[0].max(b[0]), a[1].max(b[1]))
        }
    }

    /// The largest box (length, width) over the times `t0 ..= t1`.
    pub fn size_over(&self, t0: f64, t1: f64) -> (f64, f64) {
        let (a, b) = (self.size_at(t0), self.size_at(t1));
        let within = self.sizes.iter().zip(&self.track.states).filter(|(_, s)| s.t >= t0 && s.t <= t1);
        within.fold((a.0.max(b.0), a.1.max(b.1)), |(l, w), (z, _)| (l.max(z[0]), w.max(z[1])))
    }

    /// The agent as perceived for the times `t0 ..= t1`: one box covering its boxes then, for
    /// the whole track. (An occupancy set is the file's own prediction of where the obstacle may
    /// be; its boxes grow with the time ahead.)
    pub fn sized_over(&self, t0: f64, t1: f64) -> Agent {
        let (length, width) = self.size_over(t0, t1);
        Agent { length, width, sizes: Vec::new(), shapes: Vec::new(), ..self.clone() }
    }

    /// The exact shapes at time `t`, where a track state at that time has them.
    pub fn shapes_at(&self, t: f64) -> Option<&[Vec<Vec2>]> {
        if self.shapes.len() != self.track.states.len() {
            return None;
        }
        let i = self.track.states.partition_point(|s| s.t < t - 1e-9);
        let exact = self.track.states.get(i).is_some_and(|s| (s.t - t).abs() <= 1e-9);
        exact.then(|| self.shapes[i].as_slice()).filter(|s| !s.is_empty())
    }

    /// Footprint corners at a state.
    pub fn footprint(&self, s: &AgentState) -> [Vec2; 4] {
        let (length, width) = self.size_at(s.t);
        box_corners(s.pos, s.yaw, length, width)
    }
}

/// Default footprint (length, width) per class [m], used when an agent gives none.
pub fn default_size(class: AgentClass) -> (f64, f64) {
    match class {
        AgentClass::Car => (4.5, 1.8),
        AgentClass::Truck => (10.0, 2.5),
        AgentClass::Bus => (12.0, 2.6),
        AgentClass::Motorcycle => (2.2, 0.8),
        AgentClass::Bicycle => (1.8, 0.6),
        AgentClass::Pedestrian => (0.6, 0.6),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::v2;

    #[test]
    fn an_occupancy_sets_box_is_its_own_at_each_state_and_covers_them_over_a_window() {
        let at = |t: f64| AgentState { t, pos: v2(10.0 * t, 0.0), yaw: 0.0, v: 10.0, vel: v2(10.0, 0.0), acc: 0.0 };
        let mut a = Agent {
            id: "set".into(),
            class: AgentClass::Car,
            length: 9.0,
            width: 3.0,
            track: Track { states: vec![at(0.0), at(0.1), at(0.2)] },
            sizes: vec![[5.0, 2.0], [7.0, 2.5], [9.0, 3.0]],
            shapes: vec![],
        };
        assert_eq!(a.size_at(0.1), (7.0, 2.5));
        // Between two states the larger; before the first and after the last, theirs.
        assert_eq!(a.size_at(0.05), (7.0, 2.5));
        assert_eq!(a.size_at(-1.0), (5.0, 2.0));
        assert_eq!(a.size_at(3.0), (9.0, 3.0));
        assert_eq!(a.size_over(0.0, 0.1), (7.0, 2.5));
        assert_eq!(a.size_over(0.0, 5.0), (9.0, 3.0));
        let seen = a.sized_over(0.0, 0.1);
        assert_eq!((seen.length, seen.width, seen.size_at(0.2)), (7.0, 2.5, (7.0, 2.5)));
        assert_eq!(a.footprint(&at(0.0))[0], v2(2.5, -1.0));
        // Without sizes the agent's own box throughout.
        a.sizes.clear();
        assert_eq!((a.size_at(0.0), a.size_over(0.0, 1.0)), ((9.0, 3.0), (9.0, 3.0)));
    }
}
