//! An external potential's law, the pure physics of a fixed field `phi(x)` with pull
//! `a = -grad phi`, and the resource that puts one in the world; the laws themselves are
//! plug-ins ([`crate::plugins::potentials`]), and [`crate::systems::external_potential`]
//! applies them.

use crate::dim::Vector;
use bevy_ecs::prelude::Resource;

/// An external potential's field.
pub trait Law: Clone + Send + Sync + 'static {
    /// The plug-in's name in the run log.
    const NAME: &'static str;

    /// `(a, phi)` at `x` for the gravitational constant `g`.
    fn field<V: Vector>(&self, x: V, g: f64) -> (V, f64);

    /// The time in which the field turns a particle at `x` around (an orbit's `1/Omega`).
    fn dynamical_time<V: Vector>(&self, x: V, g: f64) -> f64;

    /// The step's fraction of [`Self::dynamical_time`], when the scenario sets one (else the
    /// integrator's `acceleration` factor, as for point masses).
    fn timestep(&self) -> Option<f64>;
}

/// A potential in the world (its `G` is the run's
/// [`crate::resources::GravitationalConstant`]).
#[derive(Resource, Clone)]
pub struct External<P: Law> {
    pub law: P,
}

/// `x - centre` from a centre of one entry per dimension (missing ones 0).
pub fn offset<V: Vector>(x: V, centre: &[f64]) -> V {
    x - V::from_fn(|a| centre.get(a).copied().unwrap_or(0.0))
}

/// `(a, phi)` of a spherical field whose inward pull at radius `r` is `pull(r).0` and whose
/// potential is `pull(r).1`, at offset `d` from its centre (no pull at the centre itself).
pub fn radial<V: Vector>(d: V, pull: impl Fn(f64) -> (f64, f64)) -> (V, f64) {
    let r = d.norm2().sqrt();
    let (g, phi) = pull(r);
    if r > 0.0 {
        (d * (-g / r), phi)
    } else {
        (V::ZERO, phi)
    }
}

/// `sqrt(r / g(r))` (`1/Omega` of a circular orbit) at `max(r, scale)`.
pub fn orbital_time(r: f64, scale: f64, pull: impl Fn(f64) -> f64) -> f64 {
    let r = r.max(scale);
    (r / pull(r)).sqrt()
}
