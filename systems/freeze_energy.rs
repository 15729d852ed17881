//! A gas whose pressure is a law of its density alone (isothermal, polytropic, barotropic:
//! [`crate::hydro::eos`]) has no energy equation: `du/dt = 0`, the hydro force's and every
//! source's rate dropped, so `u` keeps its initial value and the integrators move it by
//! nothing.
//!
//! Runs in `Phase::Remember`, after every rate is in, when the law does not evolve `u`.
//!
//! Reads: `EquationOfState`. Writes: `EnergyRate`.

use crate::components::EnergyRate;
use crate::resources::Timings;
use crate::table::{Gas, one_table, value_slice};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "freeze_energy";

/// Run condition: the law does not evolve `u`.
pub fn frozen(eos: Res<crate::hydro::settings::EquationOfState>) -> bool {
    !eos.law.evolves_energy()
}

pub fn freeze_energy(mut gas: Query<&mut EnergyRate, Gas>, mut timings: ResMut<Timings>) {
    let start = Instant::now();
    if let Some(du) = one_table(gas.contiguous_iter_mut()) {
        value_slice(du).fill(0.0);
    }
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::domain::Domain;
    use crate::hydro::eos::Eos;
    use crate::hydro::settings::EquationOfState;
    use crate::testing::{lattice_1d, world_with};

    #[test]
    fn rates_are_dropped_for_a_law_of_the_density_only() {
        for (law, kept) in [
            (Eos::IdealGas { gamma: 1.4 }, true),
            (Eos::Isothermal { c_s: 1.0 }, false),
        ] {
            let mut world = world_with(&lattice_1d(5, 0.2, 1.0, 1.0), Domain::<DVec1>::open());
            world.insert_resource(EquationOfState { gamma: 1.4, law });
            for mut du in world.query::<&mut EnergyRate>().iter_mut(&mut world) {
                du.0 = 3.0;
            }
            let mut schedule = Schedule::default();
            schedule.add_systems(freeze_energy.run_if(frozen));
            schedule.run(&mut world);
            for du in world.query::<&EnergyRate>().iter(&world) {
                assert_eq!(du.0, if kept { 3.0 } else { 0.0 }, "{law:?}");
            }
        }
    }
}
