//! Operator-split cooling: over the step just taken, every gas particle's `u` goes to
//! `L.cool(rho, u, dt)`, the law's exact solution of `du/dt = L.rate(rho, u)` at the step's
//! density (so no step size makes it overshoot), and the energy it loses,
//! `m (u - L.cool(rho, u, dt))`, goes to the ledger. The law is a plug-in's
//! ([`crate::plugins::cooling`]); with individual time steps every particle cools over each
//! step of the run (as it drifts).
//!
//! The energy lost is an exact sum ([`crate::sum`]) over the gas, on several ranks over every
//! rank's own particles joined over the ranks, so the ledger has the same bits at any count of
//! threads or ranks. A ghost cools as its owner does, from the same state.
//!
//! Reads: `Density, Mass`, the law `L`, `SimTime` (`dt`), `Halo` and `Ranks` (several ranks).
//! Writes: `InternalEnergy`, `EnergyLedger` (`radiated`).

use crate::components::{Density, InternalEnergy, Mass};
use crate::halo::Share;
use crate::pairs::par_map;
use crate::resources::{EnergyLedger, SimTime, Timings};
use crate::sum::ExactSum;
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
    share: Share,
    mut ledger: ResMut<EnergyLedger>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let table = one_table(gas.contiguous_iter_mut());
    let (rho, m, u) = match table {
        Some((rho, m, u)) => (rho, m, component_slice(u)),
        None => (&[][..], &[][..], &mut [][..]),
    };
    let next = par_map(u.len(), |i| law.cool(rho[i].0, u[i].0, time.dt));
    let [radiated] = share.own_sums(u.len(), |i, s: &mut [ExactSum; 1]| {
        s[0] += m[i].0 * (u[i].0 - next[i]);
    });
    ledger.radiated += radiated.value();
    for (u, next) in u.iter_mut().zip(next) {
        u.0 = next;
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

    #[test]
    fn on_three_ranks_the_energy_radiated_has_the_bits_of_one_process() {
        use crate::testing::with_ghosts_on_three_ranks;
        let init: Vec<_> = crate::testing::lattice_2d(20, 0.05, 1.0, 1.0, |_| glam::DVec2::ZERO)
            .into_iter()
            .map(|mut p| {
                p.u = 1.0 + p.x.x * p.x.y;
                p
            })
            .collect();
        let cool = |world: &mut World| {
            for (x, mut rho) in world
                .query::<(&crate::components::Position<glam::DVec2>, &mut Density)>()
                .iter_mut(world)
            {
                rho.0 = 1.0 + x.0.x;
            }
            world.insert_resource(Cooling {
                lambda: 2.0,
                density_exponent: 1.5,
                energy_exponent: 0.5,
                u_min: 0.0,
                timestep: None,
            });
            world.resource_mut::<SimTime>().dt = 0.1;
            let mut schedule = Schedule::default();
            schedule.add_systems(cooling::<Cooling>);
            schedule.run(world);
            world.resource::<EnergyLedger>().radiated.to_bits()
        };
        let alone = cool(&mut world_with(&init, crate::domain::Domain::open()));
        let shared = with_ghosts_on_three_ranks(&init, crate::domain::Domain::open(), cool);
        assert_eq!(shared, vec![alone; 3]);
    }
}
