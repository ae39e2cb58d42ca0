//! One planning problem, and per state everything the cost terms and their models read: footprint
//! risk, route projection, corridor, references, steering bound, keep-out pairs.

use std::cell::OnceCell;

use nalgebra::Vector3;

use super::footprint::{Footprint, FootprintRisk};
use super::model::{Bicycle, Input, State, STEER, V, YAW};
use super::obstacles::{cover, Obstacles};
use super::profile::{RoutePoint, RouteProfile};
use crate::config::{CorridorPoints, PlanParams, VehicleParams};
use crate::field::Field;
use crate::geometry::{heading, wrap_angle, Vec2};

/// Collision rows per step in the QP (the most critical ego-agent circle pairs).
pub const COLLISION_ROWS: usize = 2;
/// Pairs farther apart than this [m] get no row.
const COLLISION_REACH: f64 = 6.0;

/// One planning problem: everything the optimiser reads.
pub struct Problem<'a> {
    /// Initial state (rear axle).
    pub x0: State,
    /// The input applied in the previous cycle (for the smoothness term).
    pub u_prev: Input,
    pub model: Bicycle,
    pub footprint: &'a Footprint,
    pub profile: &'a RouteProfile,
    pub desired_speed: f64,
    pub field: &'a Field,
    /// Predicted agent occupancy per step (kept out of with a margin).
    pub obstacles: &'a Obstacles,
    /// Which of the field's agents the risk budget covers (indexed like `field.agents`): those not
    /// more than one and a half ego lengths behind the ego at the planning instant, and not
    /// followers. Risk from traffic behind does not push the ego.
    pub ahead: Vec<bool>,
    /// The followers (scenario indices, sorted): agents behind the ego's rear and beside it by
    /// less than its width at the planning instant, in its lane. A follower predicted at its own
    /// speed drives through an ego in front of it, so its field, and keeping out of where it is
    /// predicted ahead of the ego, reward braking in front of it (and recorded followers then
    /// run into the ego). Their risk enters the cost at `follower_risk_weight`; the ego keeps out
    /// of their predicted occupancy only where it is not ahead of the ego, and their intrusion
    /// does not count in the warm start's and the initial guesses' clearance tests.
    pub followers: Vec<usize>,
    /// Each field agent's weight in the risk cost (indexed like `field.agents`).
    pub cost_weights: Vec<f64>,
    /// The vehicle's limits in this problem (the acceleration bound raised for a timed goal out
    /// of reach, see [`super::speed::accel_bound`]).
    pub vehicle: VehicleParams,
    pub params: &'a PlanParams,
    /// A timed goal's window [s], relative to the planning instant (a goal with a place): the
    /// states inside it get the config's `goal_factor` on their lateral and heading tracking
    /// weights (see [`Problem::emphasis`]).
    pub goal_window: Option<[f64; 2]>,
    /// Whether the road's end binds: the corridor closes at the reference's end and the speed
    /// falls to a stop there. It does where the profile's road ends and no goal lies ahead of
    /// the ego: a run ends at its goal, so a map that ends just past the goal (a recording's
    /// edge) does not make the ego stop short of it.
    pub road_closed: bool,
    /// The field's part of the data at step 0 (see [`Problem::add_field`]): every trajectory
    /// starts at `x0`, so the first of them queries the field there for all.
    pub field_at_start: OnceCell<(FootprintRisk, Vec<(f64, Vec2)>)>,
    /// The attainable risk budget per step (see [`Problem::risk_budget_at`]), computed the first
    /// time a state breaks the configured budget.
    pub attainable_budget: OnceCell<Vec<f64>>,
}

/// A linearised keep-out pair: ego circle against an agent circle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KeepOut {
    /// Offset of the ego circle ahead of the rear axle [m].
    pub offset: f64,
    /// Unit normal from the agent circle to the ego circle.
    pub normal: Vec2,
    pub agent: Vec2,
    /// Required centre distance: radii plus margin.
    pub clearance: f64,
}

/// Per-state data at a trajectory's states.
#[derive(Debug, Clone, PartialEq)]
pub struct StepData {
    pub risk: FootprintRisk,
    /// The whole field's value and world gradient at each footprint sample.
    pub samples: Vec<(f64, Vec2)>,
    pub rp: RoutePoint,
    /// Lateral offset of the footprint centre and its gradient in (x, y, yaw).
    pub e: f64,
    pub e_grad: Vector3<f64>,
    /// Gradient of the centre's station along the route in (x, y, yaw).
    pub s_grad: Vector3<f64>,
    /// The corridor's two rows, left edge then right edge: the worst point's violation (`<= 0`
    /// inside) and its gradient in (x, y, yaw).
    pub corridor: [(f64, Vector3<f64>); 2],
    /// Reference heading (unwrapped to the state's yaw), speed and the speed's slope along the route.
    pub yaw_ref: f64,
    pub v_ref: (f64, f64),
    /// The speed limit at the state (see [`Problem::speed_ceiling`]).
    pub v_max: f64,
    /// Steering bound at the state's speed and its derivative in speed.
    pub steer_bound: (f64, f64),
    /// The most critical keep-out pairs (at most [`COLLISION_ROWS`]) and the worst intrusion.
    pub keep_out: Vec<KeepOut>,
    pub intrusion: f64,
    /// The risk budget the state's agents' risk is held to: the configured `risk_budget`, or,
    /// where the state breaks it, the attainable budget of its step ([`Problem::risk_budget_at`]).
    pub budget: f64,
}

impl Problem<'_> {
    pub fn n(&self) -> usize {
        self.params.steps
    }

    /// The factor on the lateral and heading tracking weights at state `k`: `goal_factor` inside
    /// the goal window, else 1.
    pub fn emphasis(&self, k: usize) -> f64 {
        let tk = k as f64 * self.params.dt;
        match self.goal_window {
            Some([t0, t1]) if tk >= t0 - 1e-9 && tk <= t1 + 1e-9 => self.params.goal_factor,
            _ => 1.0,
        }
    }

    /// The risk budget's agent mask and the followers for an ego at `x0` (see [`Problem::ahead`]
    /// and [`Problem::followers`]), from the field's agents' positions (`position`, by scenario
    /// agent index).
    pub fn ahead_and_followers(
        field: &Field,
        footprint: &Footprint,
        x0: &State,
        position: impl Fn(usize) -> Option<Vec2>,
    ) -> (Vec<bool>, Vec<usize>) {
        let c = footprint.center(x0[0], x0[1], x0[YAW]);
        let (h, n) = (heading(x0[YAW]), crate::geometry::left_normal(heading(x0[YAW])));
        let rel = |a: usize| position(a).map(|p| ((p - c).dot(&h), (p - c).dot(&n)));
        let follows =
            |a: usize| rel(a).is_some_and(|(lon, lat)| lon < -0.5 * footprint.length && lat.abs() < footprint.width);
        let ahead = field
            .agents
            .iter()
            .map(|a| !follows(a.agent) && rel(a.agent).is_none_or(|(lon, _)| lon > -1.5 * footprint.length))
            .collect();
        let mut followers: Vec<usize> = field.agents.iter().map(|a| a.agent).filter(|&a| follows(a)).collect();
        followers.sort_unstable();
        followers.dedup();
        (ahead, followers)
    }

    /// The steering bound at speed `v` and its derivative: the vehicle's, tightened so that the
    /// lateral acceleration `v^2 tan(steer) / L` stays within `max_lat_accel`.
    pub fn steer_bound(&self, v: f64) -> (f64, f64) {
        let a = self.vehicle.max_lat_accel * self.model.wheelbase;
        let v2 = (v * v).max(1e-6);
        let lat = (a / v2).atan();
        if self.vehicle.max_steer <= lat {
            return (self.vehicle.max_steer, 0.0);
        }
        // d/dv atan(a / v^2) = -2 a v / (v^4 + a^2) (zero where v^2 is clamped).
        let d = if v * v > 1e-6 { -2.0 * a * v / (v2 * v2 + a * a) } else { 0.0 };
        (lat, d)
    }

    /// `v` as state `k` sees it when the ego starts faster: no lower than the start speed falling
    /// at the comfortable deceleration (`comfort_decel`), so that a desired speed or a speed
    /// limit below the start speed is approached as a driver brakes, not at the braking limit.
    pub fn comfortable(&self, k: usize, v: f64) -> f64 {
        v.max(self.x0[V] - self.vehicle.comfort_decel * k as f64 * self.params.dt)
    }

    /// The speed limit at state `k`: `max_speed`, approached comfortably from a start above it.
    pub fn speed_ceiling(&self, k: usize) -> f64 {
        self.comfortable(k, self.vehicle.max_speed)
    }

    /// The speed reference of state `k` before the curve caps: the desired speed within the
    /// limit, approached comfortably from a start above it.
    pub fn v_desired(&self, k: usize) -> f64 {
        self.comfortable(k, self.desired_speed.min(self.vehicle.max_speed))
    }

    /// The speed reference of state `k` at station `s`: [`Problem::v_desired`], capped on curves and
    /// by the speed limits (lowered ahead of a lower one), each approached comfortably from a
    /// start above it.
    pub fn v_ref(&self, k: usize, s: f64) -> (f64, f64) {
        // A speed limit or a curve's cap the ego starts above is approached comfortably, as
        // `max_speed` is: the curve's lateral acceleration stays within the vehicle's hard
        // bound (the steering bound), and a start above a cap read from a lane's wiggles no
        // longer brakes at the limit (DEU_MerzenichRather-2_8814400 at 36 m/s).
        let floor = self.comfortable(k, 0.0);
        let floored = |(v, dv): (f64, f64)| if floor > v { (floor, 0.0) } else { (v, dv) };
        let curve = floored(self.profile.speed_cap_slope(s, self.road_closed));
        let limit = floored(self.profile.limit_cap_slope(s));
        let lowest = |a: (f64, f64), b: (f64, f64)| if b.0 < a.0 { b } else { a };
        [curve, limit, (self.v_desired(k), 0.0)].into_iter().fold((f64::INFINITY, 0.0), lowest)
    }

    /// The optimiser's lower bound on the acceleration: `vehicle.min_accel`, or no harder than
    /// `max_planned_decel` where that is set (the safety filter may still brake to the limit).
    pub fn planned_min_accel(&self) -> f64 {
        let d = self.params.max_planned_decel;
        if d > 0.0 {
            self.vehicle.min_accel.max(-d)
        } else {
            self.vehicle.min_accel
        }
    }

    /// Data of state `x` at step `k`.
    pub fn step_data(&self, k: usize, x: &State) -> StepData {
        let mut d = self.step_data_without_field(k, x);
        self.add_field(k, x, &mut d);
        d
    }

    /// Fills the field's part of `d` (the footprint risk and its samples) at state `x`, step `k`.
    pub fn add_field(&self, k: usize, x: &State, d: &mut StepData) {
        if k == 0 && *x == self.x0 {
            (d.risk, d.samples) = self.field_at_start.get_or_init(|| self.field_part(0, x)).clone();
        } else {
            (d.risk, d.samples) = self.field_part(k, x);
        }
        if d.risk.agents.value > self.params.risk_budget {
            d.budget = self.risk_budget_at(k);
        }
    }

    /// The footprint risk and the field's samples at state `x`, step `k`.
    pub(super) fn field_part(&self, k: usize, x: &State) -> (FootprintRisk, Vec<(f64, Vec2)>) {
        let p = self.params;
        let tau = p.time_indexed_field.then_some(k as f64 * p.dt);
        self.footprint.risk_samples(
            self.field,
            x[0],
            x[1],
            x[YAW],
            tau,
            Some(&self.ahead),
            Some(&self.cost_weights),
            p.footprint_aggregation,
            p.smooth_max_sharpness,
        )
    }

    /// The data of state `x` at step `k` but the field's: its risk is zero and it has no
    /// samples until [`Problem::add_field`] (the field's queries are most of a state's cost).
    pub fn step_data_without_field(&self, k: usize, x: &State) -> StepData {
        let c = self.footprint.center(x[0], x[1], x[YAW]);
        let rp = self.profile.project(c);
        // dc/dyaw = offset * (-sin, cos).
        let dc_dyaw = Vec2::new(-x[YAW].sin(), x[YAW].cos()) * self.footprint.center_offset;
        let (e, e_grad, s_grad) = offset_and_station(&rp, c, dc_dyaw);
        let corridor = self.corridor(x, e, e_grad, rp.s, s_grad);
        let yaw_ref = x[YAW] + wrap_angle(rp.heading - x[YAW]);
        let (keep_out, intrusion) = self.keep_out(k, x);
        StepData {
            risk: FootprintRisk::ZERO,
            samples: Vec::new(),
            rp,
            e,
            e_grad,
            s_grad,
            corridor,
            yaw_ref,
            v_ref: self.v_ref(k, rp.s),
            v_max: self.speed_ceiling(k),
            steer_bound: self.steer_bound(x[V]),
            keep_out,
            intrusion,
            budget: self.params.risk_budget,
        }
    }

    /// The corridor rows at state `x` (see [`StepData::corridor`]); `e`, `e_grad`, `s`, `s_grad`
    /// are the footprint centre's lateral offset and station with their gradients.
    fn corridor(
        &self,
        x: &State,
        e: f64,
        e_grad: Vector3<f64>,
        s: f64,
        s_grad: Vector3<f64>,
    ) -> [(f64, Vector3<f64>); 2] {
        let m = self.params.road_margin;
        match self.params.corridor_points {
            CorridorPoints::Centre => {
                let ((left, dl), (right, dr)) = self.profile.extents_slope(s);
                let half = self.footprint.width / 2.0 + m;
                let (mut lo, mut hi) = ((right + half, dr), (left - half, dl));
                // A corridor narrower than the ego: both bounds meet in its middle.
                if lo.0 > hi.0 {
                    let mid = ((lo.0 + hi.0) / 2.0, (lo.1 + hi.1) / 2.0);
                    (lo, hi) = (mid, mid);
                }
                [(e - hi.0, e_grad - s_grad * hi.1), (lo.0 - e, s_grad * lo.1 - e_grad)]
            }
            CorridorPoints::Corners => {
                let (hl, hw, off) =
                    (self.footprint.length / 2.0, self.footprint.width / 2.0, self.footprint.center_offset);
                let (c, sn) = (x[YAW].cos(), x[YAW].sin());
                let mut worst = [(f64::NEG_INFINITY, Vector3::zeros()); 2];
                // A corner lies within half the footprint's diagonal of the centre.
                let reach = hl + hw + 1.0;
                // Where the road ends with the route, the corners also stay the margin short of
                // its end (a longitudinal row, folded into the first row's worst case), tested only
                // near the end: on a route that turns, points far before the end can lie ahead of
                // its tangent's normal plane.
                let reference = &self.profile.reference;
                let near_end = reference.length() - reach;
                let road_end = self.road_closed.then(|| (reference.last(), reference.tangent_at(reference.length())));
                for (lx, ly) in [(off + hl, hw), (off + hl, -hw), (off - hl, hw), (off - hl, -hw)] {
                    let q = Vec2::new(x[0] + c * lx - sn * ly, x[1] + sn * lx + c * ly);
                    let dq_dyaw = Vec2::new(-sn * lx - c * ly, c * lx - sn * ly);
                    let rq = self.profile.project_near(q, s, reach);
                    let (eq, eg, sg) = offset_and_station(&rq, q, dq_dyaw);
                    // e - (left(s) - margin) <= 0 and (right(s) + margin) - e <= 0.
                    let ((left, dl), (right, dr)) = self.profile.extents_slope(rq.s);
                    let rows = [(eq - (left - m), eg - sg * dl), ((right + m) - eq, sg * dr - eg)];
                    for (w, r) in worst.iter_mut().zip(rows) {
                        if r.0 > w.0 {
                            *w = r;
                        }
                    }
                    if let Some((end, t)) = road_end.filter(|_| rq.s >= near_end) {
                        let beyond = t.dot(&(q - end)) + m;
                        if beyond > worst[0].0 {
                            worst[0] = (beyond, Vector3::new(t.x, t.y, t.dot(&dq_dyaw)));
                        }
                    }
                }
                worst
            }
        }
    }

    /// The keep-out pairs of state `x` at step `k`: the [`COLLISION_ROWS`] closest (within reach),
    /// and the largest intrusion of any pair.
    fn keep_out(&self, k: usize, x: &State) -> (Vec<KeepOut>, f64) {
        let Some(circles) = self.obstacles.steps.get(k) else { return (vec![], 0.0) };
        if circles.is_empty() {
            return (vec![], 0.0);
        }
        let (offsets, r_ego) = cover(self.footprint.length, self.footprint.width);
        let h = heading(x[YAW]);
        let mut pairs: Vec<(f64, KeepOut)> = Vec::new();
        let mut intrusion: f64 = 0.0;
        for o in &offsets {
            let offset = self.footprint.center_offset + o;
            let c = Vec2::new(x[0], x[1]) + h * offset;
            for a in circles {
                let d = c - a.c;
                let dist = d.norm();
                let clearance = r_ego + a.r + self.params.collision_margin;
                // A follower's circle ahead of the ego's (within 60 degrees of straight ahead)
                // is no constraint (see `followers`), and a follower's intrusion does not count.
                let follower = self.followers.binary_search(&a.agent).is_ok();
                if follower && d.dot(&h) < -0.5 * dist {
                    continue;
                }
                if !follower {
                    intrusion = intrusion.max(clearance - dist);
                }
                if dist - clearance < COLLISION_REACH {
                    let normal = if dist > 1e-6 { d / dist } else { -h };
                    pairs.push((dist - clearance, KeepOut { offset, normal, agent: a.c, clearance }));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        (pairs.into_iter().take(COLLISION_ROWS).map(|p| p.1).collect(), intrusion.max(0.0))
    }

    /// Notes on soft limits already broken at the start.
    pub fn start_notes(&self) -> Vec<String> {
        let (x0, veh) = (&self.x0, &self.vehicle);
        let mut notes = Vec::new();
        if x0[V] > veh.max_speed {
            notes.push(format!(
                "start speed {:.2} m/s is above max_speed {:.2}: the limit is approached at comfort_decel",
                x0[V], veh.max_speed
            ));
        }
        if x0[STEER].abs() > veh.max_steer {
            notes.push(format!(
                "start steering {:.3} rad is beyond max_steer {:.3}: the limit is soft until it is met",
                x0[STEER], veh.max_steer
            ));
        }
        notes
    }
}

/// A point `q`'s lateral offset from the route at its projection `rp`, with the gradients in
/// (x, y, yaw) of that offset and of its station; `dq_dyaw` is how `q` moves with the yaw. At a
/// vertex (not `interior`) the station does not move.
fn offset_and_station(rp: &RoutePoint, q: Vec2, dq_dyaw: Vec2) -> (f64, Vector3<f64>, Vector3<f64>) {
    let e = rp.normal.dot(&(q - rp.point));
    let e_grad = Vector3::new(rp.normal.x, rp.normal.y, rp.normal.dot(&dq_dyaw));
    let s_grad =
        if rp.interior { Vector3::new(rp.tangent.x, rp.tangent.y, rp.tangent.dot(&dq_dyaw)) } else { Vector3::zeros() };
    (e, e_grad, s_grad)
}
