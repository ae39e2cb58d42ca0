//! Motorized-agent field (MAF), one predicted mode at a time:
//! `MAF_m(s, d) = a(s) exp(-d^2 / (2 sigma(s)^2))`, `a(s) = q (s - s_pt)^2`,
//! `sigma(s) = clamp((b + k kappa_bar) s + k_v |v(s)| + c, sigma_min, sigma_max)`,
//! scaled by the mode probability and the path-aggregated virtual mass
//! `M_bar = (1/s_pt) int_0^s_pt m_v T (alpha v(s)^beta + gamma) ds`.

use crate::config::{MafParams, SpeedUnit};
use crate::geometry::{Mat2, Polyline, Vec2};
use crate::predict::Mode;

use super::exp::exp_neg;
use super::grid::Grid;
use super::tube::{Foot, Scratch, Tube};

/// Per-segment constants: with the speed linear along a segment (and never negative), sigma
/// before clamping is linear in the distance along it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SegShape {
    /// Arc length at the segment start [m] (a copy of the tube's, kept beside sigma).
    s0: f64,
    /// Unclamped sigma at the segment start [m] and its slope per metre along the segment.
    sigma0: f64,
    sigma_slope: f64,
}

/// What a mode's field and its derivatives share at a foot point.
#[derive(Debug, Clone, Copy)]
struct Local {
    /// Arc length of the foot [m].
    s: f64,
    /// 1 / sigma and 1 / sigma^2 (sigma clamped).
    inv_sigma: f64,
    inv_s2: f64,
    /// d sigma / ds (0 where sigma is clamped).
    dsigma_ds: f64,
    /// The cross-section exp(-d^2 / (2 sigma^2)) and the ridge height a(s).
    e: f64,
    a: f64,
}

/// The field of one predicted mode of one agent.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeField {
    pub tube: Tube,
    shapes: Vec<SegShape>,
    /// The mode's timeline: prediction times and the arc length reached at each [s, m].
    times: Vec<f64>,
    stations: Vec<f64>,
    /// The timeline's step when it is uniform, else 0.
    uniform_step: f64,
    /// Total path length s_pt [m].
    pub s_pt: f64,
    /// Arc-length-weighted mean |curvature| [1/m].
    pub kappa_bar: f64,
    /// Path-aggregated virtual mass M_bar [kg].
    pub mass: f64,
    /// Mode probability p_m.
    pub probability: f64,
    /// p_m * M_bar * q: the factor in front of (s - s_pt)^2.
    scale: f64,
    /// Width growth per metre: b + k * kappa_bar.
    growth: f64,
    k_v: f64,
    c: f64,
    sigma_min: f64,
    sigma_max: f64,
    cutoff: f64,
}

/// `m_v T (alpha (c_u v)^beta + gamma)`: the virtual mass at speed `v` [m/s].
pub fn virtual_mass(p: &MafParams, m_v: f64, t: f64, v: f64) -> f64 {
    let vu = speed_in_fit_unit(p, v);
    m_v * t * (p.alpha * vu.powf(p.beta) + p.gamma)
}

fn speed_in_fit_unit(p: &MafParams, v: f64) -> f64 {
    match p.speed_unit {
        SpeedUnit::Kmh => v.abs() * 3.6,
        SpeedUnit::Ms => v.abs(),
    }
}

/// `(1/L) int_0^L M(s) ds` with the speed linear between vertices: exact per segment.
pub fn aggregated_mass(p: &MafParams, m_v: f64, t: f64, stations: &[f64], speeds: &[f64]) -> f64 {
    let total = stations.last().copied().unwrap_or(0.0);
    if total <= 0.0 {
        return virtual_mass(p, m_v, t, speeds.first().copied().unwrap_or(0.0));
    }
    let mut integral = 0.0;
    // Each power is computed once: a point's v^(beta + 1) serves both its segments, and a run of
    // equal speeds (a constant-speed mode) shares one v^beta.
    let mut upper: Option<f64> = None;
    let mut flat: Option<(f64, f64)> = None;
    for k in 0..stations.len() - 1 {
        let len = stations[k + 1] - stations[k];
        let (a, b) = (speed_in_fit_unit(p, speeds[k]), speed_in_fit_unit(p, speeds[k + 1]));
        // int of (linear v)^beta over the segment.
        let mean_pow = if (b - a).abs() < 1e-9 * (1.0 + a.abs()) {
            upper = None;
            match flat {
                Some((v, pw)) if v == a => pw,
                _ => flat.insert((a, a.powf(p.beta))).1,
            }
        } else {
            let pa = upper.take().unwrap_or_else(|| a.powf(p.beta + 1.0));
            let pb = *upper.insert(b.powf(p.beta + 1.0));
            (pb - pa) / ((p.beta + 1.0) * (b - a))
        };
        integral += len * (p.alpha * mean_pow + p.gamma);
    }
    m_v * t * integral / total
}

/// The common step of a mode's timeline, or 0 when the steps differ.
fn uniform_step(points: &[crate::predict::ModePoint]) -> f64 {
    if points.len() < 2 {
        return 0.0;
    }
    let h = points[1].t - points[0].t;
    let uniform = h > 0.0 && points.windows(2).all(|w| ((w[1].t - w[0].t) - h).abs() < 1e-9);
    if uniform {
        h
    } else {
        0.0
    }
}

impl ModeField {
    /// The field of `mode` for an agent of mass `m_v` and type factor `t`; `None` when the mode
    /// does not move (s_pt = 0 makes a(s) vanish).
    pub fn new(mode: &Mode, m_v: f64, t: f64, p: &MafParams) -> Option<ModeField> {
        // Merge points closer than 1 mm, keeping the latest speed.
        let mut pts: Vec<Vec2> = Vec::with_capacity(mode.points.len());
        let mut speeds: Vec<f64> = Vec::with_capacity(mode.points.len());
        for mp in &mode.points {
            match pts.last() {
                Some(q) if (mp.pos - q).norm() < 1e-3 => {
                    // `speeds` grows with `pts`: the point kept has a speed to replace.
                    if let Some(v) = speeds.last_mut() {
                        *v = mp.v;
                    }
                }
                _ => {
                    pts.push(mp.pos);
                    speeds.push(mp.v);
                }
            }
        }
        if pts.len() < 2 {
            return None;
        }
        let line = Polyline::new(pts.iter().copied())?;
        let s_pt = line.length();
        let kappa_bar = line.mean_abs_curvature();
        let mass = aggregated_mass(p, m_v, t, line.stations(), &speeds);
        let growth = p.b + p.k * kappa_bar;
        let st = line.stations();
        let raw: Vec<f64> = (0..st.len()).map(|k| growth * st[k] + p.k_v * speeds[k].abs() + p.c).collect();
        let sig = |k: usize| raw[k].clamp(p.sigma_min, p.sigma_max);
        let tube = Tube::new(line.points(), |k| p.cutoff_sigmas * sig(k).max(sig(k + 1)), |k| p.cutoff_sigmas * sig(k));
        // Each segment's start station is the tube's (the same sums as the line's stations): the
        // point index bounds a foot's station by its segment's `s0 + len`.
        let shapes = (0..st.len() - 1)
            .map(|k| SegShape {
                s0: tube.segs[k].s0,
                sigma0: raw[k],
                sigma_slope: (raw[k + 1] - raw[k]) / (st[k + 1] - st[k]),
            })
            .collect();
        let mut stations = Vec::with_capacity(mode.points.len());
        let mut acc = 0.0;
        for (k, mp) in mode.points.iter().enumerate() {
            if k > 0 {
                acc += (mp.pos - mode.points[k - 1].pos).norm();
            }
            stations.push(acc.min(s_pt));
        }
        let field = ModeField {
            tube,
            shapes,
            times: mode.points.iter().map(|m| m.t).collect(),
            uniform_step: uniform_step(&mode.points),
            stations,
            s_pt,
            kappa_bar,
            mass,
            probability: mode.probability,
            scale: mode.probability * mass * p.q,
            growth,
            k_v: p.k_v,
            c: p.c,
            sigma_min: p.sigma_min,
            sigma_max: p.sigma_max,
            cutoff: p.cutoff_sigmas,
        };
        Some(field)
    }

    /// sigma at arc length `s` with speed `v`.
    #[inline]
    pub fn sigma(&self, s: f64, v: f64) -> f64 {
        (self.growth * s + self.k_v * v.abs() + self.c).clamp(self.sigma_min, self.sigma_max)
    }

    /// Ridge height at arc length `s` including probability and mass: p M_bar a(s).
    pub fn height(&self, s: f64) -> f64 {
        self.scale * (s - self.s_pt).powi(2)
    }

    /// Value at a foot point (the same arithmetic as [`ModeField::value_grad_at`]).
    #[inline]
    pub fn value_at(&self, f: &Foot) -> f64 {
        let sh = &self.shapes[f.seg];
        let sigma = (sh.sigma0 + sh.sigma_slope * f.along).clamp(self.sigma_min, self.sigma_max);
        let inv_sigma = 1.0 / sigma;
        let x = 0.5 * f.d2 * (inv_sigma * inv_sigma);
        if x > 0.5 * self.cutoff * self.cutoff {
            return 0.0;
        }
        self.height(sh.s0 + f.along) * exp_neg(-x)
    }

    /// Value at `p`.
    pub fn value(&self, p: Vec2) -> f64 {
        self.tube.nearest(p).map_or(0.0, |f| self.value_at(&f))
    }

    /// Value and analytic gradient at `p`.
    pub fn value_grad(&self, p: Vec2) -> (f64, Vec2) {
        match self.tube.nearest(p) {
            Some(f) => self.value_grad_at(p, &f),
            None => (0.0, Vec2::zeros()),
        }
    }

    /// Arc length the agent has reached `tau` seconds into the prediction (the path end after it).
    pub fn station_at(&self, tau: f64) -> f64 {
        // Uniform timelines (every built-in predictor) index directly; others search.
        let n = self.times.len();
        let i = if n >= 2 && self.uniform_step > 0.0 {
            (((tau - self.times[0]) / self.uniform_step).floor().max(-1.0) + 1.0).min(n as f64) as usize
        } else {
            self.times.partition_point(|&t| t <= tau)
        };
        if i == 0 {
            return 0.0;
        }
        if i >= self.times.len() {
            return self.s_pt;
        }
        let w = (tau - self.times[i - 1]) / (self.times[i] - self.times[i - 1]);
        self.stations[i - 1] + (self.stations[i] - self.stations[i - 1]) * w
    }

    /// Arc length of a foot point.
    #[inline]
    pub fn foot_station(&self, f: &Foot) -> f64 {
        self.shapes[f.seg].s0 + f.along
    }

    /// The quantities at foot `f` that the value's derivatives share; `None` beyond the cutoff.
    #[inline]
    fn local(&self, f: &Foot) -> Option<Local> {
        let sh = &self.shapes[f.seg];
        let s = sh.s0 + f.along;
        let raw = sh.sigma0 + sh.sigma_slope * f.along;
        let sigma = raw.clamp(self.sigma_min, self.sigma_max);
        let inv_sigma = 1.0 / sigma;
        let inv_s2 = inv_sigma * inv_sigma;
        let x = 0.5 * f.d2 * inv_s2;
        if x > 0.5 * self.cutoff * self.cutoff {
            return None;
        }
        let dsigma_ds = if raw < self.sigma_min || raw > self.sigma_max { 0.0 } else { sh.sigma_slope };
        Some(Local { s, inv_sigma, inv_s2, dsigma_ds, e: exp_neg(-x), a: self.height(s) })
    }

    /// Value and analytic gradient at `p`, whose foot is `f`.
    pub fn value_grad_at(&self, p: Vec2, f: &Foot) -> (f64, Vec2) {
        let Some(Local { s, inv_sigma, inv_s2, dsigma_ds, e, a }) = self.local(f) else {
            return (0.0, Vec2::zeros());
        };
        let value = a * e;
        // dV/ds = e (a' + a d^2 sigma' / sigma^3); dV/d(d^2) = -a e / (2 sigma^2).
        let da_ds = 2.0 * self.scale * (s - self.s_pt);
        let dv_ds = e * (da_ds + a * f.d2 * dsigma_ds * inv_s2 * inv_sigma);
        let dv_dd2 = -0.5 * value * inv_s2;
        // grad d^2 = 2 (p - foot); grad s = u inside the segment, 0 at a vertex.
        let (grad_s, grad_d2) = self.tube.segs[f.seg].foot_gradients(p, f);
        (value, grad_s * dv_ds + grad_d2 * dv_dd2)
    }

    /// Hessian at `p`, whose foot is `f` (zero beyond the cutoff), in the variables of
    /// [`ModeField::value_grad_at`]: `V(s, D) = a(s) exp(-D / (2 sigma(s)^2))` with `D` the squared
    /// distance, `a` quadratic and `sigma` linear in `s` (or clamped), chained through the foot's
    /// arc length (linear in `p` inside a segment, fixed at a vertex) and `D`.
    pub fn hessian_at(&self, p: Vec2, f: &Foot) -> Mat2 {
        let Some(Local { s, inv_sigma, inv_s2, dsigma_ds: ds, e, a }) = self.local(f) else {
            return Mat2::zeros();
        };
        let sg = &self.tube.segs[f.seg];
        let dd = f.d2;
        let (a1, a2) = (2.0 * self.scale * (s - self.s_pt), 2.0 * self.scale);
        let r = dd * ds * inv_s2 * inv_sigma; // D sigma' / sigma^3 = d(ln e)/ds
        let g = a1 + a * r;
        let v_s = e * g;
        let v_d = -0.5 * a * e * inv_s2;
        let v_dd = 0.25 * a * e * inv_s2 * inv_s2;
        let v_sd = -0.5 * v_s * inv_s2 + a * e * ds * inv_s2 * inv_sigma;
        let v_ss = e * r * g + e * (a2 + a1 * r - 3.0 * a * dd * ds * ds * inv_s2 * inv_s2);
        let (gs, gd) = sg.foot_gradients(p, f);
        let cross = gs * gd.transpose();
        gs * gs.transpose() * v_ss
            + (cross + cross.transpose()) * v_sd
            + gd * gd.transpose() * v_dd
            + sg.foot_hessian_d2(f) * v_d
    }

    /// Adds the mode's field to `out` over `grid`.
    pub fn raster_add(&self, grid: &Grid, scratch: &mut Scratch, out: &mut [f64]) {
        self.tube.raster(grid, scratch, |cell, f| out[cell] += self.value_at(f));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::v2;
    use crate::predict::ModePoint;
    use approx::assert_relative_eq;

    fn straight(v: f64, len: f64) -> Mode {
        let n = 60;
        let points =
            (0..=n).map(|k| ModePoint { t: k as f64 * 0.1, pos: v2(len * k as f64 / n as f64, 0.0), v }).collect();
        Mode { probability: 1.0, points }
    }

    #[test]
    fn virtual_mass_matches_hand_value() {
        let p = MafParams::default();
        // 10 m/s = 36 km/h: 1500 * (1.566e-14 * 36^6.687 + 0.3345).
        let expect = 1500.0 * (1.566e-14 * 36f64.powf(6.687) + 0.3345);
        assert_relative_eq!(virtual_mass(&p, 1500.0, 1.0, 10.0), expect, max_relative = 1e-12);
        // Constant speed: the aggregate equals the point value.
        assert_relative_eq!(
            aggregated_mass(&p, 1500.0, 1.0, &[0.0, 5.0, 20.0], &[10.0, 10.0, 10.0]),
            expect,
            max_relative = 1e-12
        );
    }

    #[test]
    fn aggregated_mass_integrates_a_speed_ramp() {
        // Linear ramp 0 -> 30 m/s over one segment, beta = 2, alpha = 1, gamma = 0, speed in m/s:
        // mean of v^2 = 30^2 / 3 = 300.
        let p = MafParams { alpha: 1.0, beta: 2.0, gamma: 0.0, speed_unit: SpeedUnit::Ms, ..MafParams::default() };
        assert_relative_eq!(aggregated_mass(&p, 1.0, 1.0, &[0.0, 10.0], &[0.0, 30.0]), 300.0, max_relative = 1e-12);
    }

    #[test]
    fn aggregated_mass_reuses_powers_exactly() {
        // Constant runs (one within the tolerance only), ramps both ways and a stop: the same bits
        // as each segment's own powers.
        let p = MafParams::default();
        let speeds = [12.0, 12.0, 12.0, 12.5, 13.0, 13.0 + 1e-11, 9.0, 4.0, 0.0, 0.0, 3.0, 3.0];
        let stations: Vec<f64> = (0..speeds.len()).map(|k| 1.7 * k as f64).collect();
        let mut integral = 0.0;
        for k in 0..speeds.len() - 1 {
            let (a, b) = (speed_in_fit_unit(&p, speeds[k]), speed_in_fit_unit(&p, speeds[k + 1]));
            let mean_pow = if (b - a).abs() < 1e-9 * (1.0 + a.abs()) {
                a.powf(p.beta)
            } else {
                (b.powf(p.beta + 1.0) - a.powf(p.beta + 1.0)) / ((p.beta + 1.0) * (b - a))
            };
            integral += (stations[k + 1] - stations[k]) * (p.alpha * mean_pow + p.gamma);
        }
        let expect = 1500.0 * 1.0 * integral / stations[speeds.len() - 1];
        assert_eq!(aggregated_mass(&p, 1500.0, 1.0, &stations, &speeds), expect);
    }

    #[test]
    fn hand_computed_point_on_a_straight_mode() {
        // 60 m at 10 m/s: s_pt = 60, kappa = 0, sigma(20) = 0.04*20 + 0.05*10 + 0.5 = 1.8.
        let p = MafParams::default();
        let f = ModeField::new(&straight(10.0, 60.0), 1500.0, 1.0, &p).unwrap();
        let m = virtual_mass(&p, 1500.0, 1.0, 10.0);
        let expect = m * 1e-4 * 40f64.powi(2) * (-1.0f64 / (2.0 * 1.8 * 1.8)).exp();
        assert_relative_eq!(f.value(v2(20.0, 1.0)), expect, max_relative = 1e-12);
        // On the ridge at the start: q s_pt^2 M.
        assert_relative_eq!(f.value(v2(0.0, 0.0)), m * 1e-4 * 3600.0, max_relative = 1e-12);
        // Behind the start and beyond the end: zero.
        assert_eq!(f.value(v2(-0.5, 0.0)), 0.0);
        assert_eq!(f.value(v2(60.5, 0.3)), 0.0);
    }

    #[test]
    fn standing_mode_has_no_field() {
        assert!(ModeField::new(&straight(0.0, 0.0), 1500.0, 1.0, &MafParams::default()).is_none());
    }
}
