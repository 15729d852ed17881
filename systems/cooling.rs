//! Operator-split cooling: over the step just taken, every gas particle's `u` goes to
//! `L.cool(rho, u, dt)`, the law's exact solution of `du/dt = L.rate(rho, u)` at the step's
//! density (so no step size makes it overshoot), and the energy it loses,
//! `m (u - L.cool(rho, u, dt))`, goes to the ledger. The law is a plug-in's
//! ([`crate::plugins::cooling`]); with individual time steps every particle cools over each
//! step of the run (as it drifts).
//!
//! Reads: `Density, Mass`, the law `L`, `SimTime` (`dt`). Writes: `InternalEnergy`,
//! `EnergyLedger` (`radiated`).

use crate::components::{Density, InternalEnergy, Mass};
use crate::resources::{EnergyLedger, SimTime, Timings};
use crate::table::{Gas, component_slice, one_table};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "cooling";

/// A cooling law `du/dt = rate(rho, u)`.
pub trait CoolingLaw: Resource {
    /// `du/dt` at `(rho, u)`.
    fn rate(&self, rho: f64, u: f64) -> f64;

    /// `u` after cooling for `dt` at density `rho`, integrated exactly.
    fn cool(&self, rho: f64, u: f64, dt: f64) -> f64;

    /// The cooling time `u / |du/dt|` (infinite where the gas does not cool).
    fn time(&self, rho: f64, u: f64) -> f64 {
        let rate = self.rate(rho, u);
        if rate < 0.0 { u / -rate } else { f64::INFINITY }
    }

    /// The step's largest fraction of [`Self::time`], when the scenario sets one.
    fn timestep(&self) -> Option<f64>;
}

pub fn cooling<L: CoolingLaw>(
    mut gas: Query<(&Density, &Mass, &mut InternalEnergy), Gas>,
    law: Res<L>,
    time: Res<SimTime>,
    mut ledger: ResMut<EnergyLedger>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    if let Some((rho, m, u)) = one_table(gas.contiguous_iter_mut()) {
        for ((rho, m), u) in rho.iter().zip(m).zip(component_slice(u)) {
            let next = law.cool(rho.0, u.0, time.dt);
            ledger.radiated += m.0 * (u.0 - next);
            u.0 = next;
        }
    }
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::plugins::cooling::Cooling;
    use crate::testing::{lattice_1d, world_with};
    use approx::assert_relative_eq;

    #[test]
    fn cools_the_table_and_counts_the_energy() {
        let init = lattice_1d(10, 0.1, 1.0, 2.0);
        let mut world = world_with(&init, crate::domain::Domain::<DVec1>::open());
        for mut rho in world.query::<&mut Density>().iter_mut(&mut world) {
            rho.0 = 1.0;
        }
        world.insert_resource(Cooling {
            lambda: 2.0,
            density_exponent: 0.0,
            energy_exponent: 1.0,
            u_min: 0.0,
            timestep: None,
        });
        world.resource_mut::<SimTime>().dt = 0.25;
        let mut schedule = Schedule::default();
        schedule.add_systems(cooling::<Cooling>);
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
    }
}
