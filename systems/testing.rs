//! Worlds for the systems' unit tests.

use crate::components::{ParticleInit, spawn_particles};
use crate::dim::{DVec1, Vector};
use crate::domain::Domain;
use crate::particles::Particles;
use crate::resources::{Health, NeighbourList, Settings, SimTime, Timings};
use crate::tree::Tree;
use bevy_ecs::prelude::*;
use glam::DVec2;

/// A world holding `init` and every resource the systems need, with default settings.
pub fn world_with<V: Vector>(init: &[ParticleInit<V>], domain: Domain<V>) -> World {
    let mut world = World::new();
    spawn_particles(&mut world, init);
    world.insert_resource(Settings::default());
    world.insert_resource(domain);
    world.insert_resource(Particles::<V>::default());
    world.insert_resource(Tree::<V>::default());
    world.insert_resource(NeighbourList::default());
    world.insert_resource(Timings::default());
    world.insert_resource(Health::default());
    world.insert_resource(SimTime::default());
    world
}

/// `n` particles at `(k + 1/2) dx` with density `rho` and specific energy `u`, `h = 1.2 dx`.
pub fn lattice_1d(n: usize, dx: f64, rho: f64, u: f64) -> Vec<ParticleInit<DVec1>> {
    (0..n)
        .map(|k| ParticleInit {
            id: k as u64,
            x: DVec1((k as f64 + 0.5) * dx),
            v: DVec1(0.0),
            m: rho * dx,
            u,
            h: 1.2 * dx,
        })
        .collect()
}

/// An `n x n` square lattice of spacing `dx` filling `[0, n dx]^2`, velocities from `vel`.
pub fn lattice_2d(
    n: usize,
    dx: f64,
    rho: f64,
    u: f64,
    vel: impl Fn(DVec2) -> DVec2,
) -> Vec<ParticleInit<DVec2>> {
    let mut out = Vec::with_capacity(n * n);
    for a in 0..n {
        for b in 0..n {
            let x = DVec2::new((a as f64 + 0.5) * dx, (b as f64 + 0.5) * dx);
            out.push(ParticleInit {
                id: out.len() as u64,
                x,
                v: vel(x),
                m: rho * dx * dx,
                u,
                h: 1.2 * dx,
            });
        }
    }
    out
}
