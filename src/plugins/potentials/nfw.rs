//! A Navarro-Frenk-White (1997) halo: `rho = M_s / (4 pi r (r + r_s)^2)`,
//! `phi = -G M_s ln(1 + r/r_s) / r`, enclosed mass `M_s [ln(1 + q) - q / (1 + q)]`, `q = r/r_s`:
//! the dark-matter halo of cosmological simulations (SWIFT's `nfw` potential). `M_s` is
//! `4 pi rho_0 r_s^3`: a halo of virial mass `M_200` and concentration `c` has
//! `M_s = M_200 / (ln(1 + c) - c / (1 + c))`.
//!
//! Near the centre the two terms of the enclosed mass cancel, so below `q = 1e-3` both it and
//! `ln(1 + q)/q` are their series (to `q^4`, within `2e-16` there).
//!
//! `physics: [Nfw(mass: 1.0, scale_radius: 0.2)]`; the step stays below `timestep` times the
//! circular orbit's `1/Omega` at `max(r, r_s/10)`.

use super::{Law, offset, orbital_time, radial};
use crate::dim::Vector;
use crate::plugins::PhysicsSettings;
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Nfw {
    /// `M_s = 4 pi rho_0 r_s^3`.
    pub mass: f64,
    /// The scale radius `r_s`.
    pub scale_radius: f64,
    /// One entry per dimension (default the origin).
    #[serde(default)]
    pub centre: Vec<f64>,
    /// The step's fraction of the dynamical time (default the integrator's `acceleration`).
    #[serde(default)]
    pub timestep: Option<f64>,
}

/// `(ln(1 + q) / q, [ln(1 + q) - q/(1 + q)] / q^2)`.
fn shape(q: f64) -> (f64, f64) {
    if q < 1e-3 {
        (
            1.0 - q / 2.0 + q * q / 3.0 - q * q * q / 4.0 + q * q * q * q / 5.0,
            0.5 - 2.0 * q / 3.0 + 0.75 * q * q - 0.8 * q * q * q + 5.0 / 6.0 * q * q * q * q,
        )
    } else {
        let l = q.ln_1p();
        (l / q, (l - q / (1.0 + q)) / (q * q))
    }
}

impl Nfw {
    fn pull(&self, r: f64, g: f64) -> f64 {
        let rs = self.scale_radius;
        g * self.mass * shape(r / rs).1 / (rs * rs)
    }
}

impl Law for Nfw {
    const NAME: &'static str = "NFW halo";

    fn field<V: Vector>(&self, x: V, g: f64) -> (V, f64) {
        let rs = self.scale_radius;
        radial(offset(x, &self.centre), |r| {
            (self.pull(r, g), -g * self.mass * shape(r / rs).0 / rs)
        })
    }

    fn dynamical_time<V: Vector>(&self, x: V, g: f64) -> f64 {
        let r = offset(x, &self.centre).norm2().sqrt();
        orbital_time(r, 0.1 * self.scale_radius, |r| self.pull(r, g))
    }

    fn timestep(&self) -> Option<f64> {
        self.timestep
    }
}

impl PhysicsSettings for Nfw {
    fn problems(&self) -> Vec<(&'static str, String)> {
        super::problems(
            &[("mass", self.mass), ("scale_radius", self.scale_radius)],
            &self.centre,
            self.timestep,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plugins::potentials::orbits::{
        closes_after_ten_circular_orbits, drift, is_the_gradient,
    };
    use glam::DVec3;

    fn halo() -> Nfw {
        Nfw {
            mass: 5.0,
            scale_radius: 0.4,
            centre: vec![],
            timestep: None,
        }
    }

    #[test]
    fn the_series_meets_the_closed_form_and_the_pull_is_the_enclosed_mass() {
        let (below, above) = (shape(1e-3 * (1.0 - 1e-12)), shape(1e-3));
        assert!((below.0 - above.0).abs() < 1e-14 && (below.1 - above.1).abs() < 1e-11);
        let h = halo();
        for r in [1e-5, 3e-4, 0.1, 0.4, 3.0, 100.0] {
            let x = DVec3::new(r, 0.0, 0.0);
            let q: f64 = r / 0.4;
            let enclosed = 5.0 * (q.ln_1p() - q / (1.0 + q));
            let (a, phi) = h.field(x, 2.0);
            if r > 1e-2 {
                assert!(
                    (a.x + 2.0 * enclosed / (r * r)).abs() < 1e-12 * a.length(),
                    "r = {r}"
                );
                assert!((phi + 2.0 * 5.0 * q.ln_1p() / r).abs() < 1e-13 * phi.abs());
            }
            assert!(a.x < 0.0 && a.x.is_finite() && phi.is_finite());
            is_the_gradient(&h, x + DVec3::new(0.0, 0.002, 0.0));
        }
        // The centre: phi -> -G M_s / r_s, no pull.
        assert_eq!(h.field(DVec3::ZERO, 2.0), (DVec3::ZERO, -2.0 * 5.0 / 0.4));
    }

    #[test]
    fn orbits_keep_their_energy_and_angular_momentum() {
        let h = halo();
        let r = 0.8;
        let vc = (r * h.pull(r, 1.0)).sqrt();
        closes_after_ten_circular_orbits(&h, DVec3::new(r, 0.0, 0.0), DVec3::new(0.0, vc, 0.0));
        let (de, dl, _) = drift(
            &h,
            DVec3::new(r, 0.0, 0.0),
            DVec3::new(0.0, 0.5 * vc, 0.5 * vc),
            1e-3,
            60_000,
        );
        assert!(de < 1e-6 && dl < 1e-12, "eccentric: {de} {dl}");
    }
}
