//! Morris & Monaghan (1997) viscosity switch, [`crate::hydro::switches::morris_monaghan`]:
//! `d alpha_i/dt = -(alpha_i - alpha_min) decay c_i / h_i + max(-div v_i, 0) (alpha - alpha_i)`,
//! integrated exactly over the time since the last evaluation with this evaluation's `div v`,
//! `c` and `h`; then `f_i = alpha_i / alpha`. Runs only with `switch: MorrisMonaghan(...)`.
//!
//! Reads: `VelocityDivergence, SoundSpeed, SmoothingLength`, `Hydro` (`viscosity`), `DensityClock`
//! (`interval`). Writes: `ViscosityAlpha, SwitchFactor`.

use crate::components::*;
use crate::hydro::settings::Hydro;
use crate::hydro::switches;
use crate::pairs::par_fill2;
use crate::resources::Timings;
use crate::systems::density::DensityClock;
use crate::table::{Gas, one_table, value_slice};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "morris_monaghan";

type Row<'a> = (
    &'a VelocityDivergence,
    &'a SoundSpeed,
    &'a SmoothingLength,
    &'a mut ViscosityAlpha,
    &'a mut SwitchFactor,
);

pub fn morris_monaghan(
    mut gas: Query<Row, Gas>,
    hydro: Res<Hydro>,
    clock: Res<DensityClock>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let viscosity = &hydro.viscosity;
    let Some((alpha_min, decay)) = viscosity.switch.time_dependent() else {
        return;
    };
    let alpha_max = viscosity.alpha;
    let dt = clock.interval;
    if let Some((div, c, h, alpha, f)) = one_table(gas.contiguous_iter_mut()) {
        let (div, c, h) = (values(div), values(c), values(h));
        par_fill2(value_slice(alpha), value_slice(f), |i, a, f| {
            if dt > 0.0 {
                *a = switches::morris_monaghan(
                    *a,
                    (alpha_min, alpha_max),
                    decay,
                    (div[i], c[i], h[i]),
                    dt,
                );
            }
            *f = *a / alpha_max;
        });
    }
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::domain::Domain;
    use crate::hydro::settings::SwitchKind;
    use crate::testing::{lattice_1d, world_with};

    /// `(alpha_i, f_i)` of every particle after one run of the system with `div v`, `c = 2`,
    /// `h = 0.1` and `dt` since the last evaluation.
    fn after(div_v: f64, dt: f64) -> Vec<(f64, f64)> {
        let init = lattice_1d(4, 0.1, 1.0, 1.0);
        let mut world = world_with(&init, Domain::<DVec1>::open());
        world.resource_mut::<Hydro>().viscosity.alpha = 2.0;
        world.resource_mut::<Hydro>().viscosity.switch = SwitchKind::MorrisMonaghan {
            alpha_min: 0.1,
            decay: 0.1,
        };
        world.resource_mut::<DensityClock>().interval = dt;
        for (mut d, mut c, mut h, mut a) in world
            .query::<(
                &mut VelocityDivergence,
                &mut SoundSpeed,
                &mut SmoothingLength,
                &mut ViscosityAlpha,
            )>()
            .iter_mut(&mut world)
        {
            (d.0, c.0, h.0, a.0) = (div_v, 2.0, 0.1, 2.0);
        }
        let mut schedule = Schedule::default();
        schedule.add_systems(morris_monaghan);
        schedule.run(&mut world);
        world
            .query::<(&ViscosityAlpha, &SwitchFactor)>()
            .iter(&world)
            .map(|(a, f)| (a.0, f.0))
            .collect()
    }

    #[test]
    fn alpha_decays_to_alpha_min_at_the_stated_rate_in_a_uniform_flow() {
        // tau = h / (decay c) = 0.5: after 0.5, 1/e of the excess 1.9 is left.
        let expect = 0.1 + 1.9 / std::f64::consts::E;
        for (a, f) in after(0.0, 0.5) {
            assert!((a - expect).abs() < 1e-14, "{a}");
            assert!((f - a / 2.0).abs() < 1e-15);
        }
        // No time since the last evaluation: unchanged, the factor still set.
        assert_eq!(after(0.0, 0.0), vec![(2.0, 1.0); 4]);
    }

    #[test]
    fn compression_holds_it_up() {
        for (a, _) in after(-100.0, 0.5) {
            // Equilibrium (0.1 * 2 + 2 * 100) / 102.
            assert!((a - 200.2 / 102.0).abs() < 1e-12, "{a}");
        }
    }
}
