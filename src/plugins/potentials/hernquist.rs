//! A Hernquist (1990) sphere: `phi = -G M / (r + a)`, `a = -G M (x - c) / (r (r + a)^2)`,
//! enclosed mass `M r^2 / (r + a)^2`: a bulge or an elliptical galaxy, and the usual stand-in
//! for a halo of finite mass (SWIFT's `hernquist` potential).
//!
//! `physics: [Hernquist(mass: 1.0, scale_radius: 0.1)]`; the step stays below `timestep`
//! times the circular orbit's `1/Omega` at `max(r, a)`.

use super::{Law, offset, orbital_time, radial};
use crate::dim::Vector;
use crate::plugins::PhysicsSettings;
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Hernquist {
    pub mass: f64,
    /// The scale radius `a`.
    pub scale_radius: f64,
    /// One entry per dimension (default the origin).
    #[serde(default)]
    pub centre: Vec<f64>,
    /// The step's fraction of the dynamical time (default the integrator's `acceleration`).
    #[serde(default)]
    pub timestep: Option<f64>,
}

impl Hernquist {
    fn pull(&self, r: f64, g: f64) -> f64 {
        let s = r + self.scale_radius;
        g * self.mass / (s * s)
    }
}

impl Law for Hernquist {
    const NAME: &'static str = "Hernquist sphere";

    fn field<V: Vector>(&self, x: V, g: f64) -> (V, f64) {
        radial(offset(x, &self.centre), |r| {
            (self.pull(r, g), -g * self.mass / (r + self.scale_radius))
        })
    }

    fn dynamical_time<V: Vector>(&self, x: V, g: f64) -> f64 {
        let r = offset(x, &self.centre).norm2().sqrt();
        orbital_time(r, self.scale_radius, |r| self.pull(r, g))
    }

    fn timestep(&self) -> Option<f64> {
        self.timestep
    }
}

impl PhysicsSettings for Hernquist {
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

    fn bulge() -> Hernquist {
        Hernquist {
            mass: 3.0,
            scale_radius: 0.5,
            centre: vec![0.0, 0.0, 0.1],
            timestep: None,
        }
    }

    #[test]
    fn the_pull_is_that_of_the_enclosed_mass() {
        let b = bulge();
        for r in [0.01, 0.5, 2.0, 50.0] {
            let x = DVec3::new(0.0, r, 0.1);
            let (a, phi) = b.field(x, 2.0);
            let enclosed = 3.0 * r * r / ((r + 0.5) * (r + 0.5));
            assert!((a.length() - 2.0 * enclosed / (r * r)).abs() < 1e-13 * a.length());
            assert!((phi + 6.0 / (r + 0.5)).abs() < 1e-14);
            is_the_gradient(&b, x + DVec3::new(0.003, 0.0, 0.0));
        }
    }

    #[test]
    fn a_circular_orbit_comes_back_after_ten_periods() {
        let b = Hernquist {
            centre: vec![],
            ..bulge()
        };
        let r = 1.0;
        let vc = (r * b.pull(r, 1.0)).sqrt();
        closes_after_ten_circular_orbits(&b, DVec3::new(0.0, r, 0.0), DVec3::new(-vc, 0.0, 0.0));
        let (de, dl, _) = drift(
            &b,
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 0.8, 0.4),
            1e-3,
            60_000,
        );
        assert!(de < 1e-6 && dl < 1e-12, "eccentric: {de} {dl}");
    }
}
