//! The identification methods and MC-Risk's ablations, by the names the command line and the
//! output files use (`mc-risk`, `no-velocity-width`, ...).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Scoring method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    McRisk,
    Range,
    Kalman,
    Random,
}

/// The paper's ablations of MC-Risk.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Ablation {
    None,
    NoVelocityWidth,
    NoVrf,
    NoRpf,
}

/// An unknown method or ablation name, with the names that exist.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownName {
    pub found: String,
    pub expected: &'static [&'static str],
}

impl fmt::Display for UnknownName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "unknown name `{}`, expected one of: {}", self.found, self.expected.join(", "))
    }
}

impl std::error::Error for UnknownName {}

/// Names and variants in one table per enum, so that parsing and printing cannot disagree.
macro_rules! named {
    ($t:ty, $($v:ident => $n:literal),+ $(,)?) => {
        impl $t {
            /// Every variant, in declaration order.
            pub const ALL: &'static [$t] = &[$(<$t>::$v),+];
            /// The names of [`Self::ALL`], in the same order.
            pub const NAMES: &'static [&'static str] = &[$($n),+];

            /// The variant's name.
            pub fn name(self) -> &'static str {
                match self { $(<$t>::$v => $n),+ }
            }
        }

        impl FromStr for $t {
            type Err = UnknownName;
            fn from_str(s: &str) -> Result<Self, UnknownName> {
                match s {
                    $($n => Ok(<$t>::$v),)+
                    _ => Err(UnknownName { found: s.to_string(), expected: Self::NAMES }),
                }
            }
        }

        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }
    };
}

named!(Method, McRisk => "mc-risk", Range => "range", Kalman => "kalman", Random => "random");
named!(Ablation, None => "none", NoVelocityWidth => "no-velocity-width", NoVrf => "no-vrf", NoRpf => "no-rpf");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_match_serde() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>(), Ok(*m));
            assert_eq!(serde_json::to_value(m).unwrap(), m.name());
        }
        for a in Ablation::ALL {
            assert_eq!(a.name().parse::<Ablation>(), Ok(*a));
            assert_eq!(serde_json::to_value(a).unwrap(), a.name());
        }
        let e = "kalmann".parse::<Method>().unwrap_err().to_string();
        assert!(e.contains("kalmann") && e.contains("mc-risk, range, kalman, random"), "{e}");
    }
}
