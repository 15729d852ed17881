//! SPH momentum and energy equations with the Monaghan viscosity and, when the scenario asks,
//! the artificial conductivity: the pair terms of [`crate::hydro::force`] (grad-h or the
//! paper's kernel-averaged form, chosen once per evaluation), [`crate::hydro::viscosity`] and
//! [`crate::hydro::conductivity`], summed over each particle's neighbours (four at a time in
//! vector lanes, added in list order: [`crate::lanes`]).
//!
//! The signal speed for the Courant condition is the integrator's choice
//! ([`crate::integrator::CourantSignal`]): `v_sig,i = c_i + 1.2 (alpha c_i + beta max_j |mu_ij|)`
//! (Monaghan 1992) or `max_j (c_i + c_j - 3 min(0, w_ij))` (Monaghan 1997).
//!
//! With individual time steps ([`crate::blocks`]) only the active particles' sums are taken
//! (their neighbours, active or not, as they stand); the others keep theirs. The active rows
//! are found among the search's listed ones and the per-particle factors are taken for the
//! rows they reach ([`NeighbourList::reached`]), so the work is theirs whatever the table's
//! length (on several ranks, every active row's, the ghosts' included).
//!
//! Reads: `ParticleId, Position, Velocity, Mass, InternalEnergy, SmoothingLength, Density,
//! GradH, Pressure, SoundSpeed, SwitchFactor, BlockStep`, `NeighbourList`, `Domain`, `Hydro`
//! (`grad_h`, `conductivity`, `viscosity`), `EquationOfState`, `Integrator` (`signal`),
//! `SimTime`, `BlockClock`, `Halo`.
//! Writes: `Acceleration`,
//! `EnergyRate`, `SignalSpeed` (the first force system: later ones add to the first two),
//! `Health` on a non-finite result.

use crate::blocks::{BlockClock, BlockStep};
use crate::components::*;
use crate::dim::Vector;
use crate::domain::Domain;
use crate::footprint::vec_bytes;
use crate::halo::Halo;
use crate::hydro::conductivity::{Conduction, EnergyDiffusion, NoConduction};
use crate::hydro::force::{
    ForceTerms, GradH as GradHForm, KernelAverage, PressureForm, TermLanes, force_pair,
};
use crate::hydro::settings::EquationOfState;
use crate::hydro::settings::Hydro;
use crate::hydro::viscosity::{Monaghan, pair_signal_speed};
use crate::integrator::CourantSignal;
use crate::integrator::Integrator;
use crate::kernel::Kernel;
use crate::lanes::{LANES, with_avx};
use crate::pairs::{PairBlock, PairContext, each_row, par_fill3, par_map};
use crate::resources::{NeighbourList, Reporting, Unphysical};
use crate::table::{Gas, one_table, value_slice};
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use std::time::Instant;

pub const NAME: &str = "hydro_forces";

type Row<'a, V> = (
    (
        &'a ParticleId,
        &'a Position<V>,
        &'a Velocity<V>,
        &'a Mass,
        &'a InternalEnergy,
        &'a SmoothingLength,
        &'a Density,
        &'a GradH,
        &'a Pressure,
        &'a SoundSpeed,
        &'a SwitchFactor,
        &'a BlockStep,
    ),
    (
        &'a mut Acceleration<V>,
        &'a mut EnergyRate,
        &'a mut SignalSpeed,
    ),
);

/// The columns the per-particle factors come from.
struct Columns<'a> {
    m: &'a [f64],
    u: &'a [f64],
    h: &'a [f64],
    rho: &'a [f64],
    omega: &'a [f64],
    p: &'a [f64],
    c: &'a [f64],
    f: &'a [f64],
    /// The rows to compute, ascending (all when `None`).
    active: Option<&'a [u32]>,
    /// The rows the computed ones read, themselves included (all when `None`).
    reached: Option<&'a [u32]>,
}

/// The per-particle factors of the pair terms of the rows reached, into `terms` (its other
/// rows are not read).
fn terms<P: PressureForm>(cols: &Columns, terms: &mut Vec<ForceTerms>) {
    let Columns {
        m,
        u,
        h,
        rho,
        omega,
        p,
        c,
        f,
        ..
    } = cols;
    let term = |i: usize| {
        let omega = if P::GRAD_H { omega[i] } else { 1.0 };
        ForceTerms {
            h: h[i],
            inv_h: 1.0 / h[i],
            pressure: p[i] / (omega * rho[i] * rho[i]),
            c: c[i],
            rho: rho[i],
            f: f[i],
            m: m[i],
            u: u[i],
        }
    };
    match cols.reached {
        None => {
            terms.clear();
            terms.extend((0..m.len()).map(term));
        }
        Some(rows) => {
            terms.resize(m.len(), ForceTerms::default());
            for &i in rows {
                terms[i as usize] = term(i as usize);
            }
        }
    }
}

/// A block's pair terms, lane by lane.
#[derive(Default)]
struct ForceLanes {
    acc: [[f64; LANES]; 3],
    du: [f64; LANES],
    mu: [f64; LANES],
    w: [f64; LANES],
}

/// [`force_pair`] on every lane of `block`.
#[inline(always)]
fn lanes<V: Vector, K: Kernel, P: PressureForm, C: EnergyDiffusion>(
    ti: &ForceTerms,
    tj: &TermLanes,
    block: &PairBlock,
    (visc, conduction): (&Monaghan, &C),
    out: &mut ForceLanes,
) {
    for l in 0..LANES {
        let f = force_pair::<K, V, P, C>(ti, &tj.lane(l), &block.pair(l), visc, conduction);
        for a in 0..V::D {
            out.acc[a][l] = f.acc.get(a);
        }
        out.du[l] = f.du;
        out.mu[l] = f.mu;
        out.w[l] = f.w;
    }
}

/// `(dv/dt, du/dt, v_sig)` of slot `i`: its pair terms summed over its neighbours, with the
/// pairwise signal speed if `PAIRWISE`, else the paper's (a constant, so that the loop carries
/// only the one it needs).
#[inline(always)]
fn sum_forces<V: Vector, K: Kernel, P: PressureForm, C: EnergyDiffusion, const PAIRWISE: bool>(
    ctx: &PairContext<V>,
    terms: &[ForceTerms],
    (visc, conduction): (&Monaghan, &C),
    i: usize,
) -> (V, f64, f64) {
    let ti = &terms[i];
    let mut acc = V::ZERO;
    let mut du = 0.0;
    let mut mu_max: f64 = 0.0;
    let mut pair_max = ti.c;
    let mut out = ForceLanes::default();
    ctx.for_each_block(
        i,
        #[inline(always)]
        |block| {
            let tj = TermLanes::gather(terms, &block.j);
            lanes::<V, K, P, C>(ti, &tj, block, (visc, conduction), &mut out);
            for l in 0..block.n {
                acc += V::from_fn(|a| out.acc[a][l]);
                du += out.du[l];
                if PAIRWISE {
                    pair_max = pair_max.max(pair_signal_speed(ti.c, tj.lane(l).c, out.w[l]));
                } else {
                    mu_max = mu_max.max(-out.mu[l]);
                }
            }
        },
    );
    let vsig = if PAIRWISE {
        pair_max
    } else {
        visc.signal_speed(ti.c, mu_max)
    };
    (acc, du, vsig)
}

/// The columns the forces are written to, and the force terms' buffer.
type Out<'a, V> = (
    &'a mut [V],
    &'a mut [f64],
    &'a mut [f64],
    &'a mut Vec<ForceTerms>,
);

/// The active rows' forces (every row's without individual steps), written into their
/// columns.
fn fill<V: Vector, K: Kernel, P: PressureForm, C: EnergyDiffusion>(
    ctx: &PairContext<V>,
    cols: &Columns,
    (visc, conduction, signal): (&Monaghan, &C, CourantSignal),
    (acc, du, vsig, scratch): Out<V>,
) {
    terms::<P>(cols, scratch);
    let terms = &scratch[..];
    let physics = (visc, conduction);
    let sum = |i: usize| match signal {
        CourantSignal::Pairwise => with_avx(
            #[inline(always)]
            || sum_forces::<V, K, P, C, true>(ctx, terms, physics, i),
        ),
        CourantSignal::Viscous => with_avx(
            #[inline(always)]
            || sum_forces::<V, K, P, C, false>(ctx, terms, physics, i),
        ),
    };
    match cols.active {
        None => par_fill3(acc, du, vsig, |i, a, d, s| (*a, *d, *s) = sum(i)),
        Some(rows) => {
            let sums = par_map(rows.len(), |k| sum(rows[k] as usize));
            for (&i, (a, d, s)) in rows.iter().zip(sums) {
                let i = i as usize;
                (acc[i], du[i], vsig[i]) = (a, d, s);
            }
        }
    }
}

/// `fill` with the pressure form and the conduction the scenario chose.
fn fill_chosen<V: Vector, K: Kernel>(
    ctx: &PairContext<V>,
    cols: &Columns,
    (visc, signal): (&Monaghan, CourantSignal),
    (hydro, gamma): (&Hydro, f64),
    out: Out<V>,
) {
    match (hydro.grad_h, hydro.conductivity) {
        (true, None) => fill::<V, K, GradHForm, _>(ctx, cols, (visc, &NoConduction, signal), out),
        (false, None) => {
            fill::<V, K, KernelAverage, _>(ctx, cols, (visc, &NoConduction, signal), out)
        }
        (true, Some(c)) => {
            let cond = Conduction::new(&c, gamma);
            fill::<V, K, GradHForm, _>(ctx, cols, (visc, &cond, signal), out)
        }
        (false, Some(c)) => {
            let cond = Conduction::new(&c, gamma);
            fill::<V, K, KernelAverage, _>(ctx, cols, (visc, &cond, signal), out)
        }
    }
}

/// The settings the force loop reads.
#[derive(SystemParam)]
pub struct Settings<'w> {
    hydro: Res<'w, Hydro>,
    eos: Res<'w, EquationOfState>,
    integrator: Res<'w, Integrator>,
}

pub fn hydro_forces<V: Vector, K: Kernel>(
    mut gas: Query<Row<V>, Gas>,
    list: Res<NeighbourList>,
    domain: Res<Domain<V>>,
    settings: Settings,
    (clock, halo): (Res<BlockClock>, Option<Res<Halo>>),
    mut report: Reporting,
    mut scratch: Local<Vec<ForceTerms>>,
) {
    let (hydro, eos, integrator) = (&*settings.hydro, &*settings.eos, &*settings.integrator);
    let start = Instant::now();
    let Some(((id, x, v, m, u, h, rho, omega, p, c, f, steps), (acc, du, vsig))) =
        one_table(gas.contiguous_iter_mut())
    else {
        return;
    };
    // The listed rows whose step ends now (with `limiter: 0` their neighbours are listed too).
    // On several ranks the active ghosts take theirs as well (their lists are empty), as
    // every row does without individual steps.
    let shared = halo.is_some();
    let active = clock.active_among(steps, list.listed_for(steps.len(), shared));
    let ctx = PairContext::new(values(x), values(v), &list, &domain);
    let visc = Monaghan::new(&hydro.viscosity, V::D);
    let (acc, du, vsig) = (value_slice(acc), value_slice(du), value_slice(vsig));
    let cols = Columns {
        m: values(m),
        u: values(u),
        h: values(h),
        rho: values(rho),
        omega: values(omega),
        p: values(p),
        c: values(c),
        f: values(f),
        active: active.as_deref(),
        reached: list.reached_rows().filter(|_| !shared),
    };
    let out = (&mut *acc, &mut *du, &mut *vsig, &mut *scratch);
    let signal = integrator.signal();
    fill_chosen::<V, K>(&ctx, &cols, (&visc, signal), (hydro, eos.gamma), out);
    let unphysical = |i: usize| !(acc[i].norm2().is_finite() && du[i].is_finite());
    if let Some(i) = each_row(acc.len(), active.as_deref()).find(|&i| unphysical(i)) {
        report.health.fail(Unphysical {
            system: NAME,
            particle: id[i].0,
            time: report.time.t,
            what: format!("acceleration {:?}, energy rate {}", acc[i], du[i]),
            limit: false,
        });
    }
    report.timings.hold(NAME, vec_bytes(&scratch));
    report.timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::{Mass, Velocity};
    use crate::dim::DVec1;
    use crate::domain::AxisBoundary;
    use crate::kernel::CubicSpline;
    use crate::systems::{
        density::density, eos::eos, neighbours::neighbours, tree_rebuild::tree_rebuild,
        viscosity_switch::viscosity_switch,
    };
    use crate::testing::{Table, lattice_1d, lattice_2d, world_with};
    use glam::DVec2;

    fn derivatives<V: Vector>(world: &mut World) {
        let mut schedule = Schedule::default();
        schedule.add_systems(
            (
                tree_rebuild::<V>,
                neighbours::<V, CubicSpline>,
                density::<V, CubicSpline>,
                eos,
                viscosity_switch,
                hydro_forces::<V, CubicSpline>,
            )
                .chain(),
        );
        schedule.run(world);
    }

    #[test]
    fn with_individual_steps_only_the_active_particles_are_evaluated() {
        use crate::blocks::{BlockClock, BlockStep};
        // A converging flow, evaluated for everyone and then for every third particle only.
        let init = lattice_2d(24, 1.0 / 24.0, 1.0, 2.5, |x| -x);
        let mut world = world_with(&init, Domain::<DVec2>::open());
        derivatives::<DVec2>(&mut world);
        let full = Table::<DVec2>::of(&mut world);
        for (id, mut s, mut rho, mut a) in world
            .query::<(
                &ParticleId,
                &mut BlockStep,
                &mut Density,
                &mut Acceleration<DVec2>,
            )>()
            .iter_mut(&mut world)
        {
            s.end = if id.0.is_multiple_of(3) { 8 } else { 16 };
            rho.0 = -1.0;
            a.0 = DVec2::splat(7.0);
        }
        *world.resource_mut::<BlockClock>() = BlockClock {
            tick: 8,
            synchronised: false,
            ..BlockClock::new(true)
        };
        derivatives::<DVec2>(&mut world);
        let part = Table::<DVec2>::of(&mut world);
        let mut active = 0;
        for (k, id) in part.id.iter().enumerate() {
            let f = full.id.iter().position(|i| i == id).unwrap();
            if id.is_multiple_of(3) {
                // The same sums: the inactive neighbours hold the state of the first evaluation
                // except their density, which the active particles' sums do not read.
                assert!(
                    (part.rho[k] / full.rho[f] - 1.0).abs() < 1e-12,
                    "particle {id}"
                );
                active += 1;
            } else {
                assert_eq!((part.rho[k], part.acc[k]), (-1.0, DVec2::splat(7.0)));
            }
        }
        assert_eq!(active, 192);
    }

    #[test]
    fn the_lanes_sum_what_a_pair_by_pair_loop_sums_to_the_bit() {
        // A jittered periodic lattice converging on a point: pairs approach and recede, some
        // neighbours are images, and the lists end in part-filled blocks.
        let n = 20;
        let mut init = lattice_2d(n, 1.0 / n as f64, 1.0, 2.5, |x| DVec2::new(0.4, 0.6) - x);
        for (k, p) in init.iter_mut().enumerate() {
            p.x += 0.01 * DVec2::new((k as f64 * 0.77).sin(), (k as f64 * 1.31).cos());
            p.u *= 1.0 + 0.3 * (k as f64 * 0.53).sin();
        }
        let periodic = AxisBoundary::Periodic { min: 0.0, max: 1.0 };
        let mut world = world_with(&init, Domain::new([periodic, periodic, AxisBoundary::Open]));
        derivatives::<DVec2>(&mut world);
        let p = Table::<DVec2>::of(&mut world);
        assert!(world.resource::<Hydro>().grad_h);
        let (list, domain) = (
            world.resource::<NeighbourList>(),
            world.resource::<Domain<DVec2>>(),
        );
        let visc = Monaghan::new(&world.resource::<Hydro>().viscosity, DVec2::D);
        let cols = Columns {
            m: &p.m,
            u: &p.u,
            h: &p.h,
            rho: &p.rho,
            omega: &p.omega,
            p: &p.p,
            c: &p.c,
            f: &p.f,
            active: None,
            reached: None,
        };
        let mut factors = Vec::new();
        terms::<GradHForm>(&cols, &mut factors);
        let terms = factors;
        let ctx = PairContext::new(&p.x, &p.v, list, domain);
        let (mut approaching, mut short_blocks) = (0, 0);
        for i in 0..p.len() {
            let (mut acc, mut du) = (DVec2::ZERO, 0.0);
            ctx.for_each_pair(i, |pair| {
                let f = force_pair::<CubicSpline, DVec2, GradHForm, _>(
                    &terms[i],
                    &terms[pair.j],
                    &pair,
                    &visc,
                    &NoConduction,
                );
                acc += f.acc;
                du += f.du;
                approaching += usize::from(f.mu < 0.0);
            });
            short_blocks += usize::from(list.of(i).len() % LANES != 0);
            assert_eq!((p.acc[i], p.du[i]), (acc, du), "particle {i}");
        }
        assert!(
            approaching > 1000 && short_blocks > 100,
            "{approaching} {short_blocks}"
        );
    }

    #[test]
    fn uniform_periodic_state_feels_no_force() {
        let n = 32;
        let init = lattice_2d(n, 1.0 / n as f64, 1.0, 2.5, |_| DVec2::ZERO);
        let periodic = AxisBoundary::Periodic { min: 0.0, max: 1.0 };
        let mut world = world_with(&init, Domain::new([periodic, periodic, AxisBoundary::Open]));
        derivatives::<DVec2>(&mut world);
        let p = Table::<DVec2>::of(&mut world);
        for i in 0..p.len() {
            assert!(p.acc[i].length() < 1e-10, "a = {:?}", p.acc[i]);
            assert!(p.du[i].abs() < 1e-12);
        }
    }

    #[test]
    fn pair_forces_cancel_in_a_random_state() {
        let mut init = lattice_1d(300, 0.01, 1.0, 1.0);
        for (k, p) in init.iter_mut().enumerate() {
            let s = (k as f64 * 0.731).sin();
            p.x.0 += 0.003 * s;
            p.v.0 = 2.0 * (k as f64 * 1.37).cos();
            p.u = 1.0 + 0.5 * s;
        }
        let mut world = world_with(&init, Domain::<DVec1>::open());
        derivatives::<DVec1>(&mut world);
        let mut total = 0.0;
        let mut scale = 0.0;
        let mut power = 0.0;
        let mut power_scale = 0.0;
        for (m, v, a, du) in world
            .query::<(&Mass, &Velocity<DVec1>, &Acceleration<DVec1>, &EnergyRate)>()
            .iter(&world)
        {
            total += m.0 * a.0.0;
            scale += (m.0 * a.0.0).abs();
            power += m.0 * (v.0.0 * a.0.0 + du.0);
            power_scale += (m.0 * v.0.0 * a.0.0).abs();
        }
        assert!(scale > 1.0);
        assert!(total.abs() < 1e-13 * scale, "net force {total} of {scale}");
        assert!(power.abs() < 1e-12 * power_scale, "net power {power}");
    }

    #[test]
    fn signal_speeds_of_both_criteria() {
        // A converging flow v = -x: every pair approaches at w_ij = -r_ij.
        let mut init = lattice_1d(60, 0.01, 1.0, 1.0);
        for p in init.iter_mut() {
            p.v.0 = -p.x.0;
        }
        let speeds = |signal: CourantSignal| {
            let mut world = world_with(&init, Domain::<DVec1>::open());
            world.insert_resource(Integrator::Leapfrog {
                courant: 0.4,
                acceleration: 0.25,
                energy: 0.3,
                min_dt: 1e-12,
                signal,
                block: false,
                limiter: 2,
            });
            derivatives::<DVec1>(&mut world);
            let vsig: Vec<f64> = world
                .query::<&SignalSpeed>()
                .iter(&world)
                .map(|s| s.0)
                .collect();
            (Table::<DVec1>::of(&mut world), vsig)
        };
        let (p, pairwise) = speeds(CourantSignal::Pairwise);
        let reach = 2.0 * (1.0 + Hydro::default().neighbour_margin);
        for (i, got) in pairwise.iter().enumerate() {
            let brute = (0..p.len())
                .filter(|&j| (p.x[i].0 - p.x[j].0).abs() < reach * p.h[i].max(p.h[j]))
                .map(|j| p.c[i] + p.c[j] + 3.0 * (p.x[i].0 - p.x[j].0).abs())
                .fold(0.0, f64::max);
            assert!((got - brute).abs() < 1e-12 * brute, "{i}: {got} {brute}");
        }
        // The paper's: c + 1.2 (alpha c + beta mu_max), mu_max > 0 in a converging flow.
        let (p, viscous) = speeds(CourantSignal::Viscous);
        for (got, c) in viscous.iter().zip(&p.c) {
            assert!(*got > 2.2 * c, "{got} {c}");
        }
    }

    #[test]
    fn pressure_pushes_from_high_to_low() {
        let mut init = lattice_1d(100, 0.01, 1.0, 1.0);
        for p in init.iter_mut().take(50) {
            p.u = 10.0;
        }
        let mut world = world_with(&init, Domain::<DVec1>::open());
        derivatives::<DVec1>(&mut world);
        let p = Table::<DVec1>::of(&mut world);
        let at_interface = (0..p.len())
            .min_by(|&a, &b| (p.x[a].0 - 0.5).abs().total_cmp(&(p.x[b].0 - 0.5).abs()))
            .unwrap();
        assert!(p.acc[at_interface].0 > 0.0);
    }
}
