//! Self-gravity: `a_i = -G sum_j m_j (x_i - x_j) K_ij`, `phi_i = G sum_j m_j phi_ij`, by the
//! Barnes-Hut walk of [`crate::gravity`] (multipoles for far nodes, softened pairs for near
//! ones; `K = 1/r^3`, `phi = -1/r` beyond the softening reach).
//!
//! With adaptive softening (`eps = h`) the force also carries the term that makes it the
//! gradient of the softened potential energy at the `h` the density fixes (Price & Monaghan
//! 2007), summed over the neighbour lists:
//!
//! `a_i -= G/2 sum_j m_j [zeta_i/Omega_i grad_i W(r_ij, h_i) + zeta_j/Omega_j grad_i W(r_ij, h_j)]`,
//! `zeta_i = dh_i/drho_i sum_j m_j dphi(r_ij, h_i)/dh_i`, `dh/drho = -h/(D rho)`,
//!
//! self term included; each pair's term is antisymmetric, so momentum is still conserved
//! pairwise. The potential includes the softened self term `G m_i phi_s(0) / eps_i`, which
//! varies with `h`: `1/2 sum m phi` is then the energy the force conserves.
//!
//! Reads: `Particles` (`x, m, h, rho, omega`), `Tree` (with the `hmax` of the solved `h`),
//! `NeighbourList`,
//! `Settings` (`self_gravity`), `GravityAcceleration` (the last one, for the relative opening
//! criterion). Writes: `Particles` (`grav, phi`), `Acceleration` (adds), `GravityAcceleration`,
//! `Potential` (sets), `PotentialEnergy` (`self_gravity = 1/2 sum m phi`), `GravityStats`,
//! `Health` on a non-finite result.

use crate::components::{Acceleration, GravityAcceleration, Potential};
use crate::dim::Vector;
use crate::domain::decode;
use crate::gravity::{self, Opening, Softening, Sources, WalkStats, multipole, softening};
use crate::kernel::kernel_dr;
use crate::pairs::par_map;
use crate::particles::Particles;
use crate::resources::{
    Health, NeighbourList, PotentialEnergy, Settings, SimTime, Timings, Unphysical,
};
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

/// Run condition: self-gravity is on.
pub fn enabled(settings: Res<Settings>) -> bool {
    settings.self_gravity.is_some()
}

#[allow(clippy::too_many_arguments)]
pub fn gravity<V: Vector>(
    mut query: Query<(
        Entity,
        &mut Acceleration<V>,
        &mut GravityAcceleration<V>,
        &mut Potential,
    )>,
    mut particles: ResMut<Particles<V>>,
    tree: Res<Tree<V>>,
    list: Res<NeighbourList>,
    settings: Res<Settings>,
    time: Res<SimTime>,
    mut energy: ResMut<PotentialEnergy>,
    mut stats: ResMut<GravityStats>,
    mut health: ResMut<Health>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let params = settings
        .self_gravity
        .expect("run only with self-gravity on");
    let p = &mut *particles;
    let a_old: Vec<f64> = if matches!(params.opening, Opening::Relative { .. }) {
        let mut a = vec![0.0; p.len()];
        p.for_each_row(query.iter().map(|q| (q.0, q.2.0)), |slot, g| {
            a[slot] = g.norm2().sqrt()
        });
        a
    } else {
        Vec::new()
    };
    let moments = multipole::moments(&tree, &p.x, &p.m);
    let src = Sources {
        x: &p.x,
        m: &p.m,
        h: &p.h,
    };
    let (mut acc, mut phi, walk) = gravity::accelerations(&tree, &moments, src, &params, &a_old);
    for ((f, m), h) in phi.iter_mut().zip(&p.m).zip(&p.h) {
        *f += params.g * m * softening::potential_factor(0.0) / params.softening.length(*h);
    }
    if params.softening == Softening::Adaptive {
        for (a, c) in acc.iter_mut().zip(softening_correction(p, &list, params.g)) {
            *a += c;
        }
    }
    energy.self_gravity = 0.5 * phi.iter().zip(&p.m).map(|(f, m)| f * m).sum::<f64>();
    *stats = GravityStats {
        last: walk,
        particles: p.len(),
    };
    if let Some(i) = (0..acc.len()).find(|&i| !(acc[i].norm2().is_finite() && phi[i].is_finite())) {
        health.fail(Unphysical {
            system: NAME,
            particle: p.id[i],
            time: time.t,
            what: format!(
                "gravitational acceleration {:?}, potential {}",
                acc[i], phi[i]
            ),
            limit: false,
        });
    }
    p.grav = acc;
    p.phi = phi;
    let p = &*p;
    p.for_each_row(
        query.iter_mut().map(|(e, a, g, f)| (e, (a, g, f))),
        |slot, (mut a, mut g, mut f)| {
            a.0 += p.grav[slot];
            g.0 = p.grav[slot];
            f.0 = p.phi[slot];
        },
    );
    timings.record(NAME, start);
}

/// The real (not mirrored) neighbours of slot `i` with their separations `x_i - x_j`.
fn real_neighbours<'a, V: Vector>(
    p: &'a Particles<V>,
    list: &'a NeighbourList,
    i: usize,
) -> impl Iterator<Item = (usize, V, f64)> + 'a {
    list.of(i).iter().filter_map(move |&e| {
        let (j, image) = decode(e);
        (image == 0).then(|| {
            let dx = p.x[i] - p.x[j];
            (j, dx, dx.norm2().sqrt())
        })
    })
}

/// The adaptive-softening term of the acceleration of every slot.
fn softening_correction<V: Vector>(p: &Particles<V>, list: &NeighbourList, g: f64) -> Vec<V> {
    let d = V::D as f64;
    let zeta_over_omega = par_map(p.len(), |i| {
        let h = p.h[i];
        let mut sum = p.m[i] * softening::potential_deps(0.0, h);
        for (j, _, r) in real_neighbours(p, list, i) {
            sum += p.m[j] * softening::potential_deps(r, h);
        }
        -h / (d * p.rho[i]) * sum / p.omega[i]
    });
    par_map(p.len(), |i| {
        let inv_hi = 1.0 / p.h[i];
        let mut a = V::ZERO;
        for (j, dx, r) in real_neighbours(p, list, i) {
            if r == 0.0 {
                continue;
            }
            let w = zeta_over_omega[i] * kernel_dr::<V>(r, inv_hi)
                + zeta_over_omega[j] * kernel_dr::<V>(r, 1.0 / p.h[j]);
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
        world.resource_mut::<Settings>().self_gravity = Some(params);
        world.insert_resource(PotentialEnergy::default());
        world.insert_resource(GravityStats::default());
        let mut schedule = Schedule::default();
        schedule.add_systems((tree_rebuild::<DVec3>, gravity::<DVec3>).chain());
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
