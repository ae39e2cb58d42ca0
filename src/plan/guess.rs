//! Initial guesses for the SCP: a route follower (pure pursuit on the reference with a speed
//! controller), and, when following at the desired speed breaks the risk budget or touches an
//! agent, stopping short of the first step that does (the yielding alternative). A local method
//! cannot switch between passing and yielding itself, so it starts from the cheaper.

use super::model::{Input, V, YAW};
use super::problem::Problem;
use super::trajectory::Trajectory;
use crate::geometry::{left_normal, wrap_angle, Vec2};

/// Speed behaviour of the route follower.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpeedTarget {
    /// Track the desired speed (capped on curves).
    Desired,
    /// Track this fraction of the desired speed.
    Fraction(f64),
    /// Brake to a stop at the fallback deceleration.
    Brake,
    /// Brake to a stop at this deceleration [m/s^2] (no harder than the optimiser may).
    BrakeAt(f64),
    /// Brake to a stop at the vehicle's limit `vehicle.min_accel` (an emergency: beyond the
    /// planned cap, which binds the optimiser only).
    BrakeHard,
    /// Come to a stop within this distance [m].
    StopWithin(f64),
}

impl Problem<'_> {
    /// Inputs of the route follower: pure pursuit on the reference and a proportional speed
    /// controller toward the target.
    pub fn follow_route(&self, target: SpeedTarget) -> Vec<Input> {
        self.follow_offset_route(target, 0.0)
    }

    /// The route follower on the reference shifted `offset` metres to the left (negative: to
    /// the right), which pure pursuit joins over its look-ahead.
    pub fn follow_offset_route(&self, target: SpeedTarget, offset: f64) -> Vec<Input> {
        self.pursue(target, offset, FOLLOW_LOOK_AHEAD)
    }

    /// An evasive manoeuvre: braking hard onto the reference shifted `offset` metres to the left,
    /// joined over a look-ahead of [`SWERVE_LOOK_AHEAD`] seconds.
    pub fn swerve(&self, offset: f64) -> Vec<Input> {
        self.pursue(SpeedTarget::BrakeHard, offset, SWERVE_LOOK_AHEAD)
    }

    /// Pure pursuit of the reference shifted `offset` to the left, looking `look_ahead` seconds
    /// of travel ahead (at least 4 m), with the speed controller of `target`.
    fn pursue(&self, target: SpeedTarget, offset: f64, look_ahead: f64) -> Vec<Input> {
        let (p, v) = (self.params, &self.vehicle);
        let min_accel = self.planned_min_accel();
        let mut x = self.x0;
        let mut travelled = 0.0;
        let mut us = Vec::with_capacity(self.n());
        for k in 0..self.n() {
            let c = self.footprint.center(x[0], x[1], x[YAW]);
            let rp = self.profile.project(c);
            let v_ref = self.v_ref(k, rp.s).0;
            let look = (2.0 + look_ahead * x[V]).max(4.0);
            let reference = &self.profile.reference;
            let goal = reference.point_at(rp.s + look) + left_normal(reference.tangent_at(rp.s + look)) * offset;
            let rel = goal - Vec2::new(x[0], x[1]);
            let alpha = wrap_angle(rel.y.atan2(rel.x) - x[YAW]);
            let steer_goal = (2.0 * self.model.wheelbase * alpha.sin() / rel.norm().max(1e-3))
                .atan()
                .clamp(-v.max_steer, v.max_steer);
            let w = ((steer_goal - x[4]) / p.dt).clamp(-v.max_steer_rate, v.max_steer_rate);
            // Braking to a stop at `decel`.
            let brake = |decel: f64| (-x[V] / p.dt).clamp(-decel, 0.0);
            let a = match target {
                SpeedTarget::Desired => (v_ref - x[V]).clamp(min_accel, v.max_accel),
                SpeedTarget::Fraction(f) => (f * v_ref - x[V]).clamp(min_accel, v.max_accel),
                SpeedTarget::Brake => brake(p.fallback_decel),
                SpeedTarget::BrakeAt(decel) => brake(decel.min(-min_accel)),
                SpeedTarget::BrakeHard => (-x[V] / p.dt).max(v.min_accel),
                SpeedTarget::StopWithin(dist) => {
                    // v(s) = sqrt(2 b (dist - s)) reaches zero at `dist` with deceleration b.
                    let left = (dist - travelled).max(0.0);
                    let b = (x[V] * x[V] / (2.0 * (dist - travelled).max(0.5))).clamp(0.5, -min_accel);
                    let v_goal = (2.0 * b * left).sqrt().min(v_ref);
                    ((v_goal - x[V]) / p.dt).clamp(min_accel, v.max_accel)
                }
            };
            let u = Input::new(a, w);
            let next = self.model.step(&x, &u, p.dt);
            travelled += (next.fixed_rows::<2>(0) - x.fixed_rows::<2>(0)).norm();
            x = next;
            us.push(u);
        }
        us
    }

    /// The first state of `t` that breaks the risk budget or touches an agent.
    pub fn first_conflict(&self, t: &Trajectory) -> Option<usize> {
        t.steps.iter().position(|d| d.risk.agents.value > d.budget || d.intrusion > 0.0)
    }

    /// The risk budget of step `k`: the configured `risk_budget`, or, where that is higher, the
    /// smaller agents' footprint risk at step `k` of two plain ways on along the route from the
    /// planning instant: braking comfortably (at `risk_budget_decel`) and following at the
    /// desired speed. A budget that neither keeps is not bought with braking at the cap: its
    /// penalty prices only the risk beyond what the better of them leaves (DEU_A9-1_1 braked at
    /// the optimiser's cap for 1.4 s with a faster car beside it, at 2.4 times the budget before
    /// any input could act). 0 there (the default) keeps the budget fixed (see
    /// [`crate::config::PlanParams::risk_budget_decel`]), and so does an ego slower than
    /// [`BUDGET_MOVING_SPEED`]: braking it is standing, and an excess it has while it stands is
    /// no braking's doing (it would excuse waiting in an agent's field; NGSIM's USA_Peach-4_8
    /// waited beside car 520 and missed its goal).
    pub fn risk_budget_at(&self, k: usize) -> f64 {
        let budgets = self.attainable_budget.get_or_init(|| {
            let b = self.params.risk_budget;
            let decel = self.params.risk_budget_decel;
            if decel <= 0.0 || self.x0[V] < BUDGET_MOVING_SPEED {
                return vec![b; self.n() + 1];
            }
            let mut least = vec![f64::INFINITY; self.n() + 1];
            for way in [SpeedTarget::BrakeAt(decel), SpeedTarget::Desired] {
                let xs = self.model.rollout(&self.x0, &self.follow_route(way), self.params.dt);
                for (k, x) in xs.iter().enumerate() {
                    least[k] = least[k].min(self.field_part(k, x).0.agents.value);
                }
            }
            least.into_iter().map(|l| l.max(b)).collect()
        });
        budgets.get(k).copied().unwrap_or(self.params.risk_budget)
    }

    /// The route follower at the desired speed and at slower speeds ([`SLOWER`]), and, if following
    /// at the desired speed breaks the risk budget or touches an agent, the stop short of the
    /// first step that does and the followers shifted sideways ([`LATERAL_OFFSETS`]), in that
    /// order (the stop first). The follower at the desired speed is always there; each other
    /// guess only if it costs no more than `bound` and the guesses before it (the others
    /// cannot be the cheapest, and their rollouts stop early: [`Problem::evaluate_within`]).
    /// With `every`, each guess is kept whatever its cost (for several starts).
    pub fn initial_guesses(&self, bound: f64, every: bool) -> Vec<Trajectory> {
        let go = self.evaluate(self.follow_route(SpeedTarget::Desired));
        let first_over = self.first_conflict(&go);
        let mut cheapest = bound.min(go.cost.total);
        let mut consider = |us: Vec<Input>, out: &mut Vec<Trajectory>| {
            let t = if every { Some(self.evaluate(us)) } else { self.evaluate_within(us, cheapest) };
            if let Some(t) = t {
                cheapest = cheapest.min(t.cost.total);
                out.push(t);
            }
        };
        let mut out = vec![];
        if let Some(k) = first_over {
            let dist: f64 =
                go.xs.windows(2).take(k).map(|w| (w[1].fixed_rows::<2>(0) - w[0].fixed_rows::<2>(0)).norm()).sum();
            consider(self.follow_route(SpeedTarget::StopWithin((dist - 1.0).max(0.0))), &mut out);
        }
        out.push(go);
        for f in SLOWER {
            consider(self.follow_route(SpeedTarget::Fraction(f)), &mut out);
        }
        if first_over.is_some() {
            for d in LATERAL_OFFSETS {
                consider(self.follow_offset_route(SpeedTarget::Desired, d), &mut out);
            }
        }
        out
    }
}

/// An ego at the planning instant slower than this [m/s] keeps the fixed risk budget (see
/// [`Problem::risk_budget_at`]).
const BUDGET_MOVING_SPEED: f64 = 0.5;

/// Lateral offsets [m] of the shifted route followers (half a lane and a lane of 3.5 m, to each
/// side): a local method does not leave the basin of passing through an agent's field in the
/// ego's lane for the one of swerving around it by itself. The safety filter's evasive swerves
/// ([`Problem::swerve`]) aim at the same offsets.
pub const LATERAL_OFFSETS: [f64; 4] = [1.75, -1.75, 3.5, -3.5];

/// The route followers' look-ahead [s of travel, beyond 2 m].
const FOLLOW_LOOK_AHEAD: f64 = 0.8;
/// The evasive manoeuvre's look-ahead [s of travel, beyond 2 m]: half the route follower's, so
/// that the offset is reached within about the stopping distance.
const SWERVE_LOOK_AHEAD: f64 = 0.4;

/// Fractions of the desired speed the slower initial guesses follow: a local method does not
/// find the slower basin of a cost whose risk lies ahead (an intersection, a queue) by itself.
pub const SLOWER: [f64; 2] = [0.6, 0.3];
