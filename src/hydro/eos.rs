//! Equations of state: the pressure and sound speed of the gas at density `rho` and specific
//! internal energy `u`, and whether `u` is evolved at all.
//!
//! * `IdealGas(gamma)`: `p = (gamma - 1) rho u`, `c^2 = gamma p / rho` (the default, with the
//!   scenario's top-level `gamma`);
//! * `Isothermal(c_s)`: `p = c_s^2 rho`, `c = c_s` (Phantom's `ieos = 1`, SWIFT's isothermal);
//! * `Polytropic(k, gamma)`: `p = k rho^gamma`, `c^2 = gamma p / rho` (Phantom's `ieos = 3`
//!   with `gamma` free);
//! * `Barotropic(c_s, rho_crit, gamma)`: `p = c_s^2 rho [1 + (rho / rho_crit)^(gamma - 1)]`,
//!   `c^2 = dp/drho = c_s^2 [1 + gamma (rho / rho_crit)^(gamma - 1)]`: isothermal below
//!   `rho_crit`, adiabatic above, the collapse of a star-forming core (Bate, Bonnell & Price
//!   1995; Phantom's `ieos = 8`, SWIFT's `barotropic-gas`).
//!
//! Only the ideal gas carries an energy equation: with any other law `p` depends on `rho`
//! alone, the hydro force's `du/dt` is dropped ([`crate::systems::freeze_energy`]) and `u`
//! keeps its initial value. Such a gas exchanges energy with the bath that holds it at its
//! law, which nothing logs: its diagnostics' `e_int` stays constant and `e_tot` (and the run
//! report's energy drift) is not a conserved quantity. Conduction and cooling need `u`, and
//! are refused with such a law; of `verify`'s exact solutions only the Riemann problem of the
//! isothermal gas is solved ([`crate::exact::isothermal`]).
//!
//! A scenario names the law in `eos: Some(Isothermal(c_s: 1.0))`; without it the gas is
//! ideal with the top-level `gamma`, and `eos: Some(IdealGas(gamma: g))` is the same as
//! `gamma: g`. The regions' `pressure` sets `u = p / ((gamma - 1) rho)` as for the ideal gas
//! (a law of the density ignores it).

use serde::{Deserialize, Serialize};

/// `eos:` in a scenario.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Eos {
    IdealGas {
        gamma: f64,
    },
    Isothermal {
        c_s: f64,
    },
    Polytropic {
        k: f64,
        gamma: f64,
    },
    Barotropic {
        c_s: f64,
        rho_crit: f64,
        #[serde(default = "barotropic_gamma")]
        gamma: f64,
    },
}

fn barotropic_gamma() -> f64 {
    1.4
}

impl Eos {
    /// `(p, c)` at density `rho` and specific internal energy `u`.
    #[inline(always)]
    pub fn pressure(&self, rho: f64, u: f64) -> (f64, f64) {
        match *self {
            Eos::IdealGas { gamma } => {
                let p = (gamma - 1.0) * rho * u;
                (p, (gamma * p / rho).sqrt())
            }
            Eos::Isothermal { c_s } => (c_s * c_s * rho, c_s),
            Eos::Polytropic { k, gamma } => {
                let p = k * rho.powf(gamma);
                (p, (gamma * p / rho).sqrt())
            }
            Eos::Barotropic {
                c_s,
                rho_crit,
                gamma,
            } => {
                let s = (rho / rho_crit).powf(gamma - 1.0);
                (c_s * c_s * rho * (1.0 + s), c_s * (1.0 + gamma * s).sqrt())
            }
        }
    }

    /// Whether `u` follows the energy equation (only for the ideal gas).
    pub fn evolves_energy(&self) -> bool {
        matches!(self, Eos::IdealGas { .. })
    }

    /// The law's name as a scenario writes it.
    pub fn name(&self) -> &'static str {
        match self {
            Eos::IdealGas { .. } => "IdealGas",
            Eos::Isothermal { .. } => "Isothermal",
            Eos::Polytropic { .. } => "Polytropic",
            Eos::Barotropic { .. } => "Barotropic",
        }
    }

    /// What is wrong with the law's constants: `(field, message)` pairs.
    pub fn problems(&self) -> Vec<(&'static str, String)> {
        let positive = |field: &'static str, v: f64| {
            (!(v.is_finite() && v > 0.0)).then(|| (field, format!("{field} must be > 0, got {v}")))
        };
        let index = |v: f64| {
            (!(v.is_finite() && v > 1.0)).then(|| ("gamma", format!("gamma must be > 1, got {v}")))
        };
        match *self {
            Eos::IdealGas { gamma } => vec![index(gamma)],
            Eos::Isothermal { c_s } => vec![positive("c_s", c_s)],
            Eos::Polytropic { k, gamma } => vec![positive("k", k), index(gamma)],
            Eos::Barotropic {
                c_s,
                rho_crit,
                gamma,
            } => vec![
                positive("c_s", c_s),
                positive("rho_crit", rho_crit),
                index(gamma),
            ],
        }
        .into_iter()
        .flatten()
        .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// `c^2 = dp/drho` at fixed entropy: for the laws of `rho` alone, the derivative itself.
    fn sound_speed_is_the_slope(eos: Eos, rho: f64) {
        let e = 1e-6 * rho;
        let slope = (eos.pressure(rho + e, 1.0).0 - eos.pressure(rho - e, 1.0).0) / (2.0 * e);
        let c = eos.pressure(rho, 1.0).1;
        assert_relative_eq!(c * c, slope, max_relative = 1e-8);
    }

    #[test]
    fn the_ideal_gas_is_the_paper_s() {
        let (p, c) = Eos::IdealGas { gamma: 1.4 }.pressure(2.0, 3.0);
        assert_eq!(p, (1.4 - 1.0) * 2.0 * 3.0);
        assert_eq!(c, (1.4 * p / 2.0f64).sqrt());
        assert!(Eos::IdealGas { gamma: 1.4 }.evolves_energy());
    }

    #[test]
    fn laws_of_the_density_alone() {
        let iso = Eos::Isothermal { c_s: 0.5 };
        assert_eq!(iso.pressure(4.0, 123.0), (1.0, 0.5));
        let poly = Eos::Polytropic {
            k: 2.0,
            gamma: 5.0 / 3.0,
        };
        assert_relative_eq!(poly.pressure(8.0, 0.0).0, 2.0 * 32.0, max_relative = 1e-14);
        let baro = Eos::Barotropic {
            c_s: 0.2,
            rho_crit: 1e-3,
            gamma: 1.4,
        };
        // Isothermal far below rho_crit, p ~ rho^gamma far above.
        assert_relative_eq!(
            baro.pressure(1e-15, 0.0).0,
            0.04 * 1e-15,
            max_relative = 1e-4
        );
        let (hi, lo) = (baro.pressure(1e9, 0.0).0, baro.pressure(1e8, 0.0).0);
        assert_relative_eq!(hi / lo, 10f64.powf(1.4), max_relative = 1e-4);
        for (eos, rho) in [
            (iso, 3.0),
            (poly, 0.7),
            (baro, 1e-4),
            (baro, 1e-3),
            (baro, 0.1),
        ] {
            sound_speed_is_the_slope(eos, rho);
            assert!(!eos.evolves_energy());
        }
    }

    #[test]
    fn bad_constants_are_named() {
        let fields = |e: Eos| e.problems().iter().map(|p| p.0).collect::<Vec<_>>();
        assert_eq!(fields(Eos::IdealGas { gamma: 1.0 }), vec!["gamma"]);
        assert_eq!(fields(Eos::Isothermal { c_s: -1.0 }), vec!["c_s"]);
        let bad = Eos::Barotropic {
            c_s: 1.0,
            rho_crit: 0.0,
            gamma: f64::NAN,
        };
        assert_eq!(fields(bad), vec!["rho_crit", "gamma"]);
        assert!(Eos::Polytropic { k: 1.0, gamma: 2.0 }.problems().is_empty());
    }

    #[test]
    fn scenarios_spell_the_laws_as_struct_variants() {
        let e: Eos = ron::from_str("Barotropic(c_s: 0.2, rho_crit: 1e-14)").unwrap();
        assert_eq!(
            e,
            Eos::Barotropic {
                c_s: 0.2,
                rho_crit: 1e-14,
                gamma: 1.4
            }
        );
        assert!(ron::from_str::<Eos>("Isothermal(c: 1.0)").is_err());
    }
}
