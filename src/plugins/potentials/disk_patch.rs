//! A patch of a self-gravitating isothermal disk (Spitzer 1942): surface density `Sigma`,
//! `rho = Sigma / (2 b) sech^2((z - z_0) / b)`, `a_z = -2 pi G Sigma tanh((z - z_0) / b)`,
//! `phi = 2 pi G Sigma b ln cosh((z - z_0) / b)`, along the run's last axis (`z` in 3D, `y` in
//! 2D, `x` in 1D); the other axes feel nothing. The vertical structure of a galactic disk in a
//! periodic box (SWIFT's `disc-patch` potential, Creasey et al. 2013).
//!
//! `physics: [DiskPatch(surface_density: 1.0, scale_height: 0.1)]`; the step stays below
//! `timestep` times `sqrt(max(|z - z_0|, b) / |a_z|)` (at the midplane the vertical
//! oscillation's `1/omega = sqrt(b / (2 pi G Sigma))`).

use super::Law;
use crate::dim::Vector;
use crate::plugins::PhysicsSettings;
use serde::{Deserialize, Serialize};
use std::f64::consts::{LN_2, PI};

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DiskPatch {
    /// `Sigma`.
    pub surface_density: f64,
    /// The scale height `b`.
    pub scale_height: f64,
    /// The midplane `z_0` on the last axis (default 0).
    #[serde(default)]
    pub midplane: f64,
    /// The step's fraction of the dynamical time (default the integrator's `acceleration`).
    #[serde(default)]
    pub timestep: Option<f64>,
}

/// `ln cosh y`, without overflow for large `|y|`.
fn ln_cosh(y: f64) -> f64 {
    let y = y.abs();
    y + (-2.0 * y).exp().ln_1p() - LN_2
}

impl DiskPatch {
    fn height<V: Vector>(&self, x: V) -> f64 {
        x.get(V::D - 1) - self.midplane
    }
}

impl Law for DiskPatch {
    const NAME: &'static str = "disk patch";

    fn field<V: Vector>(&self, x: V, g: f64) -> (V, f64) {
        let b = self.scale_height;
        let k = 2.0 * PI * g * self.surface_density;
        let y = self.height(x) / b;
        let mut a = V::ZERO;
        a.set(V::D - 1, -k * y.tanh());
        (a, k * b * ln_cosh(y))
    }

    fn dynamical_time<V: Vector>(&self, x: V, g: f64) -> f64 {
        let b = self.scale_height;
        let z = self.height(x).abs().max(b);
        (z / (2.0 * PI * g * self.surface_density * (z / b).tanh())).sqrt()
    }

    fn timestep(&self) -> Option<f64> {
        self.timestep
    }
}

impl PhysicsSettings for DiskPatch {
    fn problems(&self) -> Vec<(&'static str, String)> {
        let mut out = super::problems(
            &[
                ("surface_density", self.surface_density),
                ("scale_height", self.scale_height),
            ],
            &[],
            self.timestep,
        );
        if !self.midplane.is_finite() {
            out.push((
                "midplane",
                format!("midplane must be finite, got {}", self.midplane),
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plugins::potentials::orbits::{drift, is_the_gradient};
    use glam::{DVec2, DVec3};

    fn slab() -> DiskPatch {
        DiskPatch {
            surface_density: 2.0,
            scale_height: 0.1,
            midplane: 0.05,
            timestep: None,
        }
    }

    #[test]
    fn the_pull_is_vertical_and_saturates_at_two_pi_g_sigma() {
        let s = slab();
        let (a, phi) = s.field(DVec3::new(3.0, -1.0, 10.05), 1.5);
        assert_eq!((a.x, a.y), (0.0, 0.0));
        assert!((a.z + 2.0 * PI * 1.5 * 2.0).abs() < 1e-12);
        assert!((phi - 2.0 * PI * 1.5 * 2.0 * (10.0 - 0.1 * LN_2)).abs() < 1e-10);
        // In 2D the last axis is y.
        let (a2, _) = s.field(DVec2::new(0.0, 0.15), 1.0);
        assert!((a2.y + 2.0 * PI * 2.0 * 1f64.tanh()).abs() < 1e-14 && a2.x == 0.0);
        for z in [0.05, 0.06, 0.2, -0.4] {
            is_the_gradient(&s, DVec3::new(0.0, 0.0, z));
        }
        assert!((ln_cosh(0.3) - 0.3f64.cosh().ln()).abs() < 1e-16);
    }

    #[test]
    fn a_vertical_oscillation_keeps_its_energy_and_its_height() {
        let s = slab();
        let omega = (2.0 * PI * 2.0 / 0.1f64).sqrt();
        let (de, _, _) = drift(
            &s,
            DVec3::new(0.0, 0.0, 0.3),
            DVec3::ZERO,
            1e-3 / omega,
            200_000,
        );
        assert!(de < 1e-6, "{de}");
        // Small oscillations are harmonic at omega: back after one period.
        let period = 2.0 * PI / omega;
        let steps = 100_000;
        let x0 = DVec3::new(0.0, 0.0, 0.05 + 1e-4);
        let (_, _, x) = drift(&s, x0, DVec3::ZERO, 10.0 * period / steps as f64, steps);
        assert!((x.z - x0.z).abs() < 1e-7, "{}", x.z);
    }
}
