//! Per-particle state: the one state of record. Every gas particle is one entity holding all
//! of these, so that all gas particles share one archetype and one table, whose rows the tree
//! rebuild keeps in tree order ([`crate::table`]); the pair loops read and write these columns
//! as slices.
//!
//! Units are whatever the scenario's are (the paper's problems are dimensionless); `u` is the
//! specific internal energy (the paper's `e`), `h` the smoothing length ([`crate::kernel`]).
//!
//! Each one-value component is `#[repr(transparent)]` and a [`Column`], so a column of them is
//! also a slice of plain values ([`values`], [`values_mut`]) for the tree and gravity code.

use crate::dim::Vector;
use bevy_ecs::prelude::Component;

/// Stable identifier written to every output (entities are not stable across runs).
#[derive(Component, Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
#[repr(transparent)]
pub struct ParticleId(pub u64);

#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct Position<V: Vector>(pub V);

#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct Velocity<V: Vector>(pub V);

#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct Mass(pub f64);

/// Specific internal energy `u` (the paper's `e`).
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct InternalEnergy(pub f64);

/// Smoothing length `h`; the kernel reaches `2h`.
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct SmoothingLength(pub f64);

#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct Density(pub f64);

#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct Pressure(pub f64);

#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct SoundSpeed(pub f64);

/// `dv/dt` from every force.
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct Acceleration<V: Vector>(pub V);

/// `du/dt` from every source.
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct EnergyRate(pub f64);

/// Grad-h factor `Omega_i = 1 + h_i/(D rho_i) sum_j m_j dW_ij/dh_i` (Springel & Hernquist 2002).
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct GradH(pub f64);

/// `div v` at the particle, from the density pass.
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct VelocityDivergence(pub f64);

/// `|curl v|` at the particle, from the density pass (zero in 1D).
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct VelocityCurl(pub f64);

/// Balsara factor `f_i` multiplying the artificial viscosity (1 when the switch is off).
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct SwitchFactor(pub f64);

/// `alpha_i` of a time-dependent viscosity switch (Morris-Monaghan, Cullen-Dehnen): state,
/// integrated from evaluation to evaluation; `SwitchFactor` is `alpha_i / alpha`.
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct ViscosityAlpha(pub f64);

/// `d(div v)/dt` following the particle, from the last two density passes (Cullen-Dehnen).
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct DivergenceRate(pub f64);

/// Fastest signal speed seen by the particle, for the Courant condition.
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct SignalSpeed(pub f64);

/// Gravitational acceleration (self-gravity and point masses): the part of `Acceleration`
/// that gravity contributes, written to snapshots.
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct GravityAcceleration<V: Vector>(pub V);

/// Specific gravitational potential `phi` (self-gravity and point masses).
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct Potential(pub f64);

/// `zeta_i / Omega_i` of the adaptive-softening term (see [`crate::systems::gravity`]), kept
/// for the neighbours of active particles with individual time steps.
#[derive(Component, Copy, Clone, Debug)]
#[repr(transparent)]
pub struct SofteningZeta(pub f64);

/// A point mass (an external body or a sink): an entity with `PointMass, Position, Velocity,
/// Mass, InternalEnergy (0), EnergyRate (0), Acceleration, SavedState, OpeningRates`, so the
/// integrator's systems move it with the gas, and no `SmoothingLength`, so no gas system sees it.
#[derive(Component, Copy, Clone, Debug, PartialEq)]
pub struct PointMass {
    pub id: u64,
    /// Softening length of its pull (support `2 softening`, see [`crate::gravity::softening`]).
    pub softening: f64,
    /// Moves under the gas's pull (a fixed body keeps its position and velocity).
    pub live: bool,
    /// Bound gas closer than this is accreted.
    pub accretion_radius: Option<f64>,
    /// Angular momentum of the accreted gas about the body's centre of mass (its spin), so
    /// that accretion conserves the total angular momentum.
    pub spin: glam::DVec3,
}

/// State at the start of the RK2 step: `x0, v0, u0`.
#[derive(Component, Copy, Clone, Debug)]
pub struct SavedState<V: Vector> {
    pub x: V,
    pub v: V,
    pub u: f64,
}

/// Several ranks with individual time steps: the Morton key and the position of the particle
/// at the last tree build. Until the next build the key fixes the particle's place in the
/// order of every rank's rows, as one process keeps its rows in the order of its last build
/// ([`crate::systems::tree_rebuild`]).
#[derive(Component, Copy, Clone, Debug, Default, PartialEq)]
pub struct Layout<V: Vector> {
    pub key: u64,
    pub x: V,
}

/// The derivatives a leapfrog step opened with, `a_n` and `(du/dt)_n`: the closing kick adds
/// `(a_n+1 - a_n) dt/2` to the velocity predicted with them.
#[derive(Component, Copy, Clone, Debug, PartialEq)]
pub struct OpeningRates<V: Vector> {
    pub a: V,
    pub du: f64,
}

impl<V: Vector> Default for OpeningRates<V> {
    fn default() -> Self {
        OpeningRates {
            a: V::ZERO,
            du: 0.0,
        }
    }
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

/// A component holding one plain value per particle.
///
/// # Safety
/// The component must be `#[repr(transparent)]` over `Value`.
pub unsafe trait Column: bevy_ecs::component::Component + Copy {
    type Value: Copy;
}

/// A column of components as the slice of their values.
pub fn values<C: Column>(column: &[C]) -> &[C::Value] {
    // SAFETY: `C` is `repr(transparent)` over `C::Value` (the trait's contract).
    unsafe { std::slice::from_raw_parts(column.as_ptr().cast(), column.len()) }
}

/// A mutable column of components as the slice of their values.
pub fn values_mut<C: Column>(column: &mut [C]) -> &mut [C::Value] {
    // SAFETY: as in `values`.
    unsafe { std::slice::from_raw_parts_mut(column.as_mut_ptr().cast(), column.len()) }
}

macro_rules! columns {
    ($($name:ident => $value:ty),* $(,)?) => {
        // SAFETY: each is declared `#[repr(transparent)]` over its value above.
        $(unsafe impl Column for $name { type Value = $value; })*
    };
}

columns! {
    ParticleId => u64,
    Mass => f64,
    InternalEnergy => f64,
    SmoothingLength => f64,
    Density => f64,
    Pressure => f64,
    SoundSpeed => f64,
    EnergyRate => f64,
    GradH => f64,
    VelocityDivergence => f64,
    VelocityCurl => f64,
    SwitchFactor => f64,
    ViscosityAlpha => f64,
    DivergenceRate => f64,
    SignalSpeed => f64,
    Potential => f64,
    SofteningZeta => f64,
}

// SAFETY: `repr(transparent)` over `V`.
unsafe impl<V: Vector> Column for Position<V> {
    type Value = V;
}
// SAFETY: `repr(transparent)` over `V`.
unsafe impl<V: Vector> Column for Velocity<V> {
    type Value = V;
}
// SAFETY: `repr(transparent)` over `V`.
unsafe impl<V: Vector> Column for Acceleration<V> {
    type Value = V;
}
// SAFETY: `repr(transparent)` over `V`.
unsafe impl<V: Vector> Column for GravityAcceleration<V> {
    type Value = V;
}

/// Spawn one particle with every component (one archetype for all), each starting with the
/// viscosity `alpha` (a time-dependent switch's `alpha_i` starts at full strength), and with
/// RK2's saved state only when the integrator is RK2 (no other reads it). Every column is
/// spawned here, at once: bevy sizes a table exactly only when it spawns a batch into it.
pub fn spawn_particles<V: Vector>(
    world: &mut bevy_ecs::world::World,
    init: &[ParticleInit<V>],
    alpha: f64,
    integrator: &crate::integrator::Integrator,
) {
    if integrator.is_rk2() {
        world.spawn_batch(init.iter().map(|p| {
            let saved = SavedState {
                x: p.x,
                v: p.v,
                u: p.u,
            };
            (core_bundle(p, alpha), saved)
        }));
    } else {
        world.spawn_batch(init.iter().map(|p| core_bundle(p, alpha)));
    }
}

/// The components every gas particle has.
fn core_bundle<V: Vector>(
    p: &ParticleInit<V>,
    alpha: f64,
) -> impl bevy_ecs::bundle::Bundle<Effect: bevy_ecs::bundle::NoBundleEffect> {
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
            GradH(1.0),
            VelocityDivergence(0.0),
            VelocityCurl(0.0),
        ),
        (
            SoundSpeed(0.0),
            Acceleration(V::ZERO),
            EnergyRate(0.0),
            SwitchFactor(1.0),
            ViscosityAlpha(alpha),
            DivergenceRate(0.0),
            SignalSpeed(0.0),
            GravityAcceleration(V::ZERO),
            Potential(0.0),
            SofteningZeta(0.0),
            OpeningRates::<V>::default(),
            crate::blocks::BlockStep::default(),
        ),
    )
}

/// Spawn a point mass at `x` moving with `v`.
pub fn spawn_point_mass<V: Vector>(
    world: &mut bevy_ecs::world::World,
    body: PointMass,
    x: V,
    v: V,
    m: f64,
) -> bevy_ecs::entity::Entity {
    world.spawn(point_mass_bundle(body, x, v, m)).id()
}

/// The components of a point mass.
pub fn point_mass_bundle<V: Vector>(
    body: PointMass,
    x: V,
    v: V,
    m: f64,
) -> impl bevy_ecs::bundle::Bundle {
    (
        body,
        Position(x),
        Velocity(v),
        Mass(m),
        InternalEnergy(0.0),
        EnergyRate(0.0),
        Acceleration(V::ZERO),
        SavedState { x, v, u: 0.0 },
        OpeningRates::<V>::default(),
    )
}
