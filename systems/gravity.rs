//! Self-gravity: `a_i = -G sum_j m_j (x_i - x_j) K_ij`, `phi_i = G sum_j m_j phi_ij`, by the
//! Barnes-Hut walk of [`crate::gravity`] (multipoles for far nodes, softened pairs for near
//! ones; `K = 1/r^3`, `phi = -1/r` beyond the softening reach), or with `opening: Fmm(..)` the
//! fast multipole method of [`crate::gravity::fmm`].
//!
//! With adaptive softening (`eps = h`) the force also carries the term that makes it the
//! gradient of the softened potential energy at the `h` the density fixes (Price & Monaghan
//! 2007), summed over the neighbour lists with the hydro kernel `W`:
//!
//! `a_i -= G/2 sum_j m_j [zeta_i/Omega_i grad_i W(r_ij, h_i) + zeta_j/Omega_j grad_i W(r_ij, h_j)]`,
//! `zeta_i = dh_i/drho_i sum_j m_j dphi(r_ij, h_i)/dh_i`, `dh/drho = -h/(D rho)`,
//!
//! self term included; each pair's term is antisymmetric, so momentum is still conserved
//! pairwise. The potential includes the softened self term `G m_i phi_s(0) / eps_i`, which
//! varies with `h`: `1/2 sum m phi` is then the energy the force conserves.
//!
//! With individual time steps ([`crate::blocks`]) only the active particles are evaluated: the
//! tree (with every particle drifted to now) is walked for the groups holding one, and the
//! softening term takes the inactive neighbours' `zeta_j / Omega_j` from their last
//! evaluation, as Gadget-2 does. The others keep their rows; `PotentialEnergy` sums the
//! potentials as they stand (every one fresh where the particles are synchronised).
//!
//! On several ranks the walk or the FMM runs over one process's tree, each rank holding the
//! part its particles reach ([`crate::gravity::shared`], [`crate::gravity::fmm::shared`]), and
//! the ghosts take their owners'
//! fresh `zeta / Omega` between the softening term's two sums: every owned particle's field
//! has one process's bits.
//!
//! Reads: `ParticleId, Position, Mass, SmoothingLength, Density, GradH, BlockStep`,
//! `PreviousGravity` (`|g|` of the last evaluation, for the relative opening criterion and the
//! FMM), `Layout` (several ranks with block steps: the keys of the last build), `Tree` (its
//! `hmax` and the `h` they were taken from), `NeighbourList`, `gravity::Method`,
//! `GravitationalConstant`, `BlockClock`, `SimTime`, `Halo` and `Ranks` (several ranks).
//! Writes: `Acceleration`, `GravityAcceleration`, `Potential` (adds), `SofteningZeta` (sets),
//! `PotentialEnergy` (`self_gravity = 1/2 sum m phi`, an exact sum), `GravityStats`, `Health` on a
//! non-finite result.
//!
//! [`remember_gravity`] (`Phase::Remember`, once every force is in) keeps `|g|` in
//! `PreviousGravity` for the next evaluation.

use crate::blocks::{BlockClock, BlockStep};
use crate::components::*;
use crate::dim::Vector;
use crate::domain::decode;
use crate::gravity::shared::{self, Imported, Own};
use crate::gravity::{
    self, Method, Opening, Softening, Solver, Sources, WalkStats, multipole, softening,
};
use crate::halo::{Halo, Share, exchange_values};
use crate::kernel::Kernel;
use crate::pairs::par_map;
use crate::ranks::Ranks;
use crate::resources::{
    GravitationalConstant, NeighbourList, PotentialEnergy, Reporting, Unphysical,
};
use crate::sum::ExactSum;
use crate::table::{Gas, one_table, value_slice};
use crate::tree::{Tree, morton_keys};
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use std::time::Instant;

pub const NAME: &str = "gravity";

/// Interactions of the last walk, per particle; on several ranks, what the ranks' walks
/// imported of each other's subtrees, summed.
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct GravityStats {
    pub last: WalkStats,
    pub particles: usize,
    pub imported: Option<Imported>,
}

type Row<'a, V> = (
    (
        &'a ParticleId,
        &'a Position<V>,
        &'a Mass,
        &'a SmoothingLength,
        &'a Density,
        &'a GradH,
        &'a BlockStep,
    ),
    (
        &'a mut Acceleration<V>,
        &'a mut GravityAcceleration<V>,
        &'a mut Potential,
        &'a mut SofteningZeta,
    ),
);

/// What the softening correction reads.
struct SofteningInputs<'a, V: Vector> {
    x: &'a [V],
    m: &'a [f64],
    h: &'a [f64],
    rho: &'a [f64],
    omega: &'a [f64],
    list: &'a NeighbourList,
    /// The rows to solve: the active ones (this rank's own, on several ranks).
    wanted: &'a (dyn Fn(usize) -> bool + Sync),
}

impl GravityStats {
    /// The stats of this rank's walk (`particles` solved), summed over the ranks.
    fn over(ranks: &Ranks, walk: WalkStats, particles: usize, imported: Option<Imported>) -> Self {
        GravityStats {
            last: WalkStats {
                nodes: ranks.sum(walk.nodes),
                pairs: ranks.sum(walk.pairs),
            },
            particles: ranks.sum(particles as u64) as usize,
            imported: imported.map(|i| Imported {
                nodes: ranks.sum(i.nodes),
                particles: ranks.sum(i.particles),
                bytes: ranks.sum(i.bytes),
            }),
        }
    }
}

/// The self-gravity of one process's rows: the walk over the tree's moments, or the FMM,
/// which takes its own expansions.
fn alone<V: Vector>(
    tree: &Tree<V>,
    src: Sources<V>,
    params: &Solver,
    a_old: &[f64],
    active: Option<&[bool]>,
) -> (Vec<V>, Vec<f64>, WalkStats) {
    let moments = if matches!(params.opening, Opening::Fmm { .. }) {
        Vec::new()
    } else {
        multipole::moments(tree, src.x, src.m)
    };
    gravity::accelerations_of(tree, &moments, src, params, a_old, active)
}

/// `|g|` of the last evaluation, every force in: what the relative opening criterion and the
/// FMM's acceptance test scale their tolerance by.
#[derive(Component, Copy, Clone, Debug, Default, PartialEq)]
#[repr(transparent)]
pub struct PreviousGravity(pub f64);

// SAFETY: `repr(transparent)` over `f64`.
unsafe impl Column for PreviousGravity {
    type Value = f64;
}

/// Keep `|g|` of this evaluation for the next.
pub fn remember_gravity<V: Vector>(
    mut gas: Query<(&GravityAcceleration<V>, &mut PreviousGravity), Gas>,
) {
    if let Some((g, previous)) = one_table(gas.contiguous_iter_mut()) {
        for (g, p) in values(g).iter().zip(value_slice(previous)) {
            *p = g.norm2().sqrt();
        }
    }
}

/// What the walk reads besides the particles: the tree, the neighbour lists (for the
/// softening term), which particles are active, how gravity is solved, and the ranks.
#[derive(SystemParam)]
pub struct Walk<'w, V: Vector> {
    tree: Res<'w, Tree<V>>,
    list: Res<'w, NeighbourList>,
    clock: Res<'w, BlockClock>,
    method: Res<'w, Method>,
    g: Res<'w, GravitationalConstant>,
    share: Share<'w>,
}

pub fn gravity<V: Vector, K: Kernel>(
    mut gas: Query<Row<V>, Gas>,
    previous: Query<&PreviousGravity, Gas>,
    layout: Query<&Layout<V>, Gas>,
    walk: Walk<V>,
    mut energy: ResMut<PotentialEnergy>,
    mut stats: ResMut<GravityStats>,
    mut report: Reporting,
) {
    let start = Instant::now();
    let params = Solver::new(walk.g.0, *walk.method);
    let Some(((id, x, m, h, rho, omega, steps), (acc, grav, pot, zeta))) =
        one_table(gas.contiguous_iter_mut())
    else {
        return;
    };
    let (x, m, h) = (values(x), values(m), values(h));
    let (tree, list, clock, share) = (&*walk.tree, &*walk.list, &*walk.clock, &walk.share);
    let halo = share.halo();
    let active = clock.active_rows(steps);
    let active = active.as_deref();
    let wanted = |i: usize| active.is_none_or(|a| a[i]) && share.owns(i);
    let (acc, grav, pot, zeta) = (
        value_slice(acc),
        value_slice(grav),
        value_slice(pot),
        value_slice(zeta),
    );
    let a_old = one_table(previous.contiguous_iter()).map_or(&[][..], values);
    let src = Sources { x, m, h };
    let (mut a, mut phi, walk, imported) = match halo {
        Some(halo) => {
            let built = one_table(layout.contiguous_iter());
            let at = Place { halo, built };
            at.field(&share.ranks, src, a_old, active, tree, &params)
        }
        None => {
            let (a, phi, walk) = alone(tree, src, &params, a_old, active);
            (a, phi, walk, None)
        }
    };
    for ((f, m), h) in phi.iter_mut().zip(m).zip(h) {
        *f += params.g * m * softening::potential_factor(0.0) / params.softening.length(*h);
    }
    if params.softening == Softening::Adaptive {
        let near = SofteningInputs {
            x,
            m,
            h,
            rho: values(rho),
            omega: values(omega),
            list,
            wanted: &wanted,
        };
        let ghosts = halo.map(|halo| (&*share.ranks, halo, active));
        for (a, c) in a
            .iter_mut()
            .zip(softening_correction::<V, K>(&near, zeta, params.g, ghosts))
        {
            *a += c;
        }
    }
    let rows: Vec<usize> = (0..a.len()).filter(|&i| wanted(i)).collect();
    for &i in &rows {
        acc[i] += a[i];
        grav[i] += a[i];
        pot[i] += phi[i];
    }
    let [e] = share.own_sums(pot.len(), |i, s: &mut [ExactSum; 1]| s[0] += pot[i] * m[i]);
    energy.self_gravity = 0.5 * e.value();
    *stats = GravityStats::over(&share.ranks, walk, rows.len(), imported);
    if let Some(&i) = rows
        .iter()
        .find(|&&i| !(a[i].norm2().is_finite() && phi[i].is_finite()))
    {
        report.health.fail(Unphysical {
            system: NAME,
            particle: id[i].0,
            time: report.time.t,
            what: format!(
                "gravitational acceleration {:?}, potential {}",
                a[i], phi[i]
            ),
            limit: false,
        });
    }
    report.timings.record(NAME, start);
}

/// A rank's rows: which are its own, and with block steps their [`Layout`].
struct Place<'a, V: Vector> {
    halo: &'a Halo,
    built: Option<&'a [Layout<V>]>,
}

impl<V: Vector> Place<'_, V> {
    /// The self-gravity of this rank's own rows on several ranks ([`gravity::shared`]), the
    /// ghosts' rows zero. The tree's keys are the [`Layout`]'s with block steps (the last
    /// build's), otherwise those of the positions over every rank's bounds, as the tree
    /// rebuild took them.
    fn field(
        &self,
        ranks: &Ranks,
        src: Sources<V>,
        a_old: &[f64],
        active: Option<&[bool]>,
        tree: &Tree<V>,
        params: &Solver,
    ) -> (Vec<V>, Vec<f64>, WalkStats, Option<Imported>) {
        let own: Vec<usize> = (0..src.x.len()).filter(|&i| self.halo.owns(i)).collect();
        let x: Vec<V> = own.iter().map(|&i| src.x[i]).collect();
        let pick = |v: &[f64]| -> Vec<f64> { own.iter().map(|&i| v[i]).collect() };
        let (m, h, a_old) = (pick(src.m), pick(src.h), pick_some(a_old, &own));
        let hmax_of = pick(&tree.hmax_of);
        let active: Option<Vec<bool>> = active.map(|a| own.iter().map(|&i| a[i]).collect());
        let keys = match self.built {
            Some(b) => own.iter().map(|&i| b[i].key).collect(),
            None => {
                let (lo, hi) = self.halo.bounds;
                morton_keys(&x, V::from_fn(|a| lo[a]), V::from_fn(|a| hi[a]))
            }
        };
        let mine = Own {
            keys: &keys,
            src: Sources {
                x: &x,
                m: &m,
                h: &h,
            },
            hmax_of: &hmax_of,
            a_old: &a_old,
            active: active.as_deref(),
        };
        let (a_own, phi_own, stats, imported) =
            shared::accelerations(ranks, mine, tree.leaf_size, params);
        let (mut a, mut phi) = (vec![V::ZERO; src.x.len()], vec![0.0; src.x.len()]);
        for (k, &i) in own.iter().enumerate() {
            a[i] = a_own[k];
            phi[i] = phi_own[k];
        }
        (a, phi, stats, Some(imported))
    }
}

/// The values of `v` at `rows`, or none when `v` is empty.
fn pick_some(v: &[f64], rows: &[usize]) -> Vec<f64> {
    if v.is_empty() {
        return Vec::new();
    }
    rows.iter().map(|&i| v[i]).collect()
}

/// The real (not mirrored) neighbours of slot `i` with their separations `x_i - x_j`.
fn real_neighbours<'a, V: Vector>(
    x: &'a [V],
    list: &'a NeighbourList,
    i: usize,
) -> impl Iterator<Item = (usize, V, f64)> + 'a {
    list.of(i).iter().filter_map(move |&e| {
        let (j, image) = decode(e);
        (image == 0).then(|| {
            let dx = x[i] - x[j];
            (j, dx, dx.norm2().sqrt())
        })
    })
}

/// The adaptive-softening term of the acceleration of every wanted slot (zero for the
/// others), setting their `zeta / Omega` in `zeta`. On several ranks (`ghosts`: the ranks,
/// the halo and the active rows) the ghosts take their owners' fresh `zeta / Omega` between
/// the two sums.
fn softening_correction<V: Vector, K: Kernel>(
    p: &SofteningInputs<V>,
    zeta: &mut [f64],
    g: f64,
    ghosts: Option<(&Ranks, &Halo, Option<&[bool]>)>,
) -> Vec<V> {
    let d = V::D as f64;
    let wanted = p.wanted;
    let fresh = par_map(p.x.len(), |i| {
        if !wanted(i) {
            return zeta[i];
        }
        let h = p.h[i];
        let mut sum = p.m[i] * softening::potential_deps(0.0, h);
        for (j, _, r) in real_neighbours(p.x, p.list, i) {
            sum += p.m[j] * softening::potential_deps(r, h);
        }
        -h / (d * p.rho[i]) * sum / p.omega[i]
    });
    zeta.copy_from_slice(&fresh);
    if let Some((ranks, halo, active)) = ghosts {
        exchange_values(ranks, halo, zeta, active);
    }
    let zeta_over_omega = &*zeta;
    par_map(p.x.len(), |i| {
        if !wanted(i) {
            return V::ZERO;
        }
        let inv_hi = 1.0 / p.h[i];
        let mut a = V::ZERO;
        for (j, dx, r) in real_neighbours(p.x, p.list, i) {
            if r == 0.0 {
                continue;
            }
            let w = zeta_over_omega[i] * K::dr::<V>(r, inv_hi)
                + zeta_over_omega[j] * K::dr::<V>(r, 1.0 / p.h[j]);
            a -= dx * (0.5 * g * p.m[j] * w / r);
        }
        a
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::components::ParticleInit;
    use crate::domain::Domain;
    use crate::gravity::Solver;
    use crate::systems::tree_rebuild::tree_rebuild;
    use crate::testing::world_with;
    use glam::{DVec2, DVec3};

    #[test]
    fn system_matches_direct_summation_and_sets_the_components() {
        let mut s = 17u64;
        let mut next = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let init: Vec<ParticleInit<DVec3>> = (0..2000)
            .map(|k| ParticleInit {
                id: k,
                x: DVec3::new(next(), next(), next()),
                v: DVec3::ZERO,
                m: 1.0 + next(),
                u: 1.0,
                h: 0.03 + 0.03 * next(),
            })
            .collect();
        let mut world = world_with(&init, Domain::open());
        let method = Method {
            opening: Opening::Geometric { theta: 0.3 },
            quadrupole: true,
            softening: Softening::Fixed(0.04),
        };
        world.insert_resource(method);
        world.insert_resource(GravitationalConstant(2.0));
        let params = Solver::new(2.0, method);
        world.insert_resource(PotentialEnergy::default());
        world.insert_resource(GravityStats::default());
        let mut schedule = Schedule::default();
        schedule.add_systems(
            (
                tree_rebuild::<DVec3>,
                gravity::<DVec3, crate::kernel::CubicSpline>,
            )
                .chain(),
        );
        schedule.run(&mut world);

        let x: Vec<DVec3> = init.iter().map(|p| p.x).collect();
        let m: Vec<f64> = init.iter().map(|p| p.m).collect();
        let h: Vec<f64> = init.iter().map(|p| p.h).collect();
        let (exact, exact_phi) = gravity::direct(
            Sources {
                x: &x,
                m: &m,
                h: &h,
            },
            &params,
        );
        let mut q = world.query::<(
            &crate::components::ParticleId,
            &Acceleration<DVec3>,
            &GravityAcceleration<DVec3>,
            &Potential,
        )>();
        let mut e_pot = 0.0;
        for (id, a, g, f) in q.iter(&world) {
            let k = id.0 as usize;
            assert_eq!(a.0, g.0, "hydro is not run: all acceleration is gravity");
            assert!((g.0 - exact[k]).length() < 2e-3 * exact[k].length());
            // The potential includes the softened self term.
            let expect = exact_phi[k] + 2.0 * m[k] * -1.4 / 0.04;
            assert!((f.0 - expect).abs() < 1e-3 * expect.abs());
            e_pot += 0.5 * m[k] * expect;
        }
        let energy = world.resource::<PotentialEnergy>();
        assert!((energy.self_gravity - e_pot).abs() < 1e-4 * e_pot.abs());
        assert!(world.resource::<GravityStats>().last.nodes > 0);
    }

    /// `(a, g, phi, zeta)` of every particle by id.
    fn gravity_rows(world: &mut World) -> Vec<(DVec2, DVec2, f64, f64)> {
        let mut rows: Vec<_> = world
            .query::<(
                &ParticleId,
                &Acceleration<DVec2>,
                &GravityAcceleration<DVec2>,
                &Potential,
                &SofteningZeta,
            )>()
            .iter(world)
            .map(|(id, a, g, p, z)| (id.0, (a.0, g.0, p.0, z.0)))
            .collect();
        rows.sort_by_key(|r| r.0);
        rows.into_iter().map(|r| r.1).collect()
    }

    #[test]
    fn with_individual_steps_only_the_active_particles_are_evaluated() {
        use crate::blocks::{BlockClock, BlockStep};
        use crate::kernel::CubicSpline;
        use crate::systems::{density::density, neighbours::neighbours};
        use crate::testing::lattice_2d;
        // A disk-like patch with adaptive softening: every particle, then every third one.
        let init = lattice_2d(24, 1.0 / 24.0, 1.0, 2.5, |x| -x);
        let mut world = world_with(&init, Domain::<DVec2>::open());
        world.insert_resource(Method {
            opening: Opening::Geometric { theta: 0.5 },
            quadrupole: true,
            softening: Softening::Adaptive,
        });
        world.insert_resource(PotentialEnergy::default());
        world.insert_resource(GravityStats::default());
        let mut schedule = Schedule::default();
        schedule.add_systems(
            (
                tree_rebuild::<DVec2>,
                neighbours::<DVec2, CubicSpline>,
                density::<DVec2, CubicSpline>,
                crate::systems::reset_forces::reset_forces::<DVec2>,
                gravity::<DVec2, CubicSpline>,
            )
                .chain(),
        );
        schedule.run(&mut world);
        let full = gravity_rows(&mut world);
        assert!(
            full.iter().all(|r| r.3 != 0.0),
            "zeta set for every particle"
        );
        let stale = (DVec2::splat(7.0), DVec2::splat(-7.0), 9.0);
        for (id, mut s, mut a, mut g, mut p) in world
            .query::<(
                &ParticleId,
                &mut BlockStep,
                &mut Acceleration<DVec2>,
                &mut GravityAcceleration<DVec2>,
                &mut Potential,
            )>()
            .iter_mut(&mut world)
        {
            s.end = if id.0.is_multiple_of(3) { 8 } else { 16 };
            if id.0.is_multiple_of(3) {
                a.0 = DVec2::ZERO;
            } else {
                (a.0, g.0, p.0) = stale;
            }
        }
        *world.resource_mut::<BlockClock>() = BlockClock {
            tick: 8,
            synchronised: false,
            ..BlockClock::new(true)
        };
        schedule.run(&mut world);
        let part = gravity_rows(&mut world);
        for (k, (now, before)) in part.iter().zip(&full).enumerate() {
            if k % 3 == 0 {
                // The same field: the inactive neighbours' zeta is the one they kept.
                assert!(
                    (now.1 - before.1).length() <= 1e-12 * before.1.length(),
                    "{k}"
                );
                assert_eq!(now.0, now.1, "{k}");
                assert!((now.2 / before.2 - 1.0).abs() < 1e-12, "{k}");
                assert!((now.3 / before.3 - 1.0).abs() < 1e-12, "{k}");
            } else {
                assert_eq!(
                    (now.0, now.1, now.2, now.3),
                    (stale.0, stale.1, stale.2, before.3)
                );
            }
        }
        assert_eq!(world.resource::<GravityStats>().particles, 192);
    }
}
