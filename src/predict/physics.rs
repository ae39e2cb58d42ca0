//! Physics predictors: constant velocity (CV), constant turn rate and velocity (CTRV) and
//! constant acceleration (CA), from causal estimates of the agent's motion.

use super::{Context, Kinematics, Mode, ModePoint, Predictor};
use crate::geometry::{heading, v2};
use crate::scene::Agent;

/// One physics model.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Model {
    Cv,
    Ctrv,
    Ca,
}

/// A set of physics models, one mode each with equal probability.
pub struct Physics {
    pub models: Vec<Model>,
}

impl Physics {
    pub fn single(m: Model) -> Self {
        Self { models: vec![m] }
    }
    pub fn all() -> Self {
        Self { models: vec![Model::Cv, Model::Ctrv, Model::Ca] }
    }
}

/// The mode of one model from kinematics `k`, `steps` steps of `dt`.
pub fn rollout(model: Model, k: &Kinematics, steps: usize, dt: f64) -> Vec<ModePoint> {
    let s = &k.state;
    (0..=steps)
        .map(|i| {
            let t = i as f64 * dt;
            match model {
                Model::Cv => ModePoint { t, pos: s.pos + s.vel * t, v: s.vel.norm() },
                Model::Ca => {
                    let (d, v) = super::travel(s.v, k.acc, f64::INFINITY, t);
                    ModePoint { t, pos: s.pos + heading(s.yaw) * d, v }
                }
                Model::Ctrv => {
                    let w = k.yaw_rate;
                    let pos = if w.abs() < 1e-4 {
                        s.pos + heading(s.yaw) * (s.v * t)
                    } else {
                        let r = s.v / w;
                        s.pos + v2(r * ((s.yaw + w * t).sin() - s.yaw.sin()), r * (s.yaw.cos() - (s.yaw + w * t).cos()))
                    };
                    ModePoint { t, pos, v: s.v }
                }
            }
        })
        .collect()
}

impl Predictor for Physics {
    fn name(&self) -> &'static str {
        match self.models.as_slice() {
            [Model::Cv] => "cv",
            [Model::Ctrv] => "ctrv",
            [Model::Ca] => "ca",
            _ => "physics",
        }
    }

    fn predict(&self, ctx: &Context<'_>, agent: &Agent) -> Vec<Mode> {
        let Some(k) = Kinematics::estimate(agent, ctx.t0, ctx.params.history) else {
            return vec![];
        };
        let p = 1.0 / self.models.len() as f64;
        self.models
            .iter()
            .map(|&m| Mode { probability: p, points: rollout(m, &k, ctx.steps(), ctx.params.dt) })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::AgentState;
    use approx::assert_relative_eq;

    fn kin(v: f64, acc: f64, yaw_rate: f64) -> Kinematics {
        let state = AgentState { t: 0.0, pos: v2(1.0, 2.0), yaw: 0.0, v, vel: v2(v, 0.0), acc };
        Kinematics { state, acc, yaw_rate }
    }

    #[test]
    fn cv_moves_straight() {
        let pts = rollout(Model::Cv, &kin(10.0, 0.0, 0.0), 10, 0.1);
        assert_relative_eq!(pts[10].pos, v2(11.0, 2.0), epsilon = 1e-12);
    }

    #[test]
    fn ctrv_follows_a_circle() {
        // Quarter circle of radius 10 m: v = 10, w = 1 rad/s for pi/2 s.
        let n = 100;
        let dt = std::f64::consts::FRAC_PI_2 / n as f64;
        let pts = rollout(Model::Ctrv, &kin(10.0, 0.0, 1.0), n, dt);
        assert_relative_eq!(pts[n].pos, v2(11.0, 12.0), epsilon = 1e-9);
    }

    #[test]
    fn ca_stops() {
        let pts = rollout(Model::Ca, &kin(4.0, -2.0, 0.0), 30, 0.1);
        assert_relative_eq!(pts[30].pos.x, 1.0 + 4.0, epsilon = 1e-12);
        assert_relative_eq!(pts[30].v, 0.0);
    }
}
