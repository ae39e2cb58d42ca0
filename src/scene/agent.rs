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
}

impl Agent {
    /// Footprint corners at a state.
    pub fn footprint(&self, s: &AgentState) -> [Vec2; 4] {
        box_corners(s.pos, s.yaw, self.length, self.width)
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
