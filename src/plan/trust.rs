//! The SCP's trust region: a box on the input change around the current iterate, one radius
//! for acceleration and one for steering rate, grown after good steps and shrunk after bad ones.

use crate::config::PlanParams;

/// What the trust region made of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The step is taken and the region grows.
    AcceptAndGrow,
    /// The step is taken.
    Accept,
    /// The step is refused and the region shrinks.
    Reject,
}

/// Radii and the constants that move them (all from [`PlanParams`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrustRegion {
    /// Current radii on acceleration [m/s^2] and steering rate [rad/s].
    pub accel: f64,
    pub steer_rate: f64,
    initial: (f64, f64),
    accept: f64,
    expand: f64,
    growth: f64,
    shrink: f64,
    max_factor: f64,
    min_factor: f64,
}

impl TrustRegion {
    pub fn new(p: &PlanParams) -> TrustRegion {
        TrustRegion {
            accel: p.trust_accel,
            steer_rate: p.trust_steer_rate,
            initial: (p.trust_accel, p.trust_steer_rate),
            accept: p.trust_accept,
            expand: p.trust_expand,
            growth: p.trust_growth,
            shrink: p.trust_shrink,
            max_factor: p.trust_max_factor,
            min_factor: p.trust_min_factor,
        }
    }

    /// Judges a step that used `used` of the region (see [`TrustRegion::contract_to_step`]) by
    /// the ratio of actual to predicted cost decrease.
    pub fn judge(&mut self, ratio: f64, used: f64) -> Verdict {
        // A NaN ratio counts as a bad step.
        if ratio.is_nan() || ratio <= self.accept {
            self.contract_to_step(used);
            return Verdict::Reject;
        }
        if ratio > self.expand {
            self.accel = (self.accel * self.growth).min(self.max_factor * self.initial.0);
            self.steer_rate = (self.steer_rate * self.growth).min(self.max_factor * self.initial.1);
            return Verdict::AcceptAndGrow;
        }
        Verdict::Accept
    }

    /// Shrinks the region around a rejected step that used `used` of it (the step's largest
    /// input change over the radius, the larger of the two): to the shrink factor of the step
    /// itself, so that a step far inside the region is not refused again and again while the
    /// region halves down to it.
    pub fn contract_to_step(&mut self, used: f64) {
        let used = if used.is_finite() { used.clamp(0.0, 1.0) } else { 1.0 };
        self.accel *= self.shrink * used;
        self.steer_rate *= self.shrink * used;
    }

    /// Shrinks the region (a rejected step or a failed QP).
    pub fn contract(&mut self) {
        self.accel *= self.shrink;
        self.steer_rate *= self.shrink;
    }

    /// Whether both radii are at least their initial values.
    pub fn at_least_initial(&self) -> bool {
        self.accel >= self.initial.0 * (1.0 - 1e-12) && self.steer_rate >= self.initial.1 * (1.0 - 1e-12)
    }

    /// Back to the initial radii (never smaller than now).
    pub fn reset(&mut self) {
        self.accel = self.accel.max(self.initial.0);
        self.steer_rate = self.steer_rate.max(self.initial.1);
    }

    /// Whether the region has shrunk below its floor.
    pub fn collapsed(&self) -> bool {
        self.accel < self.min_factor * self.initial.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grows_on_good_steps_shrinks_on_bad_ones_and_collapses() {
        let p = PlanParams::default();
        let mut t = TrustRegion::new(&p);
        assert_eq!(t.judge(0.9, 1.0), Verdict::AcceptAndGrow);
        assert_eq!(t.accel, p.trust_accel * p.trust_growth);
        for _ in 0..10 {
            t.judge(1.0, 1.0);
        }
        assert_eq!(t.accel, p.trust_accel * p.trust_max_factor, "capped");
        assert_eq!(t.judge(0.5, 1.0), Verdict::Accept);
        let before = t.accel;
        assert_eq!(t.judge(0.05, 1.0), Verdict::Reject);
        assert_eq!(t.accel, before * p.trust_shrink, "a step at the region's edge halves it");
        let before = t.accel;
        assert_eq!(t.judge(0.05, 0.1), Verdict::Reject);
        assert_eq!(t.accel, before * p.trust_shrink * 0.1, "a short step shrinks it to the step");
        assert_eq!(t.judge(f64::NAN, f64::NAN), Verdict::Reject, "a NaN ratio is no good step");
        while !t.collapsed() {
            t.contract();
        }
        assert!(t.accel < p.trust_min_factor * p.trust_accel);
    }
}
