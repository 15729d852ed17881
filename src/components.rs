//! Per-particle state. Every particle is one entity holding all of these, so that all
//! particles share one archetype (one table) and iterate in a stable order.
//!
//! Units are whatever the scenario's are (the paper's problems are dimensionless); `u` is the
//! specific internal energy (the paper's `e`), `h` the smoothing length with kernel support `2h`.

use crate::dim::Vector;
use bevy_ecs::prelude::Component;

/// Stable identifier written to every output (entities are not stable across runs).
#[derive(Component, Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct ParticleId(pub u64);

#[derive(Component, Copy, Clone, Debug)]
pub struct Position<V: Vector>(pub V);

#[derive(Component, Copy, Clone, Debug)]
pub struct Velocity<V: Vector>(pub V);

#[derive(Component, Copy, Clone, Debug)]
pub struct Mass(pub f64);

/// Specific internal energy `u` (the paper's `e`).
#[derive(Component, Copy, Clone, Debug)]
pub struct InternalEnergy(pub f64);

/// Smoothing length `h`; the kernel reaches `2h`.
#[derive(Component, Copy, Clone, Debug)]
pub struct SmoothingLength(pub f64);

#[derive(Component, Copy, Clone, Debug)]
pub struct Density(pub f64);

#[derive(Component, Copy, Clone, Debug)]
pub struct Pressure(pub f64);

#[derive(Component, Copy, Clone, Debug)]
pub struct SoundSpeed(pub f64);

/// `dv/dt` from every force.
#[derive(Component, Copy, Clone, Debug)]
pub struct Acceleration<V: Vector>(pub V);

/// `du/dt` from every source.
#[derive(Component, Copy, Clone, Debug)]
pub struct EnergyRate(pub f64);

/// Balsara factor `f_i` multiplying the artificial viscosity (1 when the switch is off).
#[derive(Component, Copy, Clone, Debug)]
pub struct SwitchFactor(pub f64);

/// Fastest signal speed seen by the particle, for the Courant condition.
#[derive(Component, Copy, Clone, Debug)]
pub struct SignalSpeed(pub f64);

/// State at the start of the RK2 step: `x0, v0, u0`.
#[derive(Component, Copy, Clone, Debug)]
pub struct SavedState<V: Vector> {
    pub x: V,
    pub v: V,
    pub u: f64,
}

/// The initial values of one particle, from which all components are spawned.
#[derive(Copy, Clone, Debug)]
pub struct ParticleInit<V: Vector> {
    pub id: u64,
    pub x: V,
    pub v: V,
    pub m: f64,
    pub u: f64,
    pub h: f64,
}

/// Spawn one particle with every component (one archetype for all).
pub fn spawn_particles<V: Vector>(world: &mut bevy_ecs::world::World, init: &[ParticleInit<V>]) {
    world.spawn_batch(init.iter().map(|p| {
        (
            (
                ParticleId(p.id),
                Position(p.x),
                Velocity(p.v),
                Mass(p.m),
                InternalEnergy(p.u),
                SmoothingLength(p.h),
                Density(0.0),
                Pressure(0.0),
            ),
            (
                SoundSpeed(0.0),
                Acceleration(V::ZERO),
                EnergyRate(0.0),
                SwitchFactor(1.0),
                SignalSpeed(0.0),
                SavedState {
                    x: p.x,
                    v: p.v,
                    u: p.u,
                },
            ),
        )
    }));
}
