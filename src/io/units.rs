//! The units a scenario's numbers are in, for the outputs' metadata only: nebula integrates
//! the numbers as they are (choose `gravity.constant` to match), and writes the units into
//! the HDF5 snapshots as SWIFT does (the `Units` group and every dataset's conversion factor
//! and exponents), so that swiftsimio and yt attach them. A scenario without `units` is
//! dimensionless, and its snapshots say so (every exponent 0, the unit system named
//! "dimensionless") instead of claiming cgs.

use serde::{Deserialize, Serialize};

/// A unit system: presets, or the cgs values of the units of length, mass and time.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Units {
    /// Centimetre, gram, second.
    Cgs,
    /// Metre, kilogram, second.
    Si,
    /// Kiloparsec, 1e10 solar masses, kpc / (km/s) (about 0.978 Gyr): velocities in km/s, as
    /// in GADGET and SWIFT's galaxy examples.
    Galactic,
    /// Astronomical unit, solar mass, Julian year.
    Solar,
    Custom {
        length_cm: f64,
        mass_g: f64,
        time_s: f64,
    },
}

const PARSEC_CM: f64 = 3.085_677_581_491_367e18;
const SOLAR_MASS_G: f64 = 1.988_41e33;

impl Units {
    /// `(mass in g, length in cm, time in s)` of one unit.
    pub fn cgs(&self) -> (f64, f64, f64) {
        match *self {
            Units::Cgs => (1.0, 1.0, 1.0),
            Units::Si => (1e3, 1e2, 1.0),
            Units::Galactic => (1e10 * SOLAR_MASS_G, 1e3 * PARSEC_CM, 1e3 * PARSEC_CM / 1e5),
            Units::Solar => (SOLAR_MASS_G, 1.495_978_707e13, 3.155_76e7),
            Units::Custom {
                length_cm,
                mass_g,
                time_s,
            } => (mass_g, length_cm, time_s),
        }
    }

    /// The name written beside the values.
    pub fn name(&self) -> &'static str {
        match self {
            Units::Cgs => "cgs",
            Units::Si => "SI",
            Units::Galactic => "galactic (kpc, 1e10 Msun, kpc/(km/s))",
            Units::Solar => "solar (AU, Msun, yr)",
            Units::Custom { .. } => "custom",
        }
    }

    /// Problems with the values: each must be a positive, finite number.
    pub fn problems(&self) -> Vec<(&'static str, String)> {
        let Units::Custom {
            length_cm,
            mass_g,
            time_s,
        } = *self
        else {
            return Vec::new();
        };
        [
            ("length_cm", length_cm),
            ("mass_g", mass_g),
            ("time_s", time_s),
        ]
        .into_iter()
        .filter(|(_, v)| !(v.is_finite() && *v > 0.0))
        .map(|(k, v)| (k, format!("{k} must be a positive number, got {v}")))
        .collect()
    }

    /// A quantity's factor to cgs and its expression, for the exponents of mass, length and
    /// time.
    pub fn conversion(&self, (m, l, t): (f64, f64, f64)) -> (f64, String) {
        let (um, ul, ut) = self.cgs();
        let factor = um.powf(m) * ul.powf(l) * ut.powf(t);
        let mut parts = Vec::new();
        for (unit, e) in [("g", m), ("cm", l), ("s", t)] {
            if e == 1.0 {
                parts.push(unit.to_string());
            } else if e != 0.0 {
                parts.push(format!("{unit}^{e}"));
            }
        }
        let text = if parts.is_empty() {
            "[ - ] ".to_string()
        } else {
            format!("[ {} ] ", parts.join(" "))
        };
        (factor, text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_and_conversions() {
        let (m, l, t) = Units::Galactic.cgs();
        // The velocity unit is 1 km/s.
        assert!((l / t - 1e5).abs() < 1e-9);
        assert!((m / 1.98841e43 - 1.0).abs() < 1e-12);
        let (f, text) = Units::Galactic.conversion((1.0, -3.0, 0.0));
        assert!((f / (m / l.powi(3)) - 1.0).abs() < 1e-12);
        assert_eq!(text, "[ g cm^-3 ] ");
        assert_eq!(
            Units::Si.conversion((0.0, 1.0, -1.0)),
            (100.0, "[ cm s^-1 ] ".into())
        );
        assert_eq!(Units::Cgs.conversion((0.0, 0.0, 0.0)).1, "[ - ] ");
        let bad = Units::Custom {
            length_cm: 0.0,
            mass_g: 1.0,
            time_s: f64::NAN,
        };
        assert_eq!(bad.problems().len(), 2);
        let read: Units = ron::from_str("Custom(length_cm: 1e5, mass_g: 1, time_s: 2)").unwrap();
        assert_eq!(read.cgs(), (1.0, 1e5, 2.0));
    }
}
