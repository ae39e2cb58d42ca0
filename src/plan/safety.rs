//! The checked safety filter. The SCP keeps out of the predicted agents with soft, linearised
//! rows on covering circles, so a plan can run into an agent where the linearisation is poor or
//! the other terms outweigh the penalty (a standing car the ego creeps into, a lane change into
//! a car passing beside it). Before a plan is applied, its first `safety_horizon` seconds are
//! tested exactly: the ego's footprint box at each plan step against the box of every likely
//! predicted mode of each agent (grown by `safety_margin`), with parry2d. Followers are left out:
//! predicted at their own speed they drive through an ego that brakes, and braking is what the
//! alternatives do. A plan that touches an agent is replaced by the checked alternative that
//! touches latest (the grown boxes first; among equals, the boxes themselves, since an ego
//! already inside the margin touches a grown box at the first step whatever it does), the
//! gentlest first among equals (one that touches nothing within the horizon ends the search):
//! the previous plan shifted, braking gently along the plan's own path, braking along the route,
//! braking hard along the plan's path, swerving while braking (onto the route shifted half a
//! lane and a lane to either side, only where the footprint stays as far inside the drivable
//! corridor as braking hard keeps it: an obstacle too near to stop for), speeding up along the
//! plan's path (to clear crossing traffic rather than stop in its path; also only where it stays
//! as far inside the corridor: along a plan that drifts off the road, speeding up carried the
//! ego off it, as at the end of C-DEU_MONAWest-2_1's map). If none touches later than the plan,
//! the plan stays, and says so.

use super::guess::{SpeedTarget, LATERAL_OFFSETS};
use super::layout::SlackKind;
use super::model::{to_state, Input, State, V, YAW};
use super::problem::Problem;
use super::scp::{Plan, PlanStatus};
use super::terms::slacks;
use crate::contact::{overlaps, Box2};

/// A swerve may leave the corridor by this much more than braking hard along the plan's path
/// does [m] (the corridor's extents are sampled along the route).
const CORRIDOR_TOLERANCE: f64 = 0.05;

/// Where a trajectory first touches a predicted agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Contact {
    /// The plan step (1 ..= N).
    pub step: usize,
    /// The agent (scenario index).
    pub agent: usize,
}

impl Problem<'_> {
    /// The first step after the start, within `safety_horizon`, at which the footprint of
    /// `xs[k]` overlaps the grown box of a predicted agent that is not a follower.
    pub fn first_contact(&self, xs: &[State]) -> Option<Contact> {
        self.first_contact_within(xs, self.params.safety_margin)
    }

    /// As `first_contact`, with the agents' boxes grown by `margin` on every side.
    fn first_contact_within(&self, xs: &[State], margin: f64) -> Option<Contact> {
        let fp = self.footprint;
        let last = self.safety_last_step();
        let grow = 2.0 * margin;
        let ego_reach = 0.5 * fp.length.hypot(fp.width);
        for (k, x) in xs.iter().enumerate().take(last + 1).skip(1) {
            let Some(boxes) = self.obstacles.boxes.get(k) else { break };
            let ego = Box2 { c: fp.center(x[0], x[1], x[YAW]), yaw: x[YAW], length: fp.length, width: fp.width };
            for (agent, b) in boxes {
                let b = Box2 { length: b.length + grow, width: b.width + grow, ..*b };
                if (b.c - ego.c).norm() > ego_reach + 0.5 * b.length.hypot(b.width) {
                    continue;
                }
                if self.followers.binary_search(agent).is_err() && overlaps(&ego, &b) {
                    return Some(Contact { step: k, agent: *agent });
                }
            }
        }
        None
    }

    /// The last plan step the safety horizon covers.
    fn safety_last_step(&self) -> usize {
        ((self.params.safety_horizon / self.params.dt) + 1e-9).floor() as usize
    }

    /// How far the rollout of `us` leaves the drivable corridor at worst within the safety
    /// horizon [m]: the corridor rows' violation (the footprint's `corridor_points` inside the
    /// extents less `road_margin`), as the SCP's slack measures it.
    fn corridor_excess(&self, us: &[Input]) -> f64 {
        let xs = self.model.rollout(&self.x0, us, self.params.dt);
        let xs = &xs[..xs.len().min(self.safety_last_step() + 1)];
        let steps: Vec<_> = xs.iter().enumerate().map(|(k, x)| self.step_data(k, x)).collect();
        slacks(self, xs, &steps).iter().map(|s| s[SlackKind::Corridor.index()]).fold(0.0, f64::max)
    }

    /// The plan's steering rates with a constant acceleration `accel` (negative: braking), between
    /// a standstill and the top speed.
    fn along_path(&self, inputs: &[Input], accel: f64) -> Vec<Input> {
        let dt = self.params.dt;
        let top = self.vehicle.max_speed;
        let mut x = self.x0;
        inputs
            .iter()
            .map(|u| {
                let u = Input::new(accel.min(((top - x[V]) / dt).max(0.0)).max(-x[V] / dt), u[1]);
                x = self.model.step(&x, &u, dt);
                u
            })
            .collect()
    }
}

/// `plan` if it touches no predicted agent within the safety horizon; otherwise the checked
/// alternative that touches latest (see the module), `warm` being the previous plan shifted.
pub fn checked(problem: &Problem<'_>, mut plan: Plan, warm: Option<&[Input]>) -> Plan {
    let p = problem.params;
    if p.safety_horizon <= 0.0 {
        return plan;
    }
    let xs: Vec<State> = plan.states.iter().map(to_state).collect();
    let Some(hit) = problem.first_contact(&xs) else { return plan };
    let inputs = plan.model_inputs();
    let v = &problem.vehicle;
    // (name, inputs, whether it must stay inside the corridor as braking hard does)
    let mut candidates: Vec<(String, Vec<Input>, bool)> = Vec::new();
    if let Some(w) = warm.filter(|w| w.len() == problem.n()) {
        candidates.push(("the previous plan".into(), w.to_vec(), false));
    }
    let hard = problem.along_path(&inputs, v.min_accel);
    // How far a swerve may leave the corridor: as far as braking hard does (found once, when
    // the first swerve is tried).
    let within = std::cell::OnceCell::new();
    let allowed = || *within.get_or_init(|| problem.corridor_excess(&hard) + CORRIDOR_TOLERANCE);
    candidates.push((
        "braking gently along the plan's path".into(),
        problem.along_path(&inputs, -v.comfort_decel),
        false,
    ));
    candidates.push(("braking along the route".into(), problem.follow_route(SpeedTarget::Brake), false));
    candidates.push(("braking hard along the plan's path".into(), hard.clone(), false));
    for d in LATERAL_OFFSETS {
        let side = if d > 0.0 { "left" } else { "right" };
        let name = format!("swerving {:.2} m to the {side} while braking", d.abs());
        candidates.push((name, problem.swerve(d), true));
    }
    candidates.push(("speeding up along the plan's path".into(), problem.along_path(&inputs, v.max_accel), true));
    // Latest touch of the grown boxes first; among equals (an ego already inside the margin
    // touches at the first step whatever it does), the latest touch of the boxes themselves.
    let rank = |xs: &[State], grown: Option<Contact>| {
        let step = |c: Option<Contact>| c.map_or(usize::MAX, |c| c.step);
        (step(grown), grown.map_or(usize::MAX, |_| step(problem.first_contact_within(xs, 0.0))))
    };
    let planned = rank(&xs, Some(hit));
    let mut best: Option<((usize, usize), String, Vec<Input>)> = None;
    for (name, us, in_corridor) in candidates {
        let xs = problem.model.rollout(&problem.x0, &us, p.dt);
        let r = rank(&xs, problem.first_contact(&xs));
        // The corridor (the field's data along the rollout) is checked only for a candidate that
        // would be taken.
        if best.as_ref().is_some_and(|b| r <= b.0) || (in_corridor && problem.corridor_excess(&us) > allowed()) {
            continue;
        }
        best = Some((r, name, us));
        if r.0 == usize::MAX {
            break;
        }
    }
    let when = hit.step as f64 * p.dt;
    let id = problem.field.agents.iter().find(|a| a.agent == hit.agent).map_or(hit.agent.to_string(), |a| a.id.clone());
    match best {
        Some((r, name, us)) if r > planned => {
            let t = problem.evaluate(us);
            let mut notes = std::mem::take(&mut plan.notes);
            notes.push(format!("safety filter: the plan touched agent {id} at {when:.1} s; replaced by {name}"));
            let stats = (plan.iterations, plan.qp_solves, plan.qp_failures);
            let mut out = Plan::of(&t, PlanStatus::SafetyFilter, stats, notes);
            (out.ipm_iterations, out.solve_ms, out.qp_ms) = (plan.ipm_iterations, plan.solve_ms, plan.qp_ms);
            out
        }
        _ => {
            plan.notes.push(format!("safety filter: the plan touches agent {id} at {when:.1} s; no alternative later"));
            plan
        }
    }
}
