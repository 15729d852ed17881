//! Self-gravity: `a_i = -G sum_j m_j (x_i - x_j) K_ij`, `phi_i = G sum_j m_j phi_ij`, by the
//! Barnes-Hut walk of [`crate::gravity`] (multipoles for far nodes, softened pairs for near
//! ones; `K = 1/r^3`, `phi = -1/r` beyond the softening reach).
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
//! Reads: `ParticleId, Position, Mass, SmoothingLength, Density, GradH`, `GravityAcceleration`
//! (the last one, for the relative opening criterion), `Tree` (with the `hmax` of the solved
//! `h`), `NeighbourList`, `gravity::Params`, `SimTime`.
//! Writes: `Acceleration` (adds), `GravityAcceleration`, `Potential` (sets), `PotentialEnergy`
//! (`self_gravity = 1/2 sum m phi`), `GravityStats`, `Health` on a non-finite result.

use crate::components::*;
use crate::dim::Vector;
use crate::domain::decode;
use crate::gravity::{self, Opening, Params, Softening, Sources, WalkStats, multipole, softening};
use crate::kernel::Kernel;
use crate::pairs::par_map;
use crate::resources::{Health, NeighbourList, PotentialEnergy, SimTime, Timings, Unphysical};
use crate::table::{Gas, column, one_table};
use crate::tree::Tree;
use bevy_ecs::prelude::*;
use std::time::Instant;

pub const NAME: &str = "gravity";

/// Interactions of the last walk, per particle.
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct GravityStats {
    pub last: WalkStats,
    pub particles: usize,
}

type Row<'a, V> = (
    (
        &'a ParticleId,
        &'a Position<V>,
        &'a Mass,
        &'a SmoothingLength,
        &'a Density,
        &'a GradH,
    ),
    (
        &'a mut Acceleration<V>,
        &'a mut GravityAcceleration<V>,
        &'a mut Potential,
    ),
);

/// What the softening correction reads.
struct Near<'a, V: Vector> {
    x: &'a [V],
    m: &'a [f64],
    h: &'a [f64],
    rho: &'a [f64],
    omega: &'a [f64],
    list: &'a NeighbourList,
}

#[allow(clippy::too_many_arguments)]
pub fn gravity<V: Vector, K: Kernel>(
    mut gas: Query<Row<V>, Gas>,
    tree: Res<Tree<V>>,
    list: Res<NeighbourList>,
    params: Res<Params>,
    time: Res<SimTime>,
    mut energy: ResMut<PotentialEnergy>,
    mut stats: ResMut<GravityStats>,
    mut health: ResMut<Health>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let params = *params;
    let Some(((id, x, m, h, rho, omega), (acc, grav, pot))) = one_table(gas.contiguous_iter_mut())
    else {
        return;
    };
    let (x, m, h) = (values(x), values(m), values(h));
    let (acc, grav, pot) = (column(acc), column(grav), column(pot));
    let a_old: Vec<f64> = if matches!(params.opening, Opening::Relative { .. }) {
        grav.iter().map(|g| g.norm2().sqrt()).collect()
    } else {
        Vec::new()
    };
    let moments = multipole::moments(&tree, x, m);
    let src = Sources { x, m, h };
    let (mut a, mut phi, walk) = gravity::accelerations(&tree, &moments, src, &params, &a_old);
    for ((f, m), h) in phi.iter_mut().zip(m).zip(h) {
        *f += params.g * m * softening::potential_factor(0.0) / params.softening.length(*h);
    }
    if params.softening == Softening::Adaptive {
        let near = Near {
            x,
            m,
            h,
            rho: values(rho),
            omega: values(omega),
            list: &list,
        };
        for (a, c) in a
            .iter_mut()
            .zip(softening_correction::<V, K>(&near, params.g))
        {
            *a += c;
        }
    }
    energy.self_gravity = 0.5 * phi.iter().zip(m).map(|(f, m)| f * m).sum::<f64>();
    *stats = GravityStats {
        last: walk,
        particles: x.len(),
    };
    if let Some(i) = (0..a.len()).find(|&i| !(a[i].norm2().is_finite() && phi[i].is_finite())) {
        health.fail(Unphysical {
            system: NAME,
            particle: id[i].0,
            time: time.t,
            what: format!(
                "gravitational acceleration {:?}, potential {}",
                a[i], phi[i]
            ),
            limit: false,
        });
    }
    for i in 0..a.len() {
        acc[i] += a[i];
    }
    grav.copy_from_slice(&a);
    pot.copy_from_slice(&phi);
    timings.record(NAME, start);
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

/// The adaptive-softening term of the acceleration of every slot.
fn softening_correction<V: Vector, K: Kernel>(p: &Near<V>, g: f64) -> Vec<V> {
    let d = V::D as f64;
    let zeta_over_omega = par_map(p.x.len(), |i| {
        let h = p.h[i];
        let mut sum = p.m[i] * softening::potential_deps(0.0, h);
        for (j, _, r) in real_neighbours(p.x, p.list, i) {
            sum += p.m[j] * softening::potential_deps(r, h);
        }
        -h / (d * p.rho[i]) * sum / p.omega[i]
    });
    par_map(p.x.len(), |i| {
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
    use crate::gravity::Params;
    use crate::systems::testing::world_with;
    use crate::systems::tree_rebuild::tree_rebuild;
    use glam::DVec3;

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
        let params = Params {
            g: 2.0,
            opening: Opening::Geometric { theta: 0.3 },
            quadrupole: true,
            softening: Softening::Fixed(0.04),
        };
        world.insert_resource(params);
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
}
