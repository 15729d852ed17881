//! Individual time steps: the bins of the particles whose step starts now, and the step of the
//! run to the next tick at which a particle's step ends ([`crate::blocks`]).
//!
//! A particle whose step ended on the current tick takes the bin of its own limit
//! `dt_i = min(C_cour h_i / v_sig,i, C_acc sqrt(h_i / |a_i|), C_u u_i / |du_i/dt|)`
//! ([`crate::systems::timestep`]) and the plug-ins' [`StepLimit`] (the run's and its own row's;
//! the point masses' limit on themselves bounds the run's step instead), raised to within
//! the integrator's `limiter` bins of its deepest neighbour (Saitoh & Makino 2009) and to the
//! first bin that may start on this tick (one pass over the starters' wanted bins: the limit
//! spreads further as the neighbours start); it opens its step with its current derivatives.
//! An inactive neighbour more than `limiter` bins shallower is woken: its step is cut to end
//! on the next tick of the step length it is allowed. At the close of a cycle a new one
//! starts ([`blocks::cycle_end`]). A step below `min_dt`, or one no bin can hold, marks the
//! run as collapsed.
//!
//! Reads: `ParticleId, SmoothingLength, SignalSpeed, Acceleration, InternalEnergy,
//! EnergyRate, Velocity, SoundSpeed`, `NeighbourList` (the lists of the last evaluation's
//! active particles), `Domain`, `Integrator` (with `limiter`), `StepLimit`. Writes:
//! `BlockStep, OpeningRates`, `Position` (a woken particle's drift correction), `BlockClock`
//! (cycle, `next`), `SimTime` (`dt`, `stable_dt`, `limiting`, `lands`), `StepLimit` (reset),
//! `Health` when the step collapses.

use crate::blocks::{self, BlockClock, BlockStep, TICKS};
use crate::components::*;
use crate::dim::Vector;
use crate::domain::{Domain, decode};
use crate::hydro::viscosity::pair_signal_speed;
use crate::integrator::Integrator;
use crate::pairs::{PairContext, par_map};
use crate::resources::{Health, NeighbourList, SimTime, StepLimit, Timings, Unphysical};
use crate::systems::timestep::{self, below_min_dt, own_dt, particle_dt};
use crate::table::{Gas, column, one_table, raw};
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "block_timestep";

type Row<'a, V> = (
    (timestep::Row<'a, V>, &'a Velocity<V>, &'a SoundSpeed),
    (
        &'a mut BlockStep,
        &'a mut OpeningRates<V>,
        &'a mut Position<V>,
    ),
);

#[allow(clippy::too_many_arguments)]
pub fn block_timestep<V: Vector>(
    mut gas: Query<Row<V>, Gas>,
    list: Res<NeighbourList>,
    domain: Res<Domain<V>>,
    integrator: Res<Integrator>,
    mut clock: ResMut<BlockClock>,
    mut limit: ResMut<StepLimit>,
    mut time: ResMut<SimTime>,
    mut health: ResMut<Health>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    // With no gas left (all accreted) the same plan runs on no rows: the point masses' limit
    // or the stop sets the step.
    type Columns<'c, V> = (
        (
            &'c [u64],
            &'c [f64],
            &'c [f64],
            &'c [V],
            &'c [f64],
            &'c [f64],
        ),
        (&'c [V], &'c [f64]),
        (&'c mut [BlockStep], &'c mut [OpeningRates<V>], &'c mut [V]),
    );
    let ((id, h, vsig, a, u, du), (v, c), (steps, open, x)): Columns<V> =
        match one_table(gas.contiguous_iter_mut()) {
            Some((((id, h, vsig, a, u, du), v, c), (steps, open, x))) => (
                (
                    values(id),
                    values(h),
                    values(vsig),
                    values(a),
                    values(u),
                    values(du),
                ),
                (values(v), values(c)),
                (raw(steps), raw(open), column(x)),
            ),
            None => (
                (&[], &[], &[], &[], &[], &[]),
                (&[], &[]),
                (&mut [], &mut [], &mut []),
            ),
        };
    let fresh = clock.tick >= TICKS;
    if fresh {
        for s in steps.iter_mut() {
            *s = BlockStep {
                start: 0,
                end: 0,
                bin: 0,
            };
        }
    }
    let now = if fresh { 0 } else { clock.tick };
    let (cap, integrator) = (limit.dt, &*integrator);
    let starters: Vec<usize> = (0..steps.len()).filter(|&i| steps[i].end == now).collect();
    // Each starter's own limit.
    let own: Vec<f64> = par_map(starters.len(), |k| {
        let i = starters[k];
        own_dt(h[i], vsig[i], a[i], (u[i], du[i]), integrator)
            .min(cap)
            .min(limit.of_row(i))
    });
    // The point masses' limit bounds the run's step (as if a particle of its bin).
    let run = limit.run;
    if fresh {
        let range = own
            .iter()
            .fold((run, 0.0f64), |(lo, hi), &d| (lo.min(d), hi.max(d)));
        *clock = BlockClock {
            cycle_start: time.t,
            cycle_end: blocks::cycle_end(time.t, time.next_stop, range),
            tick: 0,
            next: 0,
            ..*clock
        };
    }
    let cycle = clock.cycle_end - clock.cycle_start;
    let (mut stable, mut limiting) = (f64::INFINITY, limit.particle);
    let mut collapsed = None;
    let run_bin = if run.is_finite() {
        blocks::bin_for(run, cycle)
    } else {
        Some(0)
    };
    if run < stable || run_bin.is_none() {
        stable = run;
        limiting = 0;
        if run_bin.is_none() {
            collapsed = Some((0, run));
        }
    }
    // Every particle's bin: the first within its limit for the starters, the current one else.
    let mut bin: Vec<u32> = steps.iter().map(|s| s.bin).collect();
    let mut starting = vec![false; steps.len()];
    for (&i, &dt) in starters.iter().zip(&own) {
        if dt < stable || dt.is_nan() {
            stable = dt;
            limiting = id[i];
        }
        let wanted = blocks::bin_for(dt, cycle);
        if wanted.is_none() && collapsed.is_none() {
            collapsed = Some((id[i], dt));
        }
        bin[i] = wanted.unwrap_or(blocks::MAX_BIN);
        starting[i] = true;
    }
    // Within `limiter` bins of the deepest neighbour, on a step that may start now.
    let limiter = integrator.limiter();
    let bins: Vec<u32> = par_map(starters.len(), |k| {
        let i = starters[k];
        let deepest = list.of(i).iter().map(|&e| bin[decode(e).0]).max();
        blocks::aligned(
            now,
            bin[i].max(deepest.unwrap_or(0).saturating_sub(limiter)),
        )
    });
    // The neighbours each starter wakes, with the bin they are allowed: within `limiter` bins
    // of the starter's, and within the Courant limit of the signal between the two.
    let wakes: Vec<Vec<(usize, u32)>> = {
        let ctx = PairContext::new(&*x, v, &list, &domain);
        par_map(starters.len(), |k| {
            let i = starters[k];
            let mut out = Vec::new();
            ctx.for_each_pair(i, |pair| {
                let j = pair.j;
                if starting[j] {
                    return;
                }
                let w = if pair.r > 0.0 {
                    pair.dv.dot(pair.dx) / pair.r
                } else {
                    0.0
                };
                let signal = particle_dt(h[j], pair_signal_speed(c[i], c[j], w), 0.0, integrator);
                let allowed = blocks::bin_for(signal, cycle)
                    .unwrap_or(blocks::MAX_BIN)
                    .max(bins[k].saturating_sub(limiter));
                if allowed > steps[j].bin {
                    out.push((j, allowed));
                }
            });
            out
        })
    };
    let span = |from: u64, to: u64| clock.span(from, to);
    for (&i, &b) in starters.iter().zip(&bins) {
        steps[i] = BlockStep {
            start: now,
            end: now + blocks::length(b),
            bin: b,
        };
        open[i] = OpeningRates { a: a[i], du: du[i] };
    }
    for &(j, allowed) in wakes.iter().flatten() {
        let len = blocks::length(allowed);
        let end = (now / len + 1) * len;
        if steps[j].end > end {
            let a0 = open[j].a;
            blocks::cut_short(&mut steps[j], end, now, &mut x[j], a0, span);
        }
        steps[j].bin = steps[j].bin.max(allowed);
    }
    let run_len = blocks::length(run_bin.unwrap_or(blocks::MAX_BIN));
    let next = steps
        .iter()
        .map(|s| s.end)
        .min()
        .unwrap_or(TICKS)
        .min(TICKS)
        .min((now / run_len + 1) * run_len);
    *limit = StepLimit::new(true);
    let dt = clock.time_of(next) - time.t;
    let min_dt = integrator.min_dt();
    if let Some((particle, dt)) = collapsed {
        health.fail(Unphysical {
            system: NAME,
            particle,
            time: time.t,
            what: format!(
                "time step {dt:e} below the deepest bin (2^-{} of the cycle {cycle:e})",
                blocks::MAX_BIN
            ),
            limit: false,
        });
    } else if let Some(failure) = below_min_dt(NAME, limiting, time.t, stable, min_dt) {
        health.fail(failure);
    }
    clock.next = next;
    time.stable_dt = stable;
    time.limiting = limiting;
    time.lands = next == TICKS && clock.cycle_end == time.next_stop;
    time.dt = dt;
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::domain::Domain;
    use crate::kernel::CubicSpline;
    use crate::systems::{neighbours::neighbours, tree_rebuild::tree_rebuild};
    use crate::testing::{block_leapfrog, lattice_1d, world_with};

    fn block() -> Integrator {
        block_leapfrog(0.5, 2)
    }

    /// A lattice of 40 with its lists, every particle at `v_sig = 1` but particle 20 at
    /// `fast`, to `t = 1`.
    fn lattice(fast: f64) -> World {
        let mut world = world_with(&lattice_1d(40, 0.1, 1.0, 1.0), Domain::<DVec1>::open());
        world.insert_resource(block());
        world.insert_resource(BlockClock::new(true));
        world.resource_mut::<SimTime>().next_stop = 1.0;
        let mut s = Schedule::default();
        s.add_systems((tree_rebuild::<DVec1>, neighbours::<DVec1, CubicSpline>).chain());
        s.run(&mut world);
        set_signal(&mut world, fast);
        world
    }

    fn set_signal(world: &mut World, fast: f64) {
        for (id, mut s) in world
            .query::<(&ParticleId, &mut SignalSpeed)>()
            .iter_mut(world)
        {
            s.0 = if id.0 == 20 { fast } else { 1.0 };
        }
    }

    fn bins(world: &mut World) -> Vec<BlockStep> {
        let mut out: Vec<(u64, BlockStep)> = world
            .query::<(&ParticleId, &BlockStep)>()
            .iter(world)
            .map(|(id, s)| (id.0, *s))
            .collect();
        out.sort_by_key(|p| p.0);
        out.into_iter().map(|p| p.1).collect()
    }

    fn run(world: &mut World) {
        let mut s = Schedule::default();
        s.add_systems(block_timestep::<DVec1>);
        s.run(world);
    }

    #[test]
    fn a_cycle_anchors_the_shortest_step_and_neighbours_stay_within_the_limiter() {
        // dt = 0.5 h / v_sig with h = 0.12: 0.06 for most, 0.06 / 64 for particle 20.
        let mut world = lattice(64.0);
        run(&mut world);
        let clock = *world.resource::<BlockClock>();
        let time = world.resource::<SimTime>().clone();
        assert!((time.stable_dt - 0.06 / 64.0).abs() < 1e-15);
        assert_eq!((time.limiting, time.lands), (20, false));
        // One step of the longest (0.06, within 2^6 of the shortest) is the cycle.
        assert!((clock.cycle_end - 0.06).abs() < 1e-15);
        let steps = bins(&mut world);
        assert_eq!(steps[20].bin, 6);
        assert_eq!(clock.next, blocks::length(6));
        assert!((time.dt - 0.06 / 64.0).abs() < 1e-15);
        // The lists reach 2 (1 + margin) 0.12 = 0.264: two lattice neighbours each side. The
        // limit is one pass over the starters' wanted bins; it spreads further as they start.
        for (k, s) in steps.iter().enumerate() {
            let expect = match k.abs_diff(20) {
                0 => 6,
                1 | 2 => 4,
                _ => 0,
            };
            assert_eq!(s.bin, expect, "particle {k}");
            assert_eq!((s.start, s.end), (0, blocks::length(s.bin)));
        }
    }

    #[test]
    fn a_plug_in_limit_deepens_its_own_row_and_a_bodys_limit_only_the_runs_step() {
        let mut world = lattice(1.0);
        let row = world
            .query_filtered::<&ParticleId, Gas>()
            .iter(&world)
            .position(|id| id.0 == 5)
            .unwrap();
        // dt = 0.06 for all; particle 5's own limit 0.06 / 16, a point mass's 0.06 / 32.
        let mut limit = StepLimit::new(true);
        limit.lower_row(row, 40, 0.06 / 16.0, 5);
        limit.lower_run(0.06 / 32.0);
        world.insert_resource(limit);
        run(&mut world);
        let clock = *world.resource::<BlockClock>();
        assert!((clock.cycle_end - 0.06).abs() < 1e-15);
        let steps = bins(&mut world);
        for (k, s) in steps.iter().enumerate() {
            let expect = match k.abs_diff(5) {
                0 => 4,
                1 | 2 => 2,
                _ => 0,
            };
            assert_eq!(s.bin, expect, "particle {k}");
        }
        // The run steps to the body's first tick, where no particle's step ends.
        assert_eq!(clock.next, blocks::length(5));
        let time = world.resource::<SimTime>().clone();
        assert!((time.dt - 0.06 / 32.0).abs() < 1e-15);
        assert_eq!(time.limiting, 0);
        assert_eq!(*world.resource::<StepLimit>(), StepLimit::new(true));
    }

    #[test]
    fn a_particle_that_needs_a_shorter_step_wakes_its_neighbours() {
        let mut world = lattice(64.0);
        run(&mut world);
        // Particle 20's step ends; it now needs 2^-3 of it, while its neighbours are mid-step.
        world.resource_mut::<BlockClock>().tick = blocks::length(6);
        world.resource_mut::<BlockClock>().synchronised = false;
        set_signal(&mut world, 512.0);
        run(&mut world);
        let now = blocks::length(6);
        let steps = bins(&mut world);
        assert_eq!((steps[20].bin, steps[20].start), (9, now));
        for k in [18, 19, 21, 22] {
            // Cut to within the limiter's 2 bins: to end by the next tick of a bin-7 step.
            assert_eq!(steps[k].bin, 7, "particle {k}");
            assert_eq!(steps[k].end, now + blocks::length(7), "particle {k}");
            assert_eq!(steps[k].start, 0);
        }
        assert_eq!(world.resource::<BlockClock>().next, now + blocks::length(9));
    }

    #[test]
    fn a_step_below_min_dt_is_reported() {
        let mut world = lattice(1e14);
        run(&mut world);
        let failure = world.resource::<Health>().0.clone().expect("collapsed");
        assert_eq!((failure.system, failure.particle), (NAME, 20));
    }
}
