//! The lane-graph predictor: candidate lane sequences from the map (successors, and lane changes
//! into same-direction neighbours) times three speed profiles (keep, brake, accelerate).
//! Path probabilities come from heading alignment, lateral offset and lateral velocity; off the
//! map it falls back to the physics models.

use super::physics::{self, Physics};
use super::{top_k, travel, Context, Kinematics, Mode, ModePoint, Predictor};
use crate::geometry::{left_normal, wrap_angle, Polyline, Vec2};
use crate::scene::{Agent, Map};

pub struct LaneGraph;

/// A candidate path: a centerline, where the agent starts on it, its initial lateral offset and
/// lateral velocity (left positive), the time to close that offset (see [`sample`]), and an
/// unnormalised weight.
struct PathHypothesis {
    line: Polyline,
    s0: f64,
    d0: f64,
    v_lat: f64,
    blend: f64,
    weight: f64,
}

/// Most lane sequences kept per starting lane.
const MAX_SEQUENCES: usize = 6;

/// Lane sequences from `lane` (starting at station `s0`) covering `need` metres, by depth-first
/// search over successors; forks split the weight evenly.
fn sequences(map: &Map, lane: usize, s0: f64, need: f64) -> Vec<(Vec<usize>, f64)> {
    let mut out = Vec::new();
    let mut stack = vec![(vec![lane], map.lanes[lane].centerline.length() - s0, 1.0)];
    while let Some((seq, covered, w)) = stack.pop() {
        let last = &map.lanes[*seq.last().expect("a sequence starts with its first lane")];
        let next: Vec<usize> = last.successors.iter().copied().filter(|j| !seq.contains(j)).collect();
        if covered >= need || next.is_empty() || out.len() + stack.len() >= MAX_SEQUENCES * 4 {
            out.push((seq, w));
            continue;
        }
        let split = w / next.len() as f64;
        for &j in next.iter().rev() {
            let mut s = seq.clone();
            s.push(j);
            stack.push((s, covered + map.lanes[j].centerline.length(), split));
        }
    }
    out.sort_by(|a, b| b.1.total_cmp(&a.1));
    out.truncate(MAX_SEQUENCES);
    out
}

fn concat(map: &Map, seq: &[usize]) -> Option<Polyline> {
    Polyline::new(seq.iter().flat_map(|&i| map.lanes[i].centerline.points().iter().copied()))
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

impl LaneGraph {
    fn hypotheses(&self, ctx: &Context<'_>, k: &Kinematics) -> Vec<PathHypothesis> {
        let p = ctx.params;
        let s = &k.state;
        let need = travel(s.v, p.accelerate, s.v + p.accelerate * p.horizon / 2.0, p.horizon).0 + 5.0;
        let mut out = Vec::new();
        for (i, lane) in ctx.map.lanes.iter().enumerate() {
            let pr = lane.centerline.project(s.pos);
            let len = lane.centerline.length();
            let dyaw = wrap_angle(lane.centerline.heading_at(pr.s) - s.yaw);
            let within_span =
                pr.s > 1e-6 || (s.pos - lane.centerline.first()).dot(&lane.centerline.tangent_at(0.0)) >= 0.0;
            if pr.d.abs() > lane.width / 2.0 + p.lateral_margin
                || dyaw.abs() > p.max_heading_error
                || pr.s >= len - 1e-6
                || !within_span
            {
                continue;
            }
            let fit = (-0.5 * (pr.d / p.lateral_scale).powi(2) - 0.5 * (dyaw / p.heading_scale).powi(2)).exp();
            let normal = left_normal(lane.centerline.tangent_at(pr.s));
            let v_lat = s.vel.dot(&normal);
            // Keep the lane.
            for (seq, w) in sequences(ctx.map, i, pr.s, need) {
                if let Some(line) = concat(ctx.map, &seq) {
                    out.push(PathHypothesis { line, s0: pr.s, d0: pr.d, v_lat, blend: p.merge_time, weight: fit * w });
                }
            }
            // Change into a same-direction neighbour; lateral speed toward it raises the odds.
            for (nb, sign) in [(lane.left, 1.0), (lane.right, -1.0)] {
                let Some(nb) = nb.filter(|n| n.same_direction) else {
                    continue;
                };
                let target = &ctx.map.lanes[nb.lane];
                let tp = target.centerline.project(s.pos);
                if tp.s >= target.centerline.length() - 1e-6 {
                    continue;
                }
                let odds = p.lane_change_prior * 2f64.powf(sign * v_lat / p.lateral_speed_scale);
                let v_lat_target = s.vel.dot(&left_normal(target.centerline.tangent_at(tp.s)));
                for (seq, w) in sequences(ctx.map, nb.lane, tp.s, need) {
                    if let Some(line) = concat(ctx.map, &seq) {
                        out.push(PathHypothesis {
                            line,
                            s0: tp.s,
                            d0: tp.d,
                            v_lat: v_lat_target,
                            blend: p.lane_change_time,
                            weight: fit * odds * w,
                        });
                    }
                }
            }
        }
        out
    }
}

/// An agent closes its lateral offset no faster than over the distance it would cover at this
/// speed [m/s] in the blend time: a vehicle moves sideways only as it moves on, so a standing
/// one does not slide onto its lane's centre, and one that brakes to a stop stops sliding.
const BLEND_SPEED: f64 = 1.0;

/// Samples a path hypothesis under a speed profile. The lateral offset closes over the blend
/// time, but no faster than over the distance [`BLEND_SPEED`] covers in it (not at all while
/// the agent stands), on a cubic that starts at the agent's own lateral velocity: an agent
/// already moving sideways goes on moving sideways (a car halfway through a cut-in at 3 m/s does
/// not pause before it). An agent closing its offset faster than the blend time allows arrives
/// sooner: the blend is shortened to `3 |d0| / |v_lat|`, the longest over which that cubic does
/// not overshoot.
fn sample(h: &PathHypothesis, v0: f64, acc: f64, v_max: f64, steps: usize, dt: f64) -> Vec<ModePoint> {
    let closing = h.d0 * h.v_lat < 0.0;
    let blend = if closing { h.blend.min(3.0 * h.d0.abs() / h.v_lat.abs()) } else { h.blend };
    let mut segment = 0;
    (0..=steps)
        .map(|i| {
            let t = i as f64 * dt;
            let (ds, v) = travel(v0, acc, v_max, t);
            let s = h.s0 + ds;
            let x = (t / blend).min(ds / (BLEND_SPEED * blend)).clamp(0.0, 1.0);
            // Hermite basis: d(0) = d0, d'(0) = v_lat (over time, while `x` runs at 1 / blend),
            // d(blend) = d'(blend) = 0.
            let d = h.d0 * (1.0 - smoothstep(x)) + blend * h.v_lat * x * (1.0 - x) * (1.0 - x);
            let (on, tangent) = h.line.point_and_tangent_at(s, &mut segment);
            let pos: Vec2 = on + left_normal(tangent) * d;
            ModePoint { t, pos, v }
        })
        .collect()
}

impl Predictor for LaneGraph {
    fn name(&self) -> &'static str {
        "lane_graph"
    }

    fn predict(&self, ctx: &Context<'_>, agent: &Agent) -> Vec<Mode> {
        let Some(k) = Kinematics::estimate(agent, ctx.t0, ctx.params.history) else {
            return vec![];
        };
        let hyps = self.hypotheses(ctx, &k);
        if hyps.is_empty() {
            return Physics::all().predict(ctx, agent);
        }
        let p = ctx.params;
        let v0 = k.state.v;
        let profiles = [(0.0, v0), (-p.brake, v0), (p.accelerate, v0 + p.accelerate * p.horizon / 2.0)];
        let total_w: f64 = p.profile_probabilities.iter().sum();
        let mut modes = Vec::with_capacity(hyps.len() * 3);
        for h in &hyps {
            for (&(acc, v_max), &pw) in profiles.iter().zip(&p.profile_probabilities) {
                if pw <= 0.0 || (v0 < 0.1 && acc < 0.0) {
                    continue; // braking from standstill is the same path as keeping
                }
                modes.push(Mode {
                    probability: h.weight * pw / total_w,
                    points: sample(h, v0, acc, v_max, ctx.steps(), p.dt),
                });
            }
        }
        if modes.iter().all(|m| m.probability <= 0.0) {
            return vec![Mode {
                probability: 1.0,
                points: physics::rollout(physics::Model::Cv, &k, ctx.steps(), p.dt),
            }];
        }
        top_k(modes, p.modes)
    }
}
