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
//! Systems: `cooling` (`StepPhase::Sources`; reads `Density, Mass`, `SimTime` (`dt`); writes
//! `InternalEnergy`, `EnergyLedger` (`radiated`)) and, when asked, `cooling_step`
//! (`StepPhase::Limit`; reads `ParticleId, Density, InternalEnergy`; writes `StepLimit`, the
//! run's limit or the rows').
//! Snapshots gain `CoolingRates`, `du/dt` of the cooling at the particle; checkpoints keep the
//! `EnergyLedger`.
//!
//! This file is the worked example of a plug-in: its settings, its systems, its field and one
//! line in [`super::physics`].

use super::{App, PhysicsSettings, Plugin};
use crate::components::{Density, InternalEnergy, Mass, ParticleId};
use crate::dim::Vector;
use crate::io::fields::{FieldInfo, FieldValues, OutputField, by_id};
use crate::resources::{EnergyLedger, SimTime, StepLimit, Timings};
use crate::sets::StepPhase;
use crate::table::{Gas, component_slice, one_table};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

pub const NAME: &str = "cooling";
pub const STEP_NAME: &str = "cooling_step";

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

impl Cooling {
    /// `du/dt` of the cooling at `(rho, u)`: zero at and below the floor.
    pub fn rate(&self, rho: f64, u: f64) -> f64 {
        if u <= self.u_min {
            return 0.0;
        }
        -self.lambda * rho.powf(self.density_exponent) * u.powf(self.energy_exponent)
    }

    /// `u` after cooling for `dt` at density `rho`, integrated exactly.
    pub fn cool(&self, rho: f64, u: f64, dt: f64) -> f64 {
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

    /// The cooling time `u / |du/dt|` (infinite at the floor).
    pub fn time(&self, rho: f64, u: f64) -> f64 {
        let rate = self.rate(rho, u);
        if rate < 0.0 { u / -rate } else { f64::INFINITY }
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

/// Cool every gas particle over the step just taken.
pub fn cooling(
    mut gas: Query<(&Density, &Mass, &mut InternalEnergy), Gas>,
    settings: Res<Cooling>,
    time: Res<SimTime>,
    mut ledger: ResMut<EnergyLedger>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    if let Some((rho, m, u)) = one_table(gas.contiguous_iter_mut()) {
        for ((rho, m), u) in rho.iter().zip(m).zip(component_slice(u)) {
            let next = settings.cool(rho.0, u.0, time.dt);
            ledger.radiated += m.0 * (u.0 - next);
            u.0 = next;
        }
    }
    timings.record(NAME, start);
}

/// Keep the step below `timestep` times the cooling time: the run's step below the shortest,
/// or with individual time steps each particle's own.
pub fn cooling_step(
    gas: Query<(&ParticleId, &Density, &InternalEnergy), Gas>,
    settings: Res<Cooling>,
    mut limit: ResMut<StepLimit>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let factor = settings.timestep.unwrap_or(f64::INFINITY);
    if let Some((id, rho, u)) = one_table(gas.contiguous_iter()) {
        for i in 0..id.len() {
            let dt = factor * settings.time(rho[i].0, u[i].0);
            limit.lower_row(i, id.len(), dt, id[i].0);
        }
    }
    timings.record(STEP_NAME, start);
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
        let mut names = vec![NAME];
        if self.timestep.is_some() {
            names.push(STEP_NAME);
        }
        names
    }

    fn build(&self, app: &mut App<V>) {
        app.world.insert_resource(self.clone());
        app.world.init_resource::<EnergyLedger>();
        app.keep::<EnergyLedger>();
        app.field(OutputField {
            info: FieldInfo {
                name: "CoolingRates",
                description: "Rates of change of the specific internal energy by cooling",
                units: (0.0, 2.0, -3.0),
            },
            read: cooling_rates,
        });
        app.step.add_systems(cooling.in_set(StepPhase::Sources));
        if self.timestep.is_some() {
            app.step.add_systems(cooling_step.in_set(StepPhase::Limit));
        }
    }
}

/// The radiated energy survives a restart, so the energy budget still closes after it.
impl super::persist::Persist for EnergyLedger {
    const SECTION: &'static str = "energy ledger";
    const VERSION: u32 = 1;

    fn save(&self, w: &mut crate::io::binary::Writer) {
        w.f64(self.radiated);
    }

    fn load(r: &mut crate::io::binary::Reader) -> Result<Self, String> {
        r.f64().map(|radiated| EnergyLedger { radiated })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::testing::{lattice_1d, world_with};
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

    #[test]
    fn systems_cool_the_table_and_count_the_energy() {
        let init = lattice_1d(10, 0.1, 1.0, 2.0);
        let mut world = world_with(&init, crate::domain::Domain::<DVec1>::open());
        for mut rho in world.query::<&mut Density>().iter_mut(&mut world) {
            rho.0 = 1.0;
        }
        let mut c = law(1.0, 0.0, 0.0);
        c.timestep = Some(0.1);
        world.insert_resource(c);
        world.insert_resource(EnergyLedger::default());
        world.insert_resource(StepLimit::default());
        world.resource_mut::<SimTime>().dt = 0.25;
        let mut schedule = Schedule::default();
        schedule.add_systems((cooling_step, cooling).chain());
        schedule.run(&mut world);
        for u in world.query::<&InternalEnergy>().iter(&world) {
            assert_relative_eq!(u.0, 2.0 * (-0.5f64).exp(), max_relative = 1e-15);
        }
        // Mass 0.1 each, 10 particles: the energy lost is 2 (1 - e^-0.5).
        assert_relative_eq!(
            world.resource::<EnergyLedger>().radiated,
            2.0 * (1.0 - (-0.5f64).exp()),
            max_relative = 1e-13
        );
        // The cooling time is 1/2: dt <= 0.05.
        assert_relative_eq!(world.resource::<StepLimit>().dt, 0.05, max_relative = 1e-15);
    }

    #[test]
    fn with_individual_steps_each_particle_gets_its_own_limit() {
        let init = lattice_1d(6, 0.1, 1.0, 2.0);
        let mut world = world_with(&init, crate::domain::Domain::<DVec1>::open());
        for (k, mut rho) in world
            .query::<&mut Density>()
            .iter_mut(&mut world)
            .enumerate()
        {
            rho.0 = 1.0 + k as f64;
        }
        // du/dt = -2 rho u: the cooling time is 1 / (2 rho).
        let mut c = law(1.0, 1.0, 0.0);
        c.timestep = Some(0.1);
        world.insert_resource(c);
        world.insert_resource(StepLimit::new(true));
        let mut schedule = Schedule::default();
        schedule.add_systems(cooling_step);
        schedule.run(&mut world);
        let rho: Vec<f64> = world
            .query::<&Density>()
            .iter(&world)
            .map(|r| r.0)
            .collect();
        let limit = world.resource::<StepLimit>();
        assert_eq!((limit.dt, limit.run), (f64::INFINITY, f64::INFINITY));
        assert_eq!(limit.rows.len(), 6);
        for (row, rho) in rho.iter().enumerate() {
            assert_relative_eq!(limit.of_row(row), 0.1 / (2.0 * rho), max_relative = 1e-15);
        }
    }
}
