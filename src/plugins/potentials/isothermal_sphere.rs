//! A singular isothermal sphere with a core: `phi = v^2/2 ln(r^2 + r_c^2)`,
//! `a = -v^2 (x - c) / (r^2 + r_c^2)`: a flat rotation curve, `v_circ -> v` for `r >> r_c`,
//! the dark halo of a disk galaxy to first order (SWIFT's `isothermal` potential, Phantom's
//! `iexternalforce` for a flat rotation curve). Its density is
//! `rho = v^2 (r^2 + 3 r_c^2) / (4 pi G (r^2 + r_c^2)^2)`, so `G` does not enter the field.
//!
//! `physics: [IsothermalSphere(velocity: 1.0, core_radius: 0.1)]`; the step stays below
//! `timestep` times `sqrt(r^2 + r_c^2) / v` at `max(r, r_c)`.

use super::{Law, offset, orbital_time, radial};
use crate::dim::Vector;
use crate::plugins::PhysicsSettings;
use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct IsothermalSphere {
    /// The asymptotic circular velocity `v`.
    pub velocity: f64,
    /// The core radius `r_c` (> 0: the singular sphere has no finite step at its centre).
    pub core_radius: f64,
    /// One entry per dimension (default the origin).
    #[serde(default)]
    pub centre: Vec<f64>,
    /// The step's fraction of the dynamical time (default the integrator's `acceleration`).
    #[serde(default)]
    pub timestep: Option<f64>,
}

impl IsothermalSphere {
    fn pull(&self, r: f64) -> f64 {
        self.velocity * self.velocity * r / (r * r + self.core_radius * self.core_radius)
    }
}

impl Law for IsothermalSphere {
    const NAME: &'static str = "isothermal sphere";

    fn field<V: Vector>(&self, x: V, _g: f64) -> (V, f64) {
        let v2 = self.velocity * self.velocity;
        let rc2 = self.core_radius * self.core_radius;
        radial(offset(x, &self.centre), |r| {
            (self.pull(r), 0.5 * v2 * (r * r + rc2).ln())
        })
    }

    fn dynamical_time<V: Vector>(&self, x: V, _g: f64) -> f64 {
        let r = offset(x, &self.centre).norm2().sqrt();
        orbital_time(r, self.core_radius, |r| self.pull(r))
    }

    fn timestep(&self) -> Option<f64> {
        self.timestep
    }
}

impl PhysicsSettings for IsothermalSphere {
    fn problems(&self) -> Vec<(&'static str, String)> {
        super::problems(
            &[
                ("velocity", self.velocity),
                ("core_radius", self.core_radius),
            ],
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

    fn halo() -> IsothermalSphere {
        IsothermalSphere {
            velocity: 1.5,
            core_radius: 0.2,
            centre: vec![],
            timestep: None,
        }
    }

    #[test]
    fn the_rotation_curve_is_flat_outside_the_core() {
        let h = halo();
        for r in [0.05, 0.2, 1.0, 10.0] {
            let x = DVec3::new(r * 0.6, r * 0.8, 0.0);
            let (a, _) = h.field(x, 7.0);
            let vc = (a.length() * r).sqrt();
            let exact = 1.5 * r / (r * r + 0.04f64).sqrt();
            assert!((vc - exact).abs() < 1e-14, "r = {r}: {vc} against {exact}");
            is_the_gradient(&h, x + DVec3::new(0.0, 0.0, 0.01));
        }
    }

    #[test]
    fn a_circular_orbit_comes_back_after_ten_periods() {
        let h = halo();
        let r = 1.0;
        let vc = 1.5 * r / (r * r + 0.04f64).sqrt();
        closes_after_ten_circular_orbits(&h, DVec3::new(r, 0.0, 0.0), DVec3::new(0.0, vc, 0.0));
    }

    #[test]
    fn an_eccentric_orbit_keeps_its_energy_and_angular_momentum() {
        let h = halo();
        let (de, dl, _) = drift(
            &h,
            DVec3::new(1.0, 0.0, 0.2),
            DVec3::new(0.0, 0.6, 0.3),
            1e-4,
            600_000,
        );
        assert!(de < 1e-6 && dl < 1e-12, "{de} {dl}");
    }
}
