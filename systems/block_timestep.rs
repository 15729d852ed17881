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
//! run as collapsed. On one process the starters are found among the last evaluation's listed
//! rows, and their wanted bins are kept in their steps until they open (the limiter and the
//! wakes read a neighbour's bin there), so no pass copies every row.
//!
//! Reads: `ParticleId, SmoothingLength, SignalSpeed, Acceleration, InternalEnergy,
//! EnergyRate, Velocity, SoundSpeed`, `NeighbourList` (the lists of the last evaluation's
//! active particles), `Domain`, `Integrator` (with `limiter`), `StepLimit`. Writes:
//! `BlockStep, OpeningRates`, `Position` (a woken particle's drift correction), `BlockClock`
//! (cycle, `next`), `SimTime` (`dt`, `stable_dt`, `limiting`, `lands`), `StepLimit` (reset),
//! `Health` when the step collapses.
//!
//! With several ranks (`Ranks`, `Halo`; the ghosts hold their owners' state,
//! [`crate::systems::exchange_halo`] runs first) each rank opens the steps of its own
//! starters, whose lists are one process's; a ghost's wanted bin enters its neighbours'
//! limiter as its owner's would. A wake of a ghost goes to its owner, and every owner applies
//! the wakes in the order of their starters in the global order. The cycle's range, the
//! shortest limit and the next tick are taken over every rank's own particles, in rank order.

use crate::blocks::{self, BlockClock, BlockStep, TICKS};
use crate::components::*;
use crate::dim::Vector;
use crate::domain::{Domain, decode};
use crate::halo::Share;
use crate::hydro::viscosity::pair_signal_speed;
use crate::integrator::Integrator;
use crate::pairs::{PairContext, par_map};
use crate::ranks::{Bytes, Ranks, push_values, read_values};
use crate::resources::{Health, NeighbourList, SimTime, StepLimit, Timings, Unphysical};
use crate::systems::timestep::{self, below_min_dt, own_dt, particle_dt};
use crate::table::{Gas, component_slice, one_table, value_slice};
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

/// The columns the step reads: the limit's inputs, and the velocity and sound speed of the
/// wake-up signal.
struct Inputs<'c, V> {
    id: &'c [u64],
    h: &'c [f64],
    vsig: &'c [f64],
    a: &'c [V],
    u: &'c [f64],
    du: &'c [f64],
    v: &'c [V],
    c: &'c [f64],
}

/// The columns the step writes: the steps, the rates they open with, the positions.
type Written<'c, V> = (&'c mut [BlockStep], &'c mut [OpeningRates<V>], &'c mut [V]);

/// The resources the step reads and writes.
#[derive(bevy_ecs::system::SystemParam)]
pub struct Clocks<'w> {
    clock: ResMut<'w, BlockClock>,
    limit: ResMut<'w, StepLimit>,
    time: ResMut<'w, SimTime>,
    health: ResMut<'w, Health>,
    timings: ResMut<'w, Timings>,
}

/// The shortest limit so far, whose it is, and the first step no bin can hold.
#[derive(Clone, Copy)]
struct Stable {
    dt: f64,
    limiting: u64,
    collapsed: Option<(u64, f64)>,
}

impl Stable {
    /// The next limit in the global order, `dt` of `particle`, that `unbinned` no bin holds.
    fn take(&mut self, particle: u64, dt: f64, unbinned: bool) {
        if dt < self.dt || dt.is_nan() {
            self.dt = dt;
            self.limiting = particle;
        }
        if unbinned && self.collapsed.is_none() {
            self.collapsed = Some((particle, dt));
        }
    }
}

/// Every rank's `Stable` taken in rank order: the global order, as one process takes its rows.
fn agree(ranks: &Ranks, mine: Stable) -> Stable {
    if !ranks.shared() {
        return mine;
    }
    let all = ranks.gather_one(mine);
    let mut stable = all[0];
    for s in &all[1..] {
        stable.take(s.limiting, s.dt, false);
        stable.collapsed = stable.collapsed.or(s.collapsed);
    }
    stable
}

/// The wakes in the order one process makes them, by starter in the global order: a rank's
/// wakes of its ghosts go to their owners, which take every rank's in rank order.
fn in_order(share: &Share, woken: Vec<Vec<(usize, u32)>>) -> Vec<(usize, u32)> {
    let Some(halo) = share.halo() else {
        return woken.into_iter().flatten().collect();
    };
    let ranks = &share.ranks;
    let mut owner = vec![(u32::MAX, 0u32); halo.owned.len()];
    for (r, rows) in halo.recv.iter().enumerate() {
        for (p, &row) in rows.iter().enumerate() {
            owner[row as usize] = (r as u32, p as u32);
        }
    }
    let mut local = Vec::new();
    let mut out = vec![Vec::new(); ranks.size()];
    for (j, allowed) in woken.into_iter().flatten() {
        if halo.owns(j) {
            local.push((j, allowed));
        } else {
            let (r, p) = owner[j];
            out[r as usize].push((p, allowed));
        }
    }
    let out = out
        .iter()
        .map(|w: &Vec<(u32, u32)>| {
            let mut b = Bytes::new();
            push_values(&mut b, w);
            b
        })
        .collect();
    let mut all = Vec::new();
    for (r, bytes) in ranks.0.all_to_all(out).iter().enumerate() {
        if r == ranks.rank() {
            all.append(&mut local);
        } else {
            let rows = &halo.send[r];
            let got = read_values::<(u32, u32)>(bytes);
            all.extend(got.iter().map(|&(p, a)| (rows[p as usize] as usize, a)));
        }
    }
    all
}

pub fn block_timestep<V: Vector>(
    mut gas: Query<Row<V>, Gas>,
    list: Res<NeighbourList>,
    domain: Res<Domain<V>>,
    integrator: Res<Integrator>,
    share: Share,
    mut r: Clocks,
) {
    let start = Instant::now();
    let (inp, (steps, open, x)) = columns(&mut gas);
    let fresh = r.clock.tick >= TICKS;
    if fresh {
        for s in steps.iter_mut() {
            *s = BlockStep {
                start: 0,
                end: 0,
                bin: 0,
            };
        }
    }
    let now = if fresh { 0 } else { r.clock.tick };
    let integrator = &*integrator;
    // The ghosts' starters only lend their wanted bins to the limiter: a particle's own rank
    // opens its step.
    // Whose step ended on the last evaluation's tick: on one process, among its listed rows.
    let listed = list
        .listed_for(steps.len(), share.halo().is_some())
        .filter(|_| !fresh);
    let starters: Vec<usize> = blocks::ending(steps, listed, now)
        .into_iter()
        .map(|i| i as usize)
        .collect();
    let own = own_limits(&inp, &starters, &r.limit, integrator);
    let mine: Vec<usize> = starters
        .iter()
        .copied()
        .filter(|&i| share.owns(i))
        .collect();
    // The point masses' limit bounds the run's step (as if a particle of its bin).
    let run = r.limit.run;
    if fresh {
        let limits = starters.iter().zip(&own).filter(|(i, _)| share.owns(**i));
        open_cycle(&mut r, &share.ranks, limits.map(|p| *p.1), run);
    }
    let cycle = r.clock.cycle_end - r.clock.cycle_start;
    let (run_bin, mut stable) = run_limit(run, cycle, r.limit.every_particle);
    wanted_bins(&inp, steps, (&starters, &own), &share, cycle, &mut stable);
    let steps_now = &*steps;
    let stable = agree(&share.ranks, stable);
    // Within `limiter` bins of the deepest neighbour, on a step that may start now.
    let limiter = integrator.limiter();
    let bins: Vec<u32> = par_map(mine.len(), |k| {
        let i = mine[k];
        let deepest = list.of(i).iter().map(|&e| steps_now[decode(e).0].bin).max();
        blocks::aligned(
            now,
            steps_now[i]
                .bin
                .max(deepest.unwrap_or(0).saturating_sub(limiter)),
        )
    });
    let woken = {
        let ctx = PairContext::new(&*x, inp.v, &list, &domain);
        let allowed = |k: usize| bins[k].saturating_sub(limiter);
        wakes(&ctx, &inp, steps, (&mine, now), allowed, cycle, integrator)
    };
    let span = |from: u64, to: u64| r.clock.span(from, to);
    for (&i, &b) in mine.iter().zip(&bins) {
        steps[i] = BlockStep {
            start: now,
            end: now + blocks::length(b),
            bin: b,
        };
        open[i] = OpeningRates {
            a: inp.a[i],
            du: inp.du[i],
        };
    }
    wake(steps, open, x, &in_order(&share, woken), (now, span));
    let run_len = blocks::length(run_bin.unwrap_or(blocks::MAX_BIN));
    let end = match share.halo() {
        None => steps.iter().map(|s| s.end).min(),
        Some(halo) => steps
            .iter()
            .enumerate()
            .filter(|(i, _)| halo.owns(*i))
            .map(|(_, s)| s.end)
            .min(),
    };
    let next = share
        .ranks
        .min(end.unwrap_or(TICKS))
        .min(TICKS)
        .min((now / run_len + 1) * run_len);
    r.limit.reset();
    close_step(&mut r, next, stable, cycle, integrator.min_dt());
    r.timings.record(NAME, start);
}

/// The gas columns the step reads and writes. With no gas left (all accreted) the same plan
/// runs on no rows: the point masses' limit or the stop sets the step.
fn columns<'c, V: Vector>(gas: &'c mut Query<Row<V>, Gas>) -> (Inputs<'c, V>, Written<'c, V>) {
    match one_table(gas.contiguous_iter_mut()) {
        Some((((id, h, vsig, a, u, du), v, c), (steps, open, x))) => (
            Inputs {
                id: values(id),
                h: values(h),
                vsig: values(vsig),
                a: values(a),
                u: values(u),
                du: values(du),
                v: values(v),
                c: values(c),
            },
            (
                component_slice(steps),
                component_slice(open),
                value_slice(x),
            ),
        ),
        None => (
            Inputs {
                id: &[],
                h: &[],
                vsig: &[],
                a: &[],
                u: &[],
                du: &[],
                v: &[],
                c: &[],
            },
            (&mut [][..], &mut [][..], &mut [][..]),
        ),
    }
}

/// A new cycle from now to the end its starters' limits (`own`, every rank's) and the run's
/// limit `run` ask for.
fn open_cycle(r: &mut Clocks, ranks: &Ranks, own: impl Iterator<Item = f64>, run: f64) {
    let range = own.fold((run, 0.0f64), |(lo, hi), d| (lo.min(d), hi.max(d)));
    let range = if ranks.shared() {
        let all = ranks.gather_one(range).into_iter();
        all.fold(range, |(lo, hi), (l, h)| (lo.min(l), hi.max(h)))
    } else {
        range
    };
    *r.clock = BlockClock {
        cycle_start: r.time.t,
        cycle_end: blocks::cycle_end(r.time.t, r.time.next_stop, range),
        tick: 0,
        next: 0,
        ..*r.clock
    };
}

/// Cut the woken neighbours' steps to end on the next tick of the step length they are
/// allowed, their positions corrected for the shorter drift.
fn wake<V: Vector>(
    steps: &mut [BlockStep],
    open: &[OpeningRates<V>],
    x: &mut [V],
    woken: &[(usize, u32)],
    (now, span): (u64, impl Fn(u64, u64) -> f64 + Copy),
) {
    for &(j, allowed) in woken {
        let len = blocks::length(allowed);
        let end = (now / len + 1) * len;
        if steps[j].end > end {
            let a0 = open[j].a;
            blocks::cut_short(&mut steps[j], end, now, &mut x[j], a0, span);
        }
        steps[j].bin = steps[j].bin.max(allowed);
    }
}

/// Each starter's own limit: its Courant, acceleration and energy limits, the plug-ins' limit
/// on the run and on its row.
fn own_limits<V: Vector>(
    inp: &Inputs<V>,
    starters: &[usize],
    limit: &StepLimit,
    integrator: &Integrator,
) -> Vec<f64> {
    par_map(starters.len(), |k| {
        let i = starters[k];
        let (h, vsig, a, u, du) = (inp.h[i], inp.vsig[i], inp.a[i], inp.u[i], inp.du[i]);
        own_dt(h, vsig, a, (u, du), integrator)
            .min(limit.every)
            .min(limit.of_row(i))
    })
}

/// The bin of the run's own limit `run` (the point masses'), and the shortest limit so far:
/// `run` if it is below the plug-ins' (set by `particle`) or no bin holds it.
fn run_limit(run: f64, cycle: f64, particle: u64) -> (Option<u32>, Stable) {
    let run_bin = if run.is_finite() {
        blocks::bin_for(run, cycle)
    } else {
        Some(0)
    };
    let mut stable = Stable {
        dt: f64::INFINITY,
        limiting: particle,
        collapsed: None,
    };
    if run < stable.dt || run_bin.is_none() {
        stable.dt = run;
        stable.limiting = 0;
        if run_bin.is_none() {
            stable.collapsed = Some((0, run));
        }
    }
    (run_bin, stable)
}

/// The starters' bins, the first within their limits, written into their steps (whose
/// ends still say that they start: `end == now`); the others keep their current ones. The
/// limits of the starters this rank owns enter `stable`.
fn wanted_bins<V>(
    inp: &Inputs<V>,
    steps: &mut [BlockStep],
    (starters, own): (&[usize], &[f64]),
    share: &Share,
    cycle: f64,
    stable: &mut Stable,
) {
    for (&i, &dt) in starters.iter().zip(own) {
        let wanted = blocks::bin_for(dt, cycle);
        if share.owns(i) {
            stable.take(inp.id[i], dt, wanted.is_none());
        }
        steps[i].bin = wanted.unwrap_or(blocks::MAX_BIN);
    }
}

/// The neighbours each starter `k` wakes, with the bin they are allowed: at least
/// `floor(k)` (within `limiter` bins of the starter's), and within the Courant limit of the
/// signal between the two.
fn wakes<V: Vector>(
    ctx: &PairContext<V>,
    inp: &Inputs<V>,
    steps: &[BlockStep],
    (starters, now): (&[usize], u64),
    floor: impl Fn(usize) -> u32 + Sync,
    cycle: f64,
    integrator: &Integrator,
) -> Vec<Vec<(usize, u32)>> {
    par_map(starters.len(), |k| {
        let (i, floor) = (starters[k], floor(k));
        let (h, c) = (inp.h, inp.c);
        let mut out = Vec::new();
        ctx.for_each_pair(i, |pair| {
            let j = pair.j;
            if steps[j].end == now {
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
                .max(floor);
            if allowed > steps[j].bin {
                out.push((j, allowed));
            }
        });
        out
    })
}

/// The run's step to tick `next`, what limited it, and a collapse if the step fell below
/// `min_dt` or out of the deepest bin.
fn close_step(r: &mut Clocks, next: u64, stable: Stable, cycle: f64, min_dt: f64) {
    let dt = r.clock.time_of(next) - r.time.t;
    if let Some((particle, dt)) = stable.collapsed {
        r.health.fail(Unphysical {
            system: NAME,
            particle,
            time: r.time.t,
            what: format!(
                "time step {dt:e} below the deepest bin (2^-{} of the cycle {cycle:e})",
                blocks::MAX_BIN
            ),
            limit: false,
        });
    } else if let Some(failure) = below_min_dt(NAME, stable.limiting, r.time.t, stable.dt, min_dt) {
        r.health.fail(failure);
    }
    r.clock.next = next;
    r.time.stable_dt = stable.dt;
    r.time.limiting = stable.limiting;
    r.time.lands = next == TICKS && r.clock.cycle_end == r.time.next_stop;
    r.time.dt = dt;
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
        let mut limit = StepLimit::default();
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
        assert_eq!(*world.resource::<StepLimit>(), StepLimit::default());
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

    /// Each particle's step and position, and the clock, after the two steps of
    /// `a_particle_that_needs_a_shorter_step_wakes_its_neighbours`: alone, or with the lattice
    /// shared by two ranks (particle 20, the fast one, is the second rank's first).
    fn two_steps(
        ranks: Option<crate::ranks::Ranks>,
        rank: usize,
    ) -> (Vec<(u64, BlockStep, u64)>, u64, u64) {
        use crate::halo::Halo;
        use crate::systems::exchange_domains::exchange_domains;
        use crate::systems::exchange_halo::exchange_halo;
        use crate::systems::tree_rebuild::add_layout;
        let init = lattice_1d(40, 0.1, 1.0, 1.0);
        let shared = ranks.is_some();
        let mine = if shared {
            init[rank * 20..(rank + 1) * 20].to_vec()
        } else {
            init
        };
        let mut world = world_with(&mine, Domain::<DVec1>::open());
        world.insert_resource(block());
        world.insert_resource(BlockClock::new(true));
        world.resource_mut::<SimTime>().next_stop = 1.0;
        let mut derivatives = Schedule::default();
        let mut step = Schedule::default();
        if let Some(ranks) = ranks {
            world.insert_resource(ranks);
            world.insert_resource(Halo::default());
            add_layout::<DVec1>(&mut world);
            derivatives.add_systems(
                (
                    exchange_domains::<DVec1, CubicSpline>,
                    tree_rebuild::<DVec1>,
                    neighbours::<DVec1, CubicSpline>,
                )
                    .chain(),
            );
            step.add_systems(
                (exchange_halo::<DVec1, CubicSpline>, block_timestep::<DVec1>).chain(),
            );
        } else {
            derivatives
                .add_systems((tree_rebuild::<DVec1>, neighbours::<DVec1, CubicSpline>).chain());
            step.add_systems(block_timestep::<DVec1>);
        }
        derivatives.run(&mut world);
        set_signal(&mut world, 64.0);
        step.run(&mut world);
        world.resource_mut::<BlockClock>().tick = blocks::length(6);
        world.resource_mut::<BlockClock>().synchronised = false;
        set_signal(&mut world, 512.0);
        step.run(&mut world);
        let halo = world.get_resource::<Halo>().cloned().unwrap_or_default();
        let own = world
            .query::<(&ParticleId, &BlockStep, &Position<DVec1>)>()
            .iter(&world)
            .enumerate()
            .filter(|(i, _)| halo.owns(*i))
            .map(|(_, (id, s, x))| (id.0, *s, x.0.0.to_bits()))
            .collect();
        let clock = world.resource::<BlockClock>().next;
        (own, clock, world.resource::<SimTime>().dt.to_bits())
    }

    #[test]
    fn on_two_ranks_a_starter_wakes_its_neighbours_on_the_other_rank_as_one_process() {
        let (alone, next, dt) = two_steps(None, 0);
        // Particle 20 wakes 18 and 19, which the first rank owns.
        let woken = |s: &[(u64, BlockStep, u64)], id: usize| s[id].1.end;
        assert_eq!(woken(&alone, 19), blocks::length(6) + blocks::length(7));
        let shared = crate::testing::on_ranks(2, |r, ranks| two_steps(Some(ranks), r));
        let mut rows: Vec<_> = shared.iter().flat_map(|s| s.0.clone()).collect();
        rows.sort_by_key(|r| r.0);
        assert_eq!(shared[0].0.len(), 20);
        assert!(rows == alone, "the steps or positions differ on two ranks");
        for (_, n, d) in &shared {
            assert_eq!((*n, *d), (next, dt));
        }
    }

    #[test]
    fn a_step_below_min_dt_is_reported() {
        let mut world = lattice(1e14);
        run(&mut world);
        let failure = world.resource::<Health>().0.clone().expect("collapsed");
        assert_eq!((failure.system, failure.particle), (NAME, 20));
    }
}
