//! MC-Risk's actor score on RiskBench states: the largest value of the actor's own field over the
//! ego footprint grown by `risk.score_margin` on every side.
//!
//! The ego sits at the origin of the ego frame, so the actor's field is built from its motion
//! relative to the ego (the ego's own motion is in the relative track). The relative-motion model
//! (`risk.relative_motion`) gives one mode (constant relative velocity) or three equally likely
//! modes from the physics predictors, rolled out on the relative track: constant velocity, a
//! relative velocity turning at the track's turn rate (CTRV) and one changing at the track's
//! acceleration along it (CA). Each mode's MAF is the paper's: Gaussian cross-section of width
//! `sigma(s)`, height `q (s - s_pt)^2`, times the path-aggregated virtual mass of the actor's class
//! (a car when unknown) at the relative speed, and the mode probability; the modes' fields add up.
//! With `risk.conflict_time` T > 0 each footprint sample's contribution is weighted by
//! exp(-t / T), t the time the mode reaches the sample's foot point (time-to-conflict weighting).
//! With `risk.mc_value = depth` the score is the field's shape instead of its value: per mode
//! p_m exp(-z^2 / 2) (1 - s / s_pt)^2 exp(-t / T), z the sample's distance from the path in
//! sigmas (0 beyond the cutoff), s its foot's arc length, t the time the mode gets there; with the
//! start disc, at least p_m exp(-z0^2 / 2), z0 the distance from the actor's current position in
//! start widths. It lies in [0, 1] (1: the ego on the predicted path at its start) and leaves out
//! the virtual mass and the path length, which grow with the relative speed.
//! With `risk.mc_value = gap` the same cross-section and time weight are read at the actor's box
//! instead of its centre: along each mode, the gap between the actor's box (a car along its
//! relative velocity when unknown) and the ego's box grown by the margin, in the MAF's width
//! `b s + k_v |v| + c` (clamped) at that point; the largest over the mode's points, exactly (no
//! footprint samples); with `risk.contact_time` T_c > 0, times exp(-t_c / T_c), t_c the first time
//! the mode's box touches the ego's (the horizon when it never does).
//! A VRU with a known class (recordings) is scored by its VRF instead.

use crate::config::{Attenuation, Config, MafParams, McValue, RelativeMotion, VrfParams};
use crate::contact::{distance, Box2};
use crate::field::maf::{virtual_mass, ModeField};
use crate::field::vrf::VrfField;
use crate::geometry::{Aabb, Vec2};
use crate::plan::footprint::Footprint;
use crate::predict::physics::{rollout, Model};
use crate::predict::{Kinematics, Mode, ModePoint};
use crate::scene::{AgentClass, AgentState};

use super::boxes::{actor_box, ego_box, CAR};
use super::states::Observed;
use super::tracks::Track;

/// Bounds on the relative acceleration and turn rate a mode extrapolates (beyond them the
/// estimate is a track glitch, e.g. an actor re-entering the view): 1 g and 1 rad/s.
const MAX_ACCEL: f64 = 9.81;
const MAX_TURN_RATE: f64 = 1.0;

/// Scores actors with MC-Risk under one config (ablation already applied).
pub struct McRisk {
    maf: MafParams,
    vrf: VrfParams,
    no_vrf: bool,
    footprint: Footprint,
    /// The footprint samples' bounding box: modes that cannot reach it score 0 unbuilt.
    reach: Aabb,
    models: Vec<Model>,
    steps: usize,
    dt: f64,
    attenuation: Attenuation,
    start_disc: bool,
    conflict_time: f64,
    value: McValue,
    /// The ego box's growth for the gap score [m].
    margin: f64,
    /// The gap score's time-to-contact constant (0 = off) [s].
    contact_time: f64,
}

/// One mode ready for footprint queries: its field (None when it does not move), its points,
/// and the virtual mass at its start.
struct Built {
    field: Option<ModeField>,
    points: Vec<ModePoint>,
    probability: f64,
    start_mass: f64,
}

impl McRisk {
    pub fn new(cfg: &Config) -> McRisk {
        // The ego footprint, grown by the score margin, sampled a little more densely when grown.
        let grow = cfg.risk.score_margin;
        let extra = if grow > 0.0 { 2 } else { 0 };
        let footprint = Footprint::new(
            CAR.0 + 2.0 * grow,
            CAR.1 + 2.0 * grow,
            0.0,
            cfg.plan.footprint_samples_long + extra,
            cfg.plan.footprint_samples_lat + extra,
        );
        let reach = Aabb::of(footprint.samples.iter().copied());
        let models = match cfg.risk.relative_motion {
            RelativeMotion::Cv => vec![Model::Cv],
            RelativeMotion::Ctrv => vec![Model::Ctrv],
            RelativeMotion::Ca => vec![Model::Ca],
            RelativeMotion::Physics => vec![Model::Cv, Model::Ctrv, Model::Ca],
        };
        McRisk {
            maf: cfg.effective_maf(),
            vrf: cfg.field.vrf.clone(),
            no_vrf: cfg.field.ablation.no_vrf,
            footprint,
            reach,
            models,
            steps: (cfg.prediction.horizon / cfg.prediction.dt).round().max(1.0) as usize,
            dt: cfg.prediction.dt,
            attenuation: cfg.risk.attenuation,
            start_disc: cfg.risk.start_disc,
            conflict_time: cfg.risk.conflict_time,
            value: cfg.risk.mc_value,
            margin: grow,
            contact_time: cfg.risk.contact_time,
        }
    }

    /// The score of an actor with track `tr` at time `t` (what a recording knows in `known`).
    pub fn score(&self, tr: &Track, known: Option<&Observed>, t: f64) -> f64 {
        let class = known.map_or(AgentClass::Car, |o| o.class);
        if class.is_vru() && !self.no_vrf {
            let st = AgentState {
                t,
                pos: tr.pos,
                yaw: known.map_or(0.0, |o| o.yaw),
                v: tr.vel.norm(),
                vel: tr.vel,
                acc: 0.0,
            };
            let f = VrfField::new(&st, class, &self.vrf);
            return self.footprint.samples.iter().map(|b| f.value(*b)).fold(0.0, f64::max);
        }
        if self.value == McValue::Gap {
            return self.modes(tr).iter().map(|m| self.gap_depth(m, tr.vel, known)).sum();
        }
        let (m_v, t_factor) = (self.maf.mass.get(class), self.maf.type_factor.get(class));
        let built: Vec<Built> = self
            .modes(tr)
            .into_iter()
            .filter(|m| self.may_reach(&m.points))
            .map(|m| Built {
                field: ModeField::new(&m, m_v, t_factor, &self.maf),
                start_mass: virtual_mass(&self.maf, m_v, t_factor, m.points[0].v),
                probability: m.probability,
                points: m.points,
            })
            .filter(|b| b.field.is_some() || self.attenuation == Attenuation::Time || self.depth_disc())
            .collect();
        if built.is_empty() {
            return 0.0;
        }
        let value = |m: &Built, b: Vec2| match self.value {
            McValue::Field => self.sample_value(m, b),
            McValue::Depth | McValue::Gap => self.sample_depth(m, b),
        };
        self.footprint.samples.iter().map(|b| built.iter().map(|m| value(m, *b)).sum::<f64>()).fold(0.0, f64::max)
    }

    /// The relative-motion modes of a track, equally likely.
    pub fn modes(&self, tr: &Track) -> Vec<Mode> {
        let speed = tr.vel.norm();
        let yaw = if speed > 0.0 { tr.vel.y.atan2(tr.vel.x) } else { 0.0 };
        let along = if speed > 0.0 { tr.acc.dot(&tr.vel) / speed } else { 0.0 };
        let state = AgentState { t: 0.0, pos: tr.pos, yaw, v: speed, vel: tr.vel, acc: 0.0 };
        let k = Kinematics {
            state,
            acc: along.clamp(-MAX_ACCEL, MAX_ACCEL),
            yaw_rate: tr.turn_rate.clamp(-MAX_TURN_RATE, MAX_TURN_RATE),
        };
        let p = 1.0 / self.models.len() as f64;
        self.models.iter().map(|&m| Mode { probability: p, points: rollout(m, &k, self.steps, self.dt) }).collect()
    }

    /// Whether a mode's field (within `cutoff_sigmas * sigma_max` of its path) can touch a sample.
    fn may_reach(&self, points: &[ModePoint]) -> bool {
        let r = self.maf.cutoff_sigmas * self.maf.sigma_max;
        let b = Aabb::of(points.iter().map(|p| p.pos)).expanded(r);
        b.min.x <= self.reach.max.x
            && b.max.x >= self.reach.min.x
            && b.min.y <= self.reach.max.y
            && b.max.y >= self.reach.min.y
    }

    /// One mode's field at a footprint sample `b`.
    fn sample_value(&self, m: &Built, b: Vec2) -> f64 {
        let weight = |t: f64| if self.conflict_time > 0.0 { (-t / self.conflict_time).exp() } else { 1.0 };
        let foot = m.field.as_ref().and_then(|f| f.tube.nearest(b).map(|foot| (f, foot)));
        match (self.attenuation, foot) {
            (Attenuation::Path, Some((f, foot))) => {
                let v = f.value_at(&foot);
                if v == 0.0 {
                    0.0
                } else {
                    v * weight(time_at(&m.points, f.foot_station(&foot)))
                }
            }
            (Attenuation::Path, None) => match (&m.field, self.start_disc) {
                (Some(f), true) => {
                    let p0 = m.points[0];
                    f.height(0.0) * self.cross_section((b - p0.pos).norm_squared(), f.sigma(0.0, p0.v))
                }
                _ => 0.0,
            },
            (Attenuation::Time, Some((f, foot))) => {
                let s = f.foot_station(&foot);
                let (t, v) = time_speed_at(&m.points, s);
                let g = self.cross_section(foot.d2, f.sigma(s, v));
                m.probability * f.mass * g * weight(t)
            }
            (Attenuation::Time, None) => {
                // The actor's current position: a disc of the start width.
                let p0 = m.points[0];
                let sigma = self.width(0.0, p0.v);
                m.probability * m.start_mass * self.cross_section((b - p0.pos).norm_squared(), sigma)
            }
        }
    }

    /// Whether a mode that does not move still scores (depth with the start disc).
    fn depth_disc(&self) -> bool {
        self.value == McValue::Depth && self.start_disc
    }

    /// How deep a footprint sample `b` lies in one mode's field, in [0, p_m] (see the module doc).
    fn sample_depth(&self, m: &Built, b: Vec2) -> f64 {
        let p0 = m.points[0];
        let disc = if self.start_disc {
            let sigma = self.width(0.0, p0.v);
            self.cross_section((b - p0.pos).norm_squared(), sigma)
        } else {
            0.0
        };
        let path = m.field.as_ref().and_then(|f| f.tube.nearest(b).map(|foot| (f, foot))).map_or(0.0, |(f, foot)| {
            let s = f.foot_station(&foot);
            let (t, v) = time_speed_at(&m.points, s);
            let height = match self.attenuation {
                Attenuation::Path => (1.0 - s / f.s_pt).clamp(0.0, 1.0).powi(2),
                Attenuation::Time => 1.0,
            };
            let weight = if self.conflict_time > 0.0 { (-t / self.conflict_time).exp() } else { 1.0 };
            self.cross_section(foot.d2, f.sigma(s, v)) * height * weight
        });
        m.probability * path.max(disc)
    }

    /// The gap depth of one mode (see [`McValue::Gap`]): the largest over its points of
    /// p_m exp(-g^2 / (2 sigma^2)) exp(-t / T), g the gap between the actor's box there and the
    /// ego's box grown by the margin, sigma the MAF's width at that arc length and speed.
    fn gap_depth(&self, m: &Mode, vel: Vec2, known: Option<&Observed>) -> f64 {
        let ego = ego_box();
        // The actor's box keeps its size and heading along the mode; only its centre moves.
        let actor = actor_box(Vec2::zeros(), vel, known);
        let at = |c: Vec2| Box2 { c, ..actor };
        // The centres' distance less both half-diagonals bounds the boxes' gap from below.
        let touch = half_diagonal(&ego) + half_diagonal(&actor);
        let mut best: f64 = 0.0;
        let mut s = 0.0;
        for (k, p) in m.points.iter().enumerate() {
            if k > 0 {
                s += (p.pos - m.points[k - 1].pos).norm();
            }
            let weight = if self.conflict_time > 0.0 { (-p.t / self.conflict_time).exp() } else { 1.0 };
            if m.probability * weight <= best {
                break; // the weight only falls from here
            }
            let sigma = self.width(s, p.v);
            // Beyond the cutoff the box distance is not needed.
            if p.pos.norm() > touch + self.margin + self.maf.cutoff_sigmas * sigma {
                continue;
            }
            let gap = (distance(&ego, &at(p.pos)) - self.margin).max(0.0);
            best = best.max(m.probability * self.cross_section(gap * gap, sigma) * weight);
        }
        if self.contact_time > 0.0 && best > 0.0 {
            // The first time the boxes touch (no margin), or the mode's last time.
            let touches = |p: &&ModePoint| p.pos.norm() <= touch && distance(&ego, &at(p.pos)) <= 0.0;
            let t_c = m.points.iter().find(touches).or(m.points.last()).map_or(0.0, |p| p.t);
            best *= (-t_c / self.contact_time).exp();
        }
        best
    }

    /// The MAF's width at arc length `s` and speed `v` along a relative-motion mode (no
    /// curvature term: `b s + k_v |v| + c`, clamped).
    fn width(&self, s: f64, v: f64) -> f64 {
        (self.maf.b * s + self.maf.k_v * v.abs() + self.maf.c).clamp(self.maf.sigma_min, self.maf.sigma_max)
    }

    /// The Gaussian cross-section at squared distance `d2`, truncated beyond `cutoff_sigmas`.
    fn cross_section(&self, d2: f64, sigma: f64) -> f64 {
        let x = 0.5 * d2 / (sigma * sigma);
        if x > 0.5 * self.maf.cutoff_sigmas * self.maf.cutoff_sigmas {
            0.0
        } else {
            (-x).exp()
        }
    }
}

/// Half the diagonal of a box: no point of it lies farther from its centre [m].
fn half_diagonal(b: &Box2) -> f64 {
    0.5 * b.length.hypot(b.width)
}

/// The time and speed at which a mode reaches arc length `s` (linear between points).
fn time_speed_at(points: &[ModePoint], s: f64) -> (f64, f64) {
    let mut acc = 0.0;
    for w in points.windows(2) {
        let len = (w[1].pos - w[0].pos).norm();
        if acc + len >= s && len > 0.0 {
            let a = (s - acc) / len;
            return (w[0].t + (w[1].t - w[0].t) * a, w[0].v + (w[1].v - w[0].v) * a);
        }
        acc += len;
    }
    points.last().map_or((0.0, 0.0), |p| (p.t, p.v))
}

/// The time a mode reaches arc length `s` (linear between points; its end time beyond).
fn time_at(points: &[ModePoint], s: f64) -> f64 {
    time_speed_at(points, s).0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::v2;

    fn track(pos: Vec2, vel: Vec2) -> Track {
        Track { pos, vel, acc: Vec2::zeros(), turn_rate: 0.0, observations: 5 }
    }

    #[test]
    fn an_oncoming_actor_scores_a_passing_one_does_not() {
        let cfg = Config::default();
        let m = McRisk::new(&cfg);
        // 20 m ahead closing at 10 m/s on the ego's line; 20 m ahead, 15 m to the side, parallel.
        let on = m.score(&track(v2(20.0, 0.0), v2(-10.0, 0.0)), None, 0.0);
        let off = m.score(&track(v2(20.0, 15.0), v2(-10.0, 0.0)), None, 0.0);
        assert!(on > 0.0 && off == 0.0, "{on} {off}");
        // Time weighting lowers the score of an actor reaching the ego later.
        let mut c = cfg.clone();
        c.risk.conflict_time = 1.0;
        let w = McRisk::new(&c);
        let near = w.score(&track(v2(10.0, 0.0), v2(-10.0, 0.0)), None, 0.0);
        let far = w.score(&track(v2(40.0, 0.0), v2(-10.0, 0.0)), None, 0.0);
        assert!(near > far && far > 0.0, "{near} {far}");
    }

    #[test]
    fn depth_is_graded_by_distance_in_sigmas_and_time() {
        let mut cfg = Config::default();
        cfg.risk.mc_value = McValue::Depth;
        cfg.risk.attenuation = Attenuation::Time;
        let m = McRisk::new(&cfg);
        let depth = |y: f64, speed: f64| m.score(&track(v2(20.0, y), v2(-speed, 0.0)), None, 0.0);
        // On the ego's line the ego is on the path: depth 1 at any closing speed.
        assert!((depth(0.0, 10.0) - 1.0).abs() < 1e-9 && (depth(0.0, 30.0) - 1.0).abs() < 1e-9);
        // Off the line it falls with the lateral offset and is 0 beyond the cutoff.
        let (a, b) = (depth(2.0, 10.0), depth(2.5, 10.0));
        assert!(a < 1.0 && b < a && b > 0.0, "{a} {b}");
        assert_eq!(depth(15.0, 10.0), 0.0);
        // The field value instead grows with the relative speed (mass and path length).
        let f = McRisk::new(&Config::default());
        let field = |speed: f64| f.score(&track(v2(20.0, 0.0), v2(-speed, 0.0)), None, 0.0);
        assert!(field(30.0) > 2.0 * field(10.0));
        // Time to conflict and the height along the path discount a later conflict.
        cfg.risk.conflict_time = 1.0;
        let w = McRisk::new(&cfg);
        let late = w.score(&track(v2(40.0, 0.0), v2(-10.0, 0.0)), None, 0.0);
        cfg.risk.conflict_time = 0.0;
        cfg.risk.attenuation = Attenuation::Path;
        let p = McRisk::new(&cfg);
        let along = p.score(&track(v2(30.0, 0.0), v2(-10.0, 0.0)), None, 0.0);
        assert!(late > 0.0 && late < 0.2 && along > 0.0 && along < 0.5, "{late} {along}");
    }

    #[test]
    fn the_gap_score_reads_the_field_at_the_actors_box() {
        let mut cfg = Config::default();
        cfg.risk.mc_value = McValue::Gap;
        cfg.risk.conflict_time = 0.5;
        (cfg.field.maf.c, cfg.field.maf.k_v, cfg.field.maf.b, cfg.field.maf.sigma_max) = (1.0, 0.0, 0.0, 1.0);
        let m = McRisk::new(&cfg);
        let score = |pos: Vec2, vel: Vec2| m.score(&track(pos, vel), None, 0.0);
        // A car beside the ego, its box touching the ego's: the ego lies at the field's ridge now.
        assert!((score(v2(0.0, 1.8), v2(0.0, 0.0)) - 1.0).abs() < 1e-9);
        // One metre between the boxes: exp(-1/2) with sigma 1 m.
        assert!((score(v2(0.0, 2.8), v2(0.0, 0.0)) - (-0.5f64).exp()).abs() < 1e-9);
        // The box, not the centre: a car 2.6 m ahead lengthwise (0.1 m between the boxes)
        // outscores one 2.6 m to the side across (0.8 m between them).
        let (ahead, beside) = (score(v2(4.6, 0.0), v2(0.0, 0.0)), score(v2(0.0, 2.6), v2(0.0, 0.0)));
        assert!(ahead > beside, "{ahead} {beside}");
        // Closing in: the box reaches the ego 1 s on, exp(-1 / 0.5 s) = 0.135; passing 6 m beside
        // at the same speed scores the cross-section of its closest gap only (weighted by when).
        let closing = score(v2(14.5, 0.0), v2(-10.0, 0.0));
        assert!((closing - (-2.0f64).exp()).abs() < 0.02, "{closing}");
        let passing = score(v2(14.5, 7.8), v2(-10.0, 0.0));
        assert!(passing < 1e-6, "{passing}");
        // The margin grows the ego box: a car 3 m from the ego's box touches a 3 m margin.
        cfg.risk.score_margin = 3.0;
        let g = McRisk::new(&cfg);
        assert!((g.score(&track(v2(0.0, 4.8), v2(0.0, 0.0)), None, 0.0) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn the_time_to_contact_ranks_a_closing_actor_above_a_standing_neighbour() {
        let mut cfg = Config::default();
        cfg.risk.mc_value = McValue::Gap;
        (cfg.risk.conflict_time, cfg.risk.score_margin) = (0.5, 3.0);
        (cfg.field.maf.c, cfg.field.maf.k_v, cfg.field.maf.b, cfg.field.maf.sigma_max) = (1.0, 0.0, 0.0, 1.0);
        let scores = |cfg: &Config| {
            let m = McRisk::new(cfg);
            // A car standing 2 m beside the ego (within the margin), one closing in from ahead
            // whose box first overlaps the ego's at the 1 s point.
            let beside = m.score(&track(v2(0.0, 3.8), v2(0.0, 0.0)), None, 0.0);
            let closing = m.score(&track(v2(14.0, 0.0), v2(-10.0, 0.0)), None, 0.0);
            (beside, closing)
        };
        let (beside, closing) = scores(&cfg);
        assert!(beside > closing && closing > 0.0, "{beside} {closing}");
        cfg.risk.contact_time = 2.0;
        let (beside_c, closing_c) = scores(&cfg);
        assert!(closing_c > beside_c, "{beside_c} {closing_c}");
        // The neighbour never touches: the factor of the whole horizon; the closing car's is 1 s's.
        let horizon = cfg.prediction.horizon;
        assert!((beside_c / beside - (-horizon / 2.0).exp()).abs() < 1e-9, "{beside_c} {beside}");
        assert!((closing_c / closing - (-0.5f64).exp()).abs() < 1e-9, "{closing_c} {closing}");
    }

    #[test]
    fn physics_modes_follow_the_relative_turn() {
        let mut cfg = Config::default();
        cfg.risk.relative_motion = RelativeMotion::Physics;
        let m = McRisk::new(&cfg);
        let tr = Track { turn_rate: 0.5, ..track(v2(10.0, 0.0), v2(0.0, 5.0)) };
        let modes = m.modes(&tr);
        assert_eq!(modes.len(), 3);
        assert!((modes.iter().map(|m| m.probability).sum::<f64>() - 1.0).abs() < 1e-12);
        // CTRV turns left of CV (counter-clockwise turn of the relative velocity).
        let (cv, ctrv) = (modes[0].points.last().unwrap().pos, modes[1].points.last().unwrap().pos);
        assert!(ctrv.x < cv.x, "{cv:?} {ctrv:?}");
        assert!((time_at(&modes[0].points, 5.0) - 1.0).abs() < 1e-9);
        // An accelerating relative velocity: the CA mode runs ahead of CV, finite.
        let tr = Track { acc: v2(0.0, 2.0), ..track(v2(10.0, 0.0), v2(0.0, 5.0)) };
        let modes = m.modes(&tr);
        let (cv, ca) = (modes[0].points.last().unwrap().pos, modes[2].points.last().unwrap().pos);
        assert!(ca.y.is_finite() && ca.y > cv.y, "{cv:?} {ca:?}");
    }
}
