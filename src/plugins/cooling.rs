//! Optically thin cooling, `du/dt = -Lambda0 rho^a u^b` (code units) above a floor `u_min`;
//! `a = 0, b = 1` is exponential cooling with the time `tau = 1 / Lambda0`.
//!
//! The source is split from the hydrodynamics and integrated exactly over each step at the
//! step's density (Townsend 2009): with `L = Lambda0 rho^a`,
//! `u(t + dt) = u exp(-L dt)` for `b = 1` and `u(t + dt) = [u^(1-b) - (1-b) L dt]^(1/(1-b))`
//! otherwise, never below `u_min` (a particle reaching the floor stays there; for `b < 1` the
//! gas would reach zero in a finite time). So no step size makes it overshoot, and the step
//! needs no cooling limit for stability; with `timestep: Some(f)` it is kept below `f` times
//! the cooling time `u / |du/dt|` for accuracy of the coupling with the flow. With individual
//! time steps every particle cools over each step of the run (as it drifts), and the limit is
//! each particle's own: it sets that particle's bin, not everyone's.
//!
//! Systems: [`crate::systems::cooling`] (`StepPhase::Sources`) and, with a `timestep`,
//! [`crate::systems::cooling_step`] (`StepPhase::Limit`), both generic over the law, so another
//! cooling law is one more file like this one. Snapshots gain `CoolingRates`, `du/dt` of the
//! cooling at the particle; checkpoints keep the `EnergyLedger`.

use super::{App, PhysicsSettings, Plugin};
use crate::components::{Density, InternalEnergy};
use crate::dim::Vector;
use crate::io::fields::{FieldInfo, FieldValues, OutputField, by_id};
use crate::resources::EnergyLedger;
use crate::sets::StepPhase;
use crate::systems::cooling::{self, CoolingLaw};
use crate::systems::cooling_step;
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

/// `physics: [Cooling(lambda: ..., density_exponent: ..., energy_exponent: ..., u_min: ...,
/// timestep: ...)]`.
#[derive(Resource, Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Cooling {
    /// `Lambda0`.
    pub lambda: f64,
    /// `a` (default 0).
    #[serde(default)]
    pub density_exponent: f64,
    /// `b` (default 1).
    #[serde(default = "one")]
    pub energy_exponent: f64,
    /// The floor `u_min` (default 0).
    #[serde(default)]
    pub u_min: f64,
    /// Keep `dt` below this fraction of the cooling time (default: no limit).
    #[serde(default)]
    pub timestep: Option<f64>,
}

fn one() -> f64 {
    1.0
}

impl CoolingLaw for Cooling {
    /// Zero at and below the floor.
    fn rate(&self, rho: f64, u: f64) -> f64 {
        if u <= self.u_min {
            return 0.0;
        }
        -self.lambda * rho.powf(self.density_exponent) * u.powf(self.energy_exponent)
    }

    fn cool(&self, rho: f64, u: f64, dt: f64) -> f64 {
        if u <= self.u_min || dt <= 0.0 {
            return u;
        }
        let l = self.lambda * rho.powf(self.density_exponent);
        let k = 1.0 - self.energy_exponent;
        let next = if k == 0.0 {
            u * (-l * dt).exp()
        } else {
            let base = u.powf(k) - k * l * dt;
            if base > 0.0 { base.powf(1.0 / k) } else { 0.0 }
        };
        if next > self.u_min { next } else { self.u_min }
    }

    fn timestep(&self) -> Option<f64> {
        self.timestep
    }
}

impl PhysicsSettings for Cooling {
    fn needs_energy(&self) -> bool {
        true
    }

    fn problems(&self) -> Vec<(&'static str, String)> {
        let mut out = Vec::new();
        if !(self.lambda.is_finite() && self.lambda > 0.0) {
            out.push(("lambda", format!("lambda must be > 0, got {}", self.lambda)));
        }
        for (field, value) in [
            ("density_exponent", self.density_exponent),
            ("energy_exponent", self.energy_exponent),
        ] {
            if !value.is_finite() {
                out.push((field, format!("{field} must be finite, got {value}")));
            }
        }
        if !(self.u_min.is_finite() && self.u_min >= 0.0) {
            out.push(("u_min", format!("u_min must be >= 0, got {}", self.u_min)));
        }
        if let Some(f) = self.timestep
            && !(f > 0.0 && f <= 1.0)
        {
            out.push(("timestep", format!("timestep must be in (0, 1], got {f}")));
        }
        out
    }
}

fn cooling_rates(world: &mut World) -> FieldValues {
    let settings = world.resource::<Cooling>().clone();
    let (rho, u) = (by_id::<Density>(world), by_id::<InternalEnergy>(world));
    FieldValues::Scalars(
        rho.iter()
            .zip(&u)
            .map(|(&rho, &u)| settings.rate(rho, u))
            .collect(),
    )
}

impl<V: Vector> Plugin<V> for Cooling {
    fn name(&self) -> &'static str {
        "cooling"
    }

    fn systems(&self) -> Vec<&'static str> {
        let mut names = vec![cooling::NAME];
        if self.timestep.is_some() {
            names.push(cooling_step::NAME);
        }
        names
    }

    fn build(&self, app: &mut App<V>) {
        app.world.insert_resource(self.clone());
        app.keep::<EnergyLedger>();
        app.field(OutputField {
            info: FieldInfo {
                name: "CoolingRates",
                description: "Rates of change of the specific internal energy by cooling",
                units: (0.0, 2.0, -3.0),
            },
            read: cooling_rates,
        });
        app.step
            .add_systems(cooling::cooling::<Cooling>.in_set(StepPhase::Sources));
        if self.timestep.is_some() {
            app.step
                .add_systems(cooling_step::cooling_step::<Cooling>.in_set(StepPhase::Limit));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn law(b: f64, a: f64, u_min: f64) -> Cooling {
        Cooling {
            lambda: 2.0,
            density_exponent: a,
            energy_exponent: b,
            u_min,
            timestep: None,
        }
    }

    #[test]
    fn exponential_cooling_is_exact_in_any_number_of_steps() {
        let c = law(1.0, 0.0, 0.0);
        let one = c.cool(3.0, 5.0, 0.7);
        assert_relative_eq!(one, 5.0 * (-1.4f64).exp(), max_relative = 1e-15);
        let mut u = 5.0;
        for _ in 0..70 {
            u = c.cool(3.0, u, 0.01);
        }
        assert_relative_eq!(u, one, max_relative = 1e-13);
    }

    #[test]
    fn power_laws_follow_the_analytic_solution() {
        // du/dt = -L u^b, L = 2 rho^a: u(t)^(1-b) = u0^(1-b) - (1-b) L t.
        for (b, a) in [(0.5, 1.0), (2.0, -0.5), (1.5, 2.0)] {
            let c = law(b, a, 0.0);
            let (rho, u0, t): (f64, f64, f64) = (1.7, 4.0, 0.3);
            let l = 2.0 * rho.powf(a);
            let exact = (u0.powf(1.0 - b) - (1.0 - b) * l * t).powf(1.0 / (1.0 - b));
            assert_relative_eq!(c.cool(rho, u0, t), exact, max_relative = 1e-13);
            // Split into steps, the same to round-off.
            let mut u = u0;
            for _ in 0..30 {
                u = c.cool(rho, u, t / 30.0);
            }
            assert_relative_eq!(u, exact, max_relative = 1e-12);
            // And the rate is the derivative of the solution.
            let eps = 1e-7;
            let fd = (c.cool(rho, u0, eps) - u0) / eps;
            assert_relative_eq!(fd, c.rate(rho, u0), max_relative = 1e-5);
        }
    }

    #[test]
    fn never_below_the_floor() {
        // b < 1 reaches zero in finite time: u0^(1/2) / (1/2 L) = 2 for u0 = 4, L = 2.
        let c = law(0.5, 0.0, 0.3);
        assert_eq!(c.cool(1.0, 4.0, 10.0), 0.3);
        assert_eq!(c.cool(1.0, 0.2, 10.0), 0.2);
        assert_eq!(c.rate(1.0, 0.3), 0.0);
        let c = law(1.0, 0.0, 1.0);
        assert_eq!(c.cool(1.0, 4.0, 100.0), 1.0);
        assert_eq!(c.time(1.0, 1.0), f64::INFINITY);
        assert_relative_eq!(law(1.0, 0.0, 0.0).time(9.0, 3.0), 0.5);
    }

    #[test]
    fn bad_settings_are_named() {
        let mut c = law(1.0, 0.0, -1.0);
        c.lambda = 0.0;
        c.timestep = Some(2.0);
        let fields: Vec<&str> = c.problems().iter().map(|p| p.0).collect();
        assert_eq!(fields, vec!["lambda", "u_min", "timestep"]);
        assert!(law(1.0, 0.0, 0.0).problems().is_empty());
    }
}
