//! Cullen & Dehnen (2010) viscosity switch, [`crate::hydro::switches`]: the limiter
//! `R_i = 1/rho_i sum_j sign(div v_j) m_j W(r_ij, h_i)` (self term included) over the
//! neighbours, `xi_i` from `R_i`, `div v_i` and `|curl v_i|`, the local value
//! `alpha_loc = alpha A_i / (A_i + c_i^2 / H_i^2)` with `A_i = xi_i max(-d(div v_i)/dt, 0)` and
//! `H_i` the kernel's support radius, then `alpha_i` raised to it or decayed towards it over
//! `h_i / (decay c_i)` for the time since the last evaluation, never below `alpha_min`;
//! `f_i = alpha_i / alpha`, times Balsara's factor with `balsara: true` (SPHENIX's choice).
//! With individual time steps only the active particles' switches move, each over the step it
//! has just ended ([`BlockClock::switch_interval`]). Runs only with `switch: CullenDehnen(...)`.
//!
//! Reads: `Position, Velocity, Mass, SmoothingLength, Density, VelocityDivergence,
//! VelocityCurl, DivergenceRate, SoundSpeed, BlockStep`, `NeighbourList`, `Domain`,
//! `Hydro` (`viscosity`), `DensityClock` (`interval`), `BlockClock`. Writes: `ViscosityAlpha,
//! SwitchFactor`.

use crate::blocks::{BlockClock, BlockStep};
use crate::components::*;
use crate::dim::Vector;
use crate::domain::Domain;
use crate::hydro::settings::Hydro;
use crate::hydro::settings::SwitchKind;
use crate::hydro::switches;
use crate::kernel::Kernel;
use crate::pairs::{PairContext, par_fill2};
use crate::resources::{NeighbourList, Timings};
use crate::systems::density::DensityClock;
use crate::systems::viscosity_switch;
use crate::table::{Gas, one_table, value_slice};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "cullen_dehnen";

type Row<'a, V> = (
    (
        &'a Position<V>,
        &'a Velocity<V>,
        &'a Mass,
        &'a SmoothingLength,
        &'a Density,
        &'a VelocityDivergence,
        &'a VelocityCurl,
        &'a DivergenceRate,
        &'a SoundSpeed,
        &'a BlockStep,
    ),
    (&'a mut ViscosityAlpha, &'a mut SwitchFactor),
);

/// `sign(x)` with `sign(0) = 0`: a particle at rest counts for neither side.
fn sign(x: f64) -> f64 {
    if x == 0.0 { 0.0 } else { x.signum() }
}

/// `R_i` of slot `i`.
fn divergence_sign_mean<V: Vector, K: Kernel>(
    ctx: &PairContext<V>,
    (m, h, rho, div): (&[f64], &[f64], &[f64], &[f64]),
    i: usize,
) -> f64 {
    let inv_h = 1.0 / h[i];
    let mut sum = sign(div[i]) * m[i] * K::value::<V>(0.0, inv_h);
    ctx.for_each_pair(i, |pair| {
        sum += sign(div[pair.j]) * m[pair.j] * K::value::<V>(pair.r, inv_h);
    });
    sum / rho[i]
}

pub fn cullen_dehnen<V: Vector, K: Kernel>(
    mut gas: Query<Row<V>, Gas>,
    list: Res<NeighbourList>,
    domain: Res<Domain<V>>,
    hydro: Res<Hydro>,
    clock: Res<DensityClock>,
    blocks: Res<BlockClock>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let viscosity = &hydro.viscosity;
    let SwitchKind::CullenDehnen {
        alpha_min,
        decay,
        balsara,
    } = viscosity.switch
    else {
        return;
    };
    let alpha_max = viscosity.alpha;
    let Some(((x, v, m, h, rho, div, curl, rate, c, steps), (alpha, f))) =
        one_table(gas.contiguous_iter_mut())
    else {
        return;
    };
    let ctx = PairContext::new(values(x), values(v), &list, &domain);
    let (m, h, rho, div) = (values(m), values(h), values(rho), values(div));
    let (curl, rate, c) = (values(curl), values(rate), values(c));
    let support = K::support(V::D);
    par_fill2(value_slice(alpha), value_slice(f), |i, a, f| {
        let Some(dt) = blocks.switch_interval(&steps[i], clock.interval) else {
            return;
        };
        if dt > 0.0 {
            let r = divergence_sign_mean::<V, K>(&ctx, (m, h, rho, div), i);
            let xi = switches::limiter(r, div[i], curl[i]);
            let local = switches::local_alpha(alpha_max, xi, rate[i], c[i], support * h[i]);
            *a = switches::cullen_dehnen(*a, local, alpha_min, decay, (c[i], h[i]), dt);
        }
        *f = *a / alpha_max;
        if balsara {
            *f *= viscosity_switch::balsara(div[i], curl[i], c[i], h[i]);
        }
    });
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::AxisBoundary;
    use crate::kernel::CubicSpline;
    use crate::sets::Derivatives;
    use crate::systems::{
        density::density, eos::eos, neighbours::neighbours, tree_rebuild::tree_rebuild,
    };
    use crate::testing::{lattice_2d, world_with};
    use glam::DVec2;

    /// A periodic 24 x 24 lattice moving with `vel` with the Cullen-Dehnen switch, and the
    /// evaluation up to the sound speeds.
    fn lattice(vel: impl Fn(DVec2) -> DVec2) -> (World, Schedule) {
        let n = 24;
        let init = lattice_2d(n, 1.0 / n as f64, 1.0, 1.0, &vel);
        let periodic = AxisBoundary::Periodic { min: 0.0, max: 1.0 };
        let mut world = world_with(&init, Domain::new([periodic, periodic, AxisBoundary::Open]));
        world.resource_mut::<Hydro>().viscosity.switch = SwitchKind::CullenDehnen {
            alpha_min: 0.02,
            decay: 0.1,
            balsara: false,
        };
        let mut schedule = Schedule::new(Derivatives);
        schedule.add_systems(
            (
                tree_rebuild::<DVec2>,
                neighbours::<DVec2, CubicSpline>,
                density::<DVec2, CubicSpline>,
                eos,
            )
                .chain(),
        );
        (world, schedule)
    }

    /// The lattice evaluated with the switch at t = 0 and then `steps` times `dt` apart with
    /// the velocities reset each time to `vel(x) * (1 + growth t)`: `(alpha_i, h_i / (decay
    /// c_i))` of every particle at the end.
    fn alphas(vel: impl Fn(DVec2) -> DVec2, growth: f64, steps: usize, dt: f64) -> Vec<(f64, f64)> {
        let (mut world, mut schedule) = lattice(&vel);
        schedule.add_systems(cullen_dehnen::<DVec2, CubicSpline>.after(eos));
        schedule.run(&mut world);
        for k in 1..=steps {
            let t = k as f64 * dt;
            world.resource_mut::<crate::resources::SimTime>().t = t;
            for (x, mut v) in world
                .query::<(&Position<DVec2>, &mut Velocity<DVec2>)>()
                .iter_mut(&mut world)
            {
                v.0 = vel(x.0) * (1.0 + growth * t);
            }
            schedule.run(&mut world);
        }
        world
            .query::<(&ViscosityAlpha, &SmoothingLength, &SoundSpeed)>()
            .iter(&world)
            .map(|(a, h, c)| (a.0, h.0 / (0.1 * c.0)))
            .collect()
    }

    /// About the decay time of the lattice: `h ~ 1.2 dx`, `c = sqrt(gamma (gamma - 1) u)`, `u = 1`.
    const TAU: f64 = 1.2 / 24.0 / (0.1 * 0.816496580927726);

    /// A periodic sine wave along x: compressing where `sin` decreases.
    fn wave(x: DVec2) -> DVec2 {
        DVec2::new(0.1 * (2.0 * std::f64::consts::PI * x.x).sin(), 0.0)
    }

    #[test]
    fn alpha_decays_to_alpha_min_in_a_steady_flow() {
        // A uniform, steady state: no compression grows, alpha decays from 1 as
        // exp(-t / tau), tau = h / (decay c), four evaluations a quarter of TAU apart.
        let got = alphas(|_| DVec2::ZERO, 0.0, 4, 0.25 * TAU);
        for (a, tau) in got {
            assert!((tau / TAU - 1.0).abs() < 0.15, "tau {tau}");
            let expect = 0.02 + 0.98 * (-TAU / tau).exp();
            assert!((a - expect).abs() < 1e-12, "{a} against {expect}");
        }
    }

    #[test]
    fn with_individual_steps_only_the_active_switches_move_over_their_own_step() {
        use crate::blocks::{BlockClock, BlockStep, TICKS};
        let (mut world, mut schedule) = lattice(|_| DVec2::ZERO);
        schedule.run(&mut world);
        // Half way through a cycle of 2 TAU: the even ids end a step of TAU, the odd ones are
        // half way through one of 2 TAU; the global interval must not be used.
        world.resource_mut::<DensityClock>().interval = 9.0;
        *world.resource_mut::<BlockClock>() = BlockClock {
            cycle_start: 0.0,
            cycle_end: 2.0 * TAU,
            tick: TICKS / 2,
            synchronised: false,
            ..BlockClock::new(true)
        };
        for (id, mut step) in world
            .query::<(&ParticleId, &mut BlockStep)>()
            .iter_mut(&mut world)
        {
            step.start = 0;
            step.end = if id.0 % 2 == 0 { TICKS / 2 } else { TICKS };
        }
        let mut switch = Schedule::default();
        switch.add_systems(cullen_dehnen::<DVec2, CubicSpline>);
        switch.run(&mut world);
        let mut moved = 0;
        for (id, a, f, h, c) in world
            .query::<(
                &ParticleId,
                &ViscosityAlpha,
                &SwitchFactor,
                &SmoothingLength,
                &SoundSpeed,
            )>()
            .iter(&world)
        {
            if id.0 % 2 == 0 {
                let expect = 0.02 + 0.98 * (-TAU / (h.0 / (0.1 * c.0))).exp();
                assert!((a.0 - expect).abs() < 1e-12, "{} against {expect}", a.0);
                assert_eq!(f.0, a.0);
                moved += 1;
            } else {
                assert_eq!((a.0, f.0), (1.0, 1.0), "inactive particle {}", id.0);
            }
        }
        assert_eq!(moved, 24 * 24 / 2);
    }

    #[test]
    fn alpha_rises_where_compression_grows() {
        // The wave's amplitude grows: in the compressing half d(div v)/dt ~ -630 cos, against
        // c^2/H^2 ~ 67, so alpha_loc = A / (A + 67) holds alpha above one half in most of it
        // (where it decayed alone, 0.41 would be left); in the expanding half alpha only decays
        // (to 1e-5: h, and so tau, moves within its tolerance between the evaluations).
        let got = alphas(wave, 1000.0, 4, 0.25 * TAU);
        let high = got.iter().filter(|&&(a, _)| a > 0.5).count();
        let decayed = got
            .iter()
            .filter(|&&(a, tau)| (a - (0.02 + 0.98 * (-TAU / tau).exp())).abs() < 1e-5)
            .count();
        assert!(high >= 24 * 9, "{high} particles with alpha > 0.5");
        assert!(decayed >= 24 * 9, "{decayed} particles only decayed");
        assert!(high + decayed <= 24 * 24);
    }
}
