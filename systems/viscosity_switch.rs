//! Balsara switch: `f_i = |div v|_i / (|div v|_i + |curl v|_i + 0.0001 c_i / h_i)` with
//!
//! `div v_i = -1/rho_i sum_j m_j (v_i - v_j) . grad_i W(r_ij, h_i)`,
//! `curl v_i = -1/rho_i sum_j m_j (v_i - v_j) x grad_i W(r_ij, h_i)`
//!
//! (the curl vanishes identically in 1D). Runs only when the scenario asks for the switch;
//! otherwise `f_i = 1`.
//!
//! Reads: `Particles` (`x, v, m, h, rho, c`), `NeighbourList`, `Domain`.
//! Writes: `Particles` (`f`), `SwitchFactor`.

use crate::components::SwitchFactor;
use crate::dim::Vector;
use crate::domain::Domain;
use crate::kernel::grad;
use crate::pairs::{PairContext, par_map};
use crate::particles::Particles;
use crate::resources::{NeighbourList, Timings};
use bevy_ecs::prelude::*;
use glam::DVec3;
use std::time::Instant;

pub const NAME: &str = "viscosity_switch";

/// `(div v, |curl v|)` of slot `i`.
pub fn div_curl<V: Vector>(ctx: &PairContext<V>, i: usize) -> (f64, f64) {
    let p = ctx.particles;
    let inv_h = 1.0 / p.h[i];
    let mut div = 0.0;
    let mut curl = DVec3::ZERO;
    ctx.for_each_pair(i, |pair| {
        let g = grad(pair.dx, pair.r, inv_h);
        let m = p.m[pair.j];
        div -= m * pair.dv.dot(g);
        curl -= V::cross3(pair.dv, g) * m;
    });
    (div / p.rho[i], curl.length() / p.rho[i])
}

pub fn viscosity_switch<V: Vector>(
    mut query: Query<(Entity, &mut SwitchFactor)>,
    mut particles: ResMut<Particles<V>>,
    list: Res<NeighbourList>,
    domain: Res<Domain<V>>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let f = {
        let ctx = PairContext {
            particles: &particles,
            neighbours: &list,
            domain: &domain,
        };
        par_map(particles.len(), |i| {
            let (div, curl) = div_curl(&ctx, i);
            let floor = 1e-4 * ctx.particles.c[i] / ctx.particles.h[i];
            let denom = div.abs() + curl + floor;
            if denom > 0.0 { div.abs() / denom } else { 1.0 }
        })
    };
    particles.f = f;
    let p = &*particles;
    p.for_each_row(query.iter_mut(), |slot, mut s| s.0 = p.f[slot]);
    timings.record(NAME, start);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::AxisBoundary;
    use crate::systems::testing::{lattice_2d, world_with};
    use crate::systems::{
        density::density, eos::eos, neighbours::neighbours, tree_rebuild::tree_rebuild,
    };
    use glam::DVec2;

    fn switch_in_centre(vel: impl Fn(DVec2) -> DVec2) -> (f64, f64, f64) {
        let n = 30;
        let init = lattice_2d(n, 1.0 / n as f64, 1.0, 1.0, vel);
        let mut world = world_with(&init, Domain::new([AxisBoundary::Open; 3]));
        let mut schedule = Schedule::default();
        schedule.add_systems(
            (
                tree_rebuild::<DVec2>,
                neighbours::<DVec2>,
                density::<DVec2>,
                eos::<DVec2>,
                viscosity_switch::<DVec2>,
            )
                .chain(),
        );
        schedule.run(&mut world);
        let p = world.resource::<Particles<DVec2>>();
        let list = world.resource::<NeighbourList>();
        let domain = world.resource::<Domain<DVec2>>();
        let ctx = PairContext {
            particles: p,
            neighbours: list,
            domain,
        };
        let centre = (0..p.len())
            .min_by(|&a, &b| {
                let da = (p.x[a] - DVec2::splat(0.5)).length();
                let db = (p.x[b] - DVec2::splat(0.5)).length();
                da.total_cmp(&db)
            })
            .unwrap();
        let (div, curl) = div_curl(&ctx, centre);
        (p.f[centre], div, curl)
    }

    #[test]
    fn pure_rotation_switches_viscosity_off() {
        let (f, div, curl) = switch_in_centre(|x| {
            let r = x - DVec2::splat(0.5);
            DVec2::new(-r.y, r.x)
        });
        assert!(f < 1e-3, "f = {f}");
        assert!(div.abs() < 1e-8);
        // The SPH estimate on a lattice with h = 1.2 dx is within 1% of the exact 2.
        assert!((curl - 2.0).abs() < 2e-2, "curl = {curl}");
    }

    #[test]
    fn pure_compression_keeps_viscosity_on() {
        let (f, div, curl) = switch_in_centre(|x| -(x - DVec2::splat(0.5)));
        assert!(f > 0.999, "f = {f}");
        assert!((div + 2.0).abs() < 2e-2, "div = {div}");
        assert!(curl < 1e-8);
    }
}
