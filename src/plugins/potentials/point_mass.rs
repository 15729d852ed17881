//! A fixed, softened point mass: `phi = G M phi_s(r, eps)`, `a = -G M K(r, eps) (x - c)`, with
//! the cubic-spline softening of the point masses and of self-gravity
//! ([`crate::gravity::softening`]: Newtonian, `-G M / r`, beyond `2 eps`). Unlike a
//! `gravity.point_masses` body it never moves, accretes nothing and is not pulled back: the
//! field of a star or black hole much heavier than the gas (Phantom's `iexternalforce = 1`,
//! SWIFT's `point-mass` potential).
//!
//! `physics: [PointMass(mass: 1.0, centre: [0.0, 0.0], softening: 0.01)]`; the step stays below
//! `timestep` times `sqrt(max(r, eps)^3 / (G M))`.

use super::{Law, offset, orbital_time};
use crate::dim::Vector;
use crate::gravity::softening::softened;
use crate::plugins::PhysicsSettings;
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PointMassPotential {
    pub mass: f64,
    /// One entry per dimension (default the origin).
    #[serde(default)]
    pub centre: Vec<f64>,
    /// Softening length `eps` (Newtonian beyond `2 eps`).
    pub softening: f64,
    /// The step's fraction of the dynamical time (default the integrator's `acceleration`).
    #[serde(default)]
    pub timestep: Option<f64>,
}

impl Law for PointMassPotential {
    const NAME: &'static str = "point-mass potential";

    fn field<V: Vector>(&self, x: V, g: f64) -> (V, f64) {
        let d = offset(x, &self.centre);
        let (k, f) = softened(d.norm2().sqrt(), self.softening);
        (d * (-g * self.mass * k), g * self.mass * f)
    }

    fn dynamical_time<V: Vector>(&self, x: V, g: f64) -> f64 {
        let r = offset(x, &self.centre).norm2().sqrt();
        orbital_time(r, self.softening, |r| g * self.mass / (r * r))
    }

    fn timestep(&self) -> Option<f64> {
        self.timestep
    }
}

impl PhysicsSettings for PointMassPotential {
    fn problems(&self) -> Vec<(&'static str, String)> {
        super::problems(
            &[("mass", self.mass), ("softening", self.softening)],
            &self.centre,
            self.timestep,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plugins::potentials::orbits::{drift, is_the_gradient};
    use glam::DVec3;
    use std::f64::consts::PI;

    fn sun() -> PointMassPotential {
        PointMassPotential {
            mass: 2.0,
            centre: vec![0.1, -0.2, 0.0],
            softening: 0.01,
            timestep: None,
        }
    }

    #[test]
    fn newtonian_beyond_the_softening() {
        let p = sun();
        let x = DVec3::new(1.1, 0.8, 0.3);
        let d = x - DVec3::new(0.1, -0.2, 0.0);
        let (a, phi) = p.field(x, 3.0);
        let r = d.length();
        assert!((a + d * (6.0 / (r * r * r))).length() < 1e-14);
        assert!((phi + 6.0 / r).abs() < 1e-14);
        is_the_gradient(&p, DVec3::new(0.113, -0.195, 0.004));
        is_the_gradient(&p, x);
        assert!((p.dynamical_time(x, 3.0) - (r * r * r / 6.0).sqrt()).abs() < 1e-14);
    }

    #[test]
    fn a_kepler_orbit_closes_and_keeps_its_energy_and_angular_momentum() {
        // e = 0.5, a = 1, G M = 2: period 2 pi sqrt(a^3 / GM), started at pericentre.
        let p = PointMassPotential {
            centre: vec![],
            ..sun()
        };
        let (a, e, gm) = (1.0, 0.5, 2.0f64);
        let rp = a * (1.0 - e);
        let vp = (gm / a * (1.0 + e) / (1.0 - e)).sqrt();
        let period = 2.0 * PI * (a * a * a / gm).sqrt();
        let steps = 10 * 20_000;
        let x0 = DVec3::new(rp, 0.0, 0.0);
        // G M = 2: the mass 2 at G = 1, as `drift` takes it.
        let v0 = DVec3::new(0.0, vp, 0.0);
        let (de, dl, x) = drift(&p, x0, v0, 10.0 * period / steps as f64, steps);
        assert!(de < 1e-6, "energy drift {de}");
        assert!(dl < 1e-12, "angular momentum drift {dl}");
        assert!((x - x0).length() < 1e-3, "after ten periods at {x}");
    }

    #[test]
    fn bad_settings_are_named() {
        let p = PointMassPotential {
            mass: -1.0,
            softening: 0.0,
            centre: vec![f64::NAN],
            timestep: Some(0.0),
        };
        let fields: Vec<&str> = p.problems().iter().map(|e| e.0).collect();
        assert_eq!(fields, vec!["mass", "softening", "centre", "timestep"]);
        assert!(sun().problems().is_empty());
    }
}
