//! The field's parameters: MAF, VRF, RPF and the paper's ablations.

use serde::{Deserialize, Serialize};

use super::Check;
use crate::error::InputError;
use crate::scene::AgentClass;

/// A value per agent class.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerClass {
    pub car: f64,
    pub truck: f64,
    pub bus: f64,
    pub motorcycle: f64,
    pub bicycle: f64,
    pub pedestrian: f64,
}

impl PerClass {
    pub fn get(&self, class: AgentClass) -> f64 {
        match class {
            AgentClass::Car => self.car,
            AgentClass::Truck => self.truck,
            AgentClass::Bus => self.bus,
            AgentClass::Motorcycle => self.motorcycle,
            AgentClass::Bicycle => self.bicycle,
            AgentClass::Pedestrian => self.pedestrian,
        }
    }

    fn values(&self) -> [(&'static str, f64); 6] {
        [
            ("car", self.car),
            ("truck", self.truck),
            ("bus", self.bus),
            ("motorcycle", self.motorcycle),
            ("bicycle", self.bicycle),
            ("pedestrian", self.pedestrian),
        ]
    }

    fn validate(&self, c: &Check, field: &str) -> Result<(), InputError> {
        for (class, v) in self.values() {
            c.within(&format!("{field}.{class}"), v, 1e-6, 1e6, "a positive value")?;
        }
        Ok(())
    }
}

/// Parameters of the three field components and the ablation switches.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct FieldParams {
    pub maf: MafParams,
    pub vrf: VrfParams,
    pub rpf: RpfParams,
    pub ablation: Ablation,
}

impl FieldParams {
    pub fn validate(&self, c: &Check) -> Result<(), InputError> {
        self.maf.validate(&c.section("field.maf"))?;
        self.vrf.validate(&c.section("field.vrf"))?;
        self.rpf.validate(&c.section("field.rpf"))
    }
}

/// Unit in which speed enters the virtual-mass fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpeedUnit {
    /// km/h, as in Wang et al.'s driving safety field fit.
    Kmh,
    /// m/s.
    Ms,
}

/// Motorized-agent field (MAF).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MafParams {
    /// Height attenuation `a(s) = q (s - s_pt)^2` [1/m^2]. Default 1e-4 (EDRF).
    pub q: f64,
    /// Width growth with arc length [m/m]. Default 0.04 (EDRF).
    pub b: f64,
    /// Width growth with mean |curvature| [m]. Default 1.0 (EDRF).
    pub k: f64,
    /// Initial width [m]. Default 0.5 (EDRF).
    pub c: f64,
    /// Velocity-variant width gain [s]. Default 0.05 (our choice; MC-Risk gives no value).
    pub k_v: f64,
    /// Lower bound on sigma [m]. Default 0.1 (EDRF code).
    pub sigma_min: f64,
    /// Upper bound on sigma [m]. Default 4.0 (about one lane).
    pub sigma_max: f64,
    /// Virtual-mass fit `alpha` [-]. Default 1.566e-14 (Wang et al. 2015).
    pub alpha: f64,
    /// Virtual-mass fit `beta` [-]. Default 6.687 (Wang et al. 2015).
    pub beta: f64,
    /// Virtual-mass fit `gamma` [-]. Default 0.3345 (Wang et al. 2015).
    pub gamma: f64,
    /// Unit of speed inside the virtual-mass fit. Default kmh (the fit's own unit).
    pub speed_unit: SpeedUnit,
    /// Vehicle mass m_v per class [kg]. Default car 1500, truck 8000, bus 12000, motorcycle 250,
    /// bicycle 90, pedestrian 70 (public EDRF re-implementation).
    pub mass: PerClass,
    /// Type factor T per class [-]. Default car 1.0, truck 1.5, bus 1.5, motorcycle 1.0,
    /// bicycle 1.0, pedestrian 1.0 (public EDRF re-implementations).
    pub type_factor: PerClass,
    /// The Gaussian cross-section is truncated beyond this many sigmas [-]. Default 5.3
    /// (exp(-5.3^2/2) < 1e-6 of the ridge height): makes rasterisation local and fast.
    pub cutoff_sigmas: f64,
}

impl Default for MafParams {
    fn default() -> Self {
        Self {
            q: 1e-4,
            b: 0.04,
            k: 1.0,
            c: 0.5,
            k_v: 0.05,
            sigma_min: 0.1,
            sigma_max: 4.0,
            alpha: 1.566e-14,
            beta: 6.687,
            gamma: 0.3345,
            speed_unit: SpeedUnit::Kmh,
            mass: PerClass {
                car: 1500.0,
                truck: 8000.0,
                bus: 12000.0,
                motorcycle: 250.0,
                bicycle: 90.0,
                pedestrian: 70.0,
            },
            type_factor: PerClass { car: 1.0, truck: 1.5, bus: 1.5, motorcycle: 1.0, bicycle: 1.0, pedestrian: 1.0 },
            cutoff_sigmas: 5.3,
        }
    }
}

impl MafParams {
    fn validate(&self, c: &Check) -> Result<(), InputError> {
        c.within("q", self.q, 1e-12, 1.0, "a height attenuation [1/m^2]")?;
        c.within("b", self.b, 0.0, 10.0, "a width growth [m/m]")?;
        c.within("k", self.k, 0.0, 100.0, "a curvature gain [m]")?;
        c.within("c", self.c, 1e-3, 20.0, "an initial width [m]")?;
        c.within("k_v", self.k_v, 0.0, 10.0, "a velocity gain [s]")?;
        c.within("sigma_min", self.sigma_min, 1e-3, 50.0, "a width [m]")?;
        c.within("sigma_max", self.sigma_max, 1e-3, 50.0, "a width [m]")?;
        c.require(self.sigma_min <= self.sigma_max, "sigma_min", "expected sigma_min <= sigma_max")?;
        c.within("alpha", self.alpha, 0.0, 1.0, "a fit constant")?;
        c.within("beta", self.beta, 0.0, 20.0, "a fit exponent")?;
        c.within("gamma", self.gamma, 0.0, 1e3, "a fit constant")?;
        c.within("cutoff_sigmas", self.cutoff_sigmas, 0.5, 20.0, "a truncation in sigmas")?;
        self.mass.validate(c, "mass")?;
        self.type_factor.validate(c, "type_factor")
    }
}

/// Shape of the VRF kernel for one VRU class.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VrfShape {
    /// Longitudinal base extent gamma_v [m].
    pub gamma_v: f64,
    /// Lateral base extent delta_v [m]; must be below gamma_v.
    pub delta_v: f64,
}

/// Vulnerable-road-user field (VRF).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VrfParams {
    /// Peak height H [-]. Default 150 (about a car's MAF peak at 9 m/s; our choice).
    pub h: f64,
    /// Pedestrian kernel [m]. Default gamma_v 1.0, delta_v 0.8 (our choice).
    pub pedestrian: VrfShape,
    /// Bicycle kernel [m]. Default gamma_v 1.5, delta_v 0.6 (our choice).
    pub bicycle: VrfShape,
    /// Longitudinal growth with |v_par| [s]. Default 1.0 (our choice).
    pub k_pl: f64,
    /// Lateral growth with |v_perp| [s]. Default 0.3 (our choice).
    pub k_pw: f64,
    /// Forward shift of the centre per |v_par| [s]. Default 0.5 (our choice).
    pub lambda_f: f64,
}

impl Default for VrfParams {
    fn default() -> Self {
        Self {
            h: 150.0,
            pedestrian: VrfShape { gamma_v: 1.0, delta_v: 0.8 },
            bicycle: VrfShape { gamma_v: 1.5, delta_v: 0.6 },
            k_pl: 1.0,
            k_pw: 0.3,
            lambda_f: 0.5,
        }
    }
}

impl VrfParams {
    fn validate(&self, c: &Check) -> Result<(), InputError> {
        c.within("h", self.h, 1e-6, 1e6, "a peak height")?;
        for (name, s) in [("pedestrian", self.pedestrian), ("bicycle", self.bicycle)] {
            c.within(&format!("{name}.gamma_v"), s.gamma_v, 1e-3, 50.0, "an extent [m]")?;
            c.within(&format!("{name}.delta_v"), s.delta_v, 1e-3, 50.0, "an extent [m]")?;
            if s.gamma_v <= s.delta_v {
                return Err(c.error(
                    &format!("{name}.gamma_v"),
                    format!(
                        "expected gamma_v > delta_v (forward extent wider than sideways), found {} <= {}",
                        s.gamma_v, s.delta_v
                    ),
                ));
            }
        }
        c.within("k_pl", self.k_pl, 0.0, 10.0, "a growth [s]")?;
        c.within("k_pw", self.k_pw, 0.0, 10.0, "a growth [s]")?;
        c.within("lambda_f", self.lambda_f, 0.0, 10.0, "a shift [s]")
    }
}

/// Road penalty field (RPF).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RpfParams {
    /// Penalty outside the drivable area [-]. Default 150 (our choice).
    pub lambda_off: f64,
    /// Height on opposite-direction lane centerlines [-]. Default 75 (our choice).
    pub lambda_opp: f64,
    /// Height on same-direction lane centerlines [-]. Default 30 (our choice; ratio lane/obstacle
    /// after Wolf & Burdick).
    pub lambda_same: f64,
    /// Spread around same-direction centerlines [m]. Default 0.6 (our choice).
    pub sigma_same: f64,
    /// Spread around opposite-direction centerlines [m]. Default 0.9 (our choice).
    pub sigma_opp: f64,
    /// Lane terms are truncated beyond this many sigmas [-]. Default 5.3 (below 1e-6 of the peak).
    pub cutoff_sigmas: f64,
}

impl Default for RpfParams {
    fn default() -> Self {
        Self {
            lambda_off: 150.0,
            lambda_opp: 75.0,
            lambda_same: 30.0,
            sigma_same: 0.6,
            sigma_opp: 0.9,
            cutoff_sigmas: 5.3,
        }
    }
}

impl RpfParams {
    fn validate(&self, c: &Check) -> Result<(), InputError> {
        c.within("lambda_off", self.lambda_off, 0.0, 1e6, "a penalty")?;
        c.within("lambda_opp", self.lambda_opp, 0.0, 1e6, "a height")?;
        c.within("lambda_same", self.lambda_same, 0.0, 1e6, "a height")?;
        c.within("sigma_same", self.sigma_same, 1e-3, 50.0, "a spread [m]")?;
        c.within("sigma_opp", self.sigma_opp, 1e-3, 50.0, "a spread [m]")?;
        c.within("cutoff_sigmas", self.cutoff_sigmas, 0.5, 20.0, "a truncation in sigmas")
    }
}

/// The paper's ablations. All `false` is the full method.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Ablation {
    /// Without velocity-variant width: k_v is taken as 0. Default false.
    pub no_velocity_width: bool,
    /// Without VRF: VRUs get an MAF like motorized agents. Default false.
    pub no_vrf: bool,
    /// Without RPF: the road term is left out. Default false.
    pub no_rpf: bool,
}
