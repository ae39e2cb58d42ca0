//! Where each variable of the SCP subproblem lives: `z = [x_0 .. x_N, u_0 .. u_{N-1}, s_0 .. s_N]`,
//! states of 5, inputs of 2 and one slack per soft-constraint kind and step.

use super::model::{Input, State};

/// The soft constraints: one slack per kind and step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum SlackKind {
    /// Speed within [min_speed, max_speed].
    Speed,
    /// Steering within its speed-dependent bound.
    Steer,
    /// Footprint centre within the drivable corridor.
    Corridor,
    /// Agents' footprint risk within the risk budget.
    RiskBudget,
    /// Clearance to the predicted agents.
    KeepOut,
}

impl SlackKind {
    pub const ALL: [SlackKind; 5] =
        [SlackKind::Speed, SlackKind::Steer, SlackKind::Corridor, SlackKind::RiskBudget, SlackKind::KeepOut];

    /// Position among the kinds.
    pub fn index(self) -> usize {
        self as usize
    }

    pub fn name(self) -> &'static str {
        match self {
            SlackKind::Speed => "speed_limit",
            SlackKind::Steer => "steer_limit",
            SlackKind::Corridor => "corridor",
            SlackKind::RiskBudget => "risk_budget",
            SlackKind::KeepOut => "keep_out",
        }
    }
}

/// Number of state and input components.
pub const NX: usize = 5;
pub const NU: usize = 2;
const NS: usize = SlackKind::ALL.len();

/// The variable layout of an `steps`-step horizon.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    pub steps: usize,
}

impl Layout {
    pub fn new(steps: usize) -> Layout {
        Layout { steps }
    }

    /// Component `i` of state `k` (0 ..= N).
    pub fn x(&self, k: usize, i: usize) -> usize {
        NX * k + i
    }

    /// Component `j` of input `k` (0 .. N).
    pub fn u(&self, k: usize, j: usize) -> usize {
        NX * (self.steps + 1) + NU * k + j
    }

    /// The slack of `kind` at step `k` (0 ..= N).
    pub fn slack(&self, k: usize, kind: SlackKind) -> usize {
        NX * (self.steps + 1) + NU * self.steps + NS * k + kind.index()
    }

    /// Number of variables.
    pub fn len(&self) -> usize {
        NX * (self.steps + 1) + NU * self.steps + NS * (self.steps + 1)
    }

    pub fn is_empty(&self) -> bool {
        self.steps == 0
    }

    /// Number of equality rows (initial state and dynamics).
    pub fn equalities(&self) -> usize {
        NX * (self.steps + 1)
    }

    /// The inputs held in `z`.
    pub fn inputs(&self, z: &[f64]) -> Vec<Input> {
        (0..self.steps).map(|k| Input::new(z[self.u(k, 0)], z[self.u(k, 1)])).collect()
    }

    /// The point of a trajectory: states, inputs and per-step slack values (indexed by kind).
    pub fn point(&self, xs: &[State], us: &[Input], slacks: &[[f64; NS]]) -> Vec<f64> {
        let mut z = vec![0.0; self.len()];
        for (k, x) in xs.iter().enumerate() {
            for i in 0..NX {
                z[self.x(k, i)] = x[i];
            }
        }
        for (k, u) in us.iter().enumerate() {
            for j in 0..NU {
                z[self.u(k, j)] = u[j];
            }
        }
        for (k, s) in slacks.iter().enumerate() {
            for kind in SlackKind::ALL {
                z[self.slack(k, kind)] = s[kind.index()];
            }
        }
        z
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_do_not_overlap_and_fill_the_vector() {
        let l = Layout::new(3);
        let mut seen = vec![false; l.len()];
        for k in 0..=3 {
            for i in 0..NX {
                assert!(!std::mem::replace(&mut seen[l.x(k, i)], true));
            }
            for kind in SlackKind::ALL {
                assert!(!std::mem::replace(&mut seen[l.slack(k, kind)], true));
            }
        }
        for k in 0..3 {
            for j in 0..NU {
                assert!(!std::mem::replace(&mut seen[l.u(k, j)], true));
            }
        }
        assert!(seen.iter().all(|&s| s));
    }
}
