//! The SPH scheme's settings, the scenario's `hydro` section and its equation of state:
//! each read by the systems as a resource.

use super::eos::Eos;
use crate::kernel::KernelKind;
use crate::problem::{Path, Problem, non_negative, num, positive};
use bevy_ecs::prelude::Resource;
use serde::{Deserialize, Serialize};

/// The equation of state of the run ([`crate::hydro::eos`]), and the ideal gas's `gamma`
/// (which the conduction's energy diffusion reads).
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct EquationOfState {
    pub gamma: f64,
    pub law: Eos,
}

impl EquationOfState {
    /// The law `eos`, or the ideal gas of `gamma` when none is given.
    pub fn new(gamma: f64, eos: Option<Eos>) -> Self {
        EquationOfState {
            gamma,
            law: eos.unwrap_or(Eos::IdealGas { gamma }),
        }
    }
}

impl Default for EquationOfState {
    fn default() -> Self {
        EquationOfState {
            gamma: default_gamma(),
            law: Eos::IdealGas {
                gamma: default_gamma(),
            },
        }
    }
}

pub fn default_gamma() -> f64 {
    1.4
}

/// The SPH scheme: kernel, smoothing lengths, pressure-force form and viscosity.
#[derive(Resource, Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Hydro {
    pub kernel: KernelKind,
    /// `h = eta (m / rho)^(1/D)` for the cubic spline; another kernel scales it to its own
    /// neighbour number ([`Hydro::kernel_eta`]).
    pub eta: f64,
    pub h_tolerance: f64,
    pub neighbour_margin: f64,
    /// Include the grad-h (`Omega`) terms in the pressure force and the `p dV` work, as
    /// Gadget-2, Phantom and SWIFT do; `false` gives the paper's equations literally.
    pub grad_h: bool,
    pub viscosity: Viscosity,
    /// Artificial conductivity in the energy equation (Price 2008); off unless given.
    pub conductivity: Option<Conductivity>,
    /// Stop the run when a smoothing length does not converge or is held at the 0.5-2x bound
    /// of one evaluation (otherwise counted and reported).
    pub h_strict: bool,
    /// Floors, off unless given: `u` is raised to `u_min` before the pressure is computed,
    /// the summed density to `rho_min`; every use is counted in the summary.
    pub u_min: Option<f64>,
    pub rho_min: Option<f64>,
}

impl Hydro {
    /// The `eta` of the kernel in use: `eta` times the kernel's scale.
    pub fn kernel_eta(&self) -> f64 {
        self.eta * self.kernel.eta_scale()
    }
}

impl Default for Hydro {
    fn default() -> Self {
        Hydro {
            kernel: KernelKind::CubicSpline,
            eta: 1.2,
            h_tolerance: 1e-4,
            neighbour_margin: 0.1,
            grad_h: true,
            viscosity: Viscosity::default(),
            conductivity: None,
            h_strict: false,
            u_min: None,
            rho_min: None,
        }
    }
}

/// The range of `hydro.eta` (in the cubic spline's units; another kernel scales it by its
/// `ETA_SCALE`): below 0.8 a particle has too few neighbours for a positive density
/// derivative and the forces go NaN (0.6 does at t = 0), above 3 the neighbour lists grow
/// past a thousand in 3D for no gain in accuracy.
pub const ETA_RANGE: (f64, f64) = (0.8, 3.0);

impl Hydro {
    /// What is wrong with the section at `at`: `eta` in [`ETA_RANGE`], positive tolerances and
    /// floors, a viscosity of non-negative strength and a time-dependent switch within it.
    pub fn problems(&self, at: &Path, out: &mut Vec<Problem>) {
        let (lo, hi) = ETA_RANGE;
        if !(lo..=hi).contains(&self.eta) {
            let scale = self.kernel.eta_scale();
            out.push(Problem {
                path: at.field("eta"),
                message: format!(
                    "eta must be in [{lo}, {hi}] (for the {} kernel, whose eta is scaled by {scale}: \
                     h from {:.3} to {:.3} (m/rho)^(1/D)), got {}",
                    self.kernel.name(),
                    lo * scale,
                    hi * scale,
                    num(self.eta)
                ),
            });
        }
        positive(
            out,
            at.field("h_tolerance"),
            "h_tolerance",
            self.h_tolerance,
        );
        non_negative(
            out,
            at.field("neighbour_margin"),
            "neighbour_margin",
            self.neighbour_margin,
        );
        if let Some(u) = self.u_min {
            positive(out, at.field("u_min"), "u_min", u);
        }
        if let Some(rho) = self.rho_min {
            positive(out, at.field("rho_min"), "rho_min", rho);
        }
        let v = at.field("viscosity");
        non_negative(out, v.field("alpha"), "alpha", self.viscosity.alpha);
        if let Some(beta) = self.viscosity.beta {
            non_negative(out, v.field("beta"), "beta", beta);
        }
        positive(out, v.field("epsilon"), "epsilon", self.viscosity.epsilon);
        if let Some((alpha_min, decay)) = self.viscosity.switch.time_dependent() {
            let alpha = self.viscosity.alpha;
            if alpha.is_nan() || alpha <= 0.0 {
                out.push(Problem {
                    path: v.field("alpha"),
                    message: format!(
                        "a time-dependent switch needs alpha > 0 (its full strength), got {}",
                        num(alpha)
                    ),
                });
            }
            let sw = v.field("switch");
            if !(alpha_min >= 0.0 && alpha_min <= alpha) {
                out.push(Problem {
                    path: sw.field("alpha_min"),
                    message: format!(
                        "alpha_min must be in [0, alpha = {}], got {}",
                        num(alpha),
                        num(alpha_min)
                    ),
                });
            }
            positive(out, sw.field("decay"), "decay", decay);
        }
        if let Some(c) = self.conductivity {
            non_negative(
                out,
                at.field("conductivity").field("alpha_u"),
                "alpha_u",
                c.alpha_u,
            );
        }
    }
}

/// The artificial viscosity ([`crate::hydro::viscosity`]), read through [`Hydro`].
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Viscosity {
    pub alpha: f64,
    /// The quadratic term's strength; left out, [`Viscosity::default_beta`] of the run's
    /// dimension, which loading a scenario writes in ([`Viscosity::resolve`]).
    #[serde(with = "number_or_none")]
    pub beta: Option<f64>,
    pub epsilon: f64,
    pub switch: SwitchKind,
}

impl Default for Viscosity {
    fn default() -> Self {
        Viscosity {
            alpha: 1.0,
            beta: None,
            epsilon: 0.01,
            switch: SwitchKind::Balsara,
        }
    }
}

impl Viscosity {
    /// `beta` left out: 2 in 3D (Monaghan's `beta = 2 alpha`, as Phantom), which brings the
    /// Sedov shell on a 32^3 lattice from 13.6% behind the similarity radius to 4.6%; the
    /// paper's 0.5 in 1D and 2D, where 2 gives no better shocks and 1.2x the wall heating of
    /// Noh's problem (BENCHMARKS.md, "The defaults on the measured front").
    pub fn default_beta(dimension: usize) -> f64 {
        if dimension == 3 { 2.0 } else { 0.5 }
    }

    /// `beta` of a run in `dimension` dimensions.
    pub fn beta(&self, dimension: usize) -> f64 {
        self.beta.unwrap_or_else(|| Self::default_beta(dimension))
    }

    /// Write the dimension's default into a `beta` left out, so that the resolved scenario
    /// records it.
    pub fn resolve(&mut self, dimension: usize) {
        self.beta = Some(self.beta(dimension));
    }
}

/// `beta` is written as a bare number (`beta: 2.0`), or left out.
mod number_or_none {
    use serde::de::{self, Deserializer, Visitor};
    use serde::ser::Serializer;
    use std::fmt;

    pub fn serialize<S: Serializer>(value: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
        match value {
            Some(x) => s.serialize_f64(*x),
            None => s.serialize_none(),
        }
    }

    struct Number;

    impl<'de> Visitor<'de> for Number {
        type Value = Option<f64>;

        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("a number")
        }
        fn visit_f64<E: de::Error>(self, x: f64) -> Result<Self::Value, E> {
            Ok(Some(x))
        }
        fn visit_i64<E: de::Error>(self, x: i64) -> Result<Self::Value, E> {
            Ok(Some(x as f64))
        }
        fn visit_u64<E: de::Error>(self, x: u64) -> Result<Self::Value, E> {
            Ok(Some(x as f64))
        }
        fn visit_none<E: de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
        fn visit_unit<E: de::Error>(self) -> Result<Self::Value, E> {
            Ok(None)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
        d.deserialize_any(Number)
    }
}

/// Which per-particle factor scales the viscosity ([`crate::hydro::switches`]): `alpha` and
/// `beta` of [`Viscosity`] are its full strength, each particle carries the fraction `f_i` of it.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum SwitchKind {
    /// `f_i` of Balsara (1995).
    #[default]
    Balsara,
    /// Constant viscosity, `f_i = 1`.
    None,
    /// Morris & Monaghan (1997): `alpha_i` decays to `alpha_min` over `h / (decay c)` and is
    /// driven up by compression, `f_i = alpha_i / alpha`.
    MorrisMonaghan {
        #[serde(default = "default_mm_alpha_min")]
        alpha_min: f64,
        #[serde(default = "default_decay")]
        decay: f64,
    },
    /// Cullen & Dehnen (2010): `alpha_i` jumps to the value the growth of compression
    /// (`-d(div v)/dt`, limited by their `R` and a Balsara-like shear factor) asks for and decays
    /// to it over `h / (decay c)`, `f_i = alpha_i / alpha` (times Balsara's factor with
    /// `balsara: true`).
    CullenDehnen {
        #[serde(default)]
        alpha_min: f64,
        #[serde(default = "default_decay")]
        decay: f64,
        /// Multiply `f_i` by Balsara's factor as well (as SPHENIX does).
        #[serde(default)]
        balsara: bool,
    },
}

fn default_mm_alpha_min() -> f64 {
    0.1
}

fn default_decay() -> f64 {
    0.1
}

impl SwitchKind {
    /// Whether the switch needs `div v` and `|curl v|` from the density pass.
    pub fn needs_velocity_derivatives(self) -> bool {
        self != SwitchKind::None
    }

    /// `(alpha_min, decay)` of a time-dependent switch.
    pub fn time_dependent(self) -> Option<(f64, f64)> {
        match self {
            SwitchKind::MorrisMonaghan { alpha_min, decay }
            | SwitchKind::CullenDehnen {
                alpha_min, decay, ..
            } => Some((alpha_min, decay)),
            SwitchKind::Balsara | SwitchKind::None => None,
        }
    }
}

/// Artificial conductivity ([`crate::hydro::conductivity`]):
/// `hydro.conductivity: Some((alpha_u: 1.0, signal: Velocity))`.
#[derive(Resource, Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Conductivity {
    #[serde(default = "default_alpha_u")]
    pub alpha_u: f64,
    #[serde(default)]
    pub signal: ConductionSignal,
}

fn default_alpha_u() -> f64 {
    1.0
}

/// The signal speed of the conduction between two particles.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum ConductionSignal {
    /// `|v_ij . x_ij| / r_ij` (Wadsley et al. 2008; Price et al. 2018 for self-gravitating gas:
    /// no conduction in hydrostatic equilibrium).
    #[default]
    Velocity,
    /// `sqrt(|p_i - p_j| / rhobar_ij)` (Price 2008).
    Pressure,
}
