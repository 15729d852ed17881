//! External potentials: fixed fields `phi(x)` that pull the gas (and live point masses) with
//! `a = -grad phi`, one plug-in file each, all through the same two systems:
//! [`crate::systems::external_potential`] (`Phase::External`: adds `a`, `phi` and the energy
//! `sum m phi`) and [`crate::systems::potential_step`] (`StepPhase::Limit`: every particle's
//! step below `timestep` times the potential's dynamical time at the particle).
//!
//! The fields are three-dimensional; a 1D or 2D run is a line or a sheet through the centre
//! (`z = 0`), as the gravity of the paper's disks is. `G` is the scenario's
//! `gravity.constant` (1 without a `gravity` section), the run's
//! [`crate::resources::GravitationalConstant`].
//!
//! To add one: a file here with its settings (a struct deriving serde), its [`Law`]
//! ([`crate::gravity::external`]) and a
//! [`PhysicsSettings`] for its validation, and one line in [`super::physics`].

pub mod disk_patch;
pub mod hernquist;
pub mod isothermal_sphere;
pub mod nfw;
pub mod point_mass;

use super::{App, PhysicsSettings, Plugin};
use crate::dim::Vector;
pub use crate::gravity::external::{External, Law, offset, orbital_time, radial};
use crate::sets::{Phase, StepPhase};
use crate::systems::{external_potential, potential_step};
use bevy_ecs::prelude::*;

/// Install potential `law`: its resource, the gravitational fields and energy, its systems.
pub fn build<V: Vector, P: Law>(law: &P, app: &mut App<V>) {
    app.world.insert_resource(External { law: law.clone() });
    super::self_gravity::gravitating(app);
    app.derivatives
        .add_systems(external_potential::external_potential::<V, P>.in_set(Phase::External));
    app.step
        .add_systems(potential_step::potential_step::<V, P>.in_set(StepPhase::Limit));
}

/// The systems' names, for the run report.
pub fn systems() -> Vec<&'static str> {
    vec![external_potential::NAME, potential_step::NAME]
}

/// Every law is a plug-in of the same systems.
impl<V: Vector, P: Law + PhysicsSettings> Plugin<V> for P {
    fn name(&self) -> &'static str {
        P::NAME
    }

    fn systems(&self) -> Vec<&'static str> {
        systems()
    }

    fn build(&self, app: &mut App<V>) {
        build(self, app)
    }
}

/// What is wrong with a law's settings: each of `positives` must be finite and > 0, the
/// centre at most three finite coordinates, the step fraction in `(0, 1]`.
pub fn problems(
    positives: &[(&'static str, f64)],
    centre: &[f64],
    timestep: Option<f64>,
) -> Vec<(&'static str, String)> {
    let mut out = Vec::new();
    for &(field, value) in positives {
        if !(value.is_finite() && value > 0.0) {
            out.push((field, format!("{field} must be > 0, got {value}")));
        }
    }
    if centre.len() > 3 || centre.iter().any(|c| !c.is_finite()) {
        out.push((
            "centre",
            format!("centre must be at most 3 finite coordinates, got {centre:?}"),
        ));
    }
    if let Some(f) = timestep
        && !(f > 0.0 && f <= 1.0)
    {
        out.push(("timestep", format!("timestep must be in (0, 1], got {f}")));
    }
    out
}

#[cfg(test)]
pub mod orbits {
    //! A test particle's orbit by the kick-drift-kick leapfrog, the integrator of the runs.
    use super::Law;
    use glam::DVec3;

    /// The largest relative drifts of the energy and of `|L|` over `steps` steps of `dt` from
    /// `(x, v)`, and where it ends.
    pub fn drift<P: Law>(law: &P, x: DVec3, v: DVec3, dt: f64, steps: usize) -> (f64, f64, DVec3) {
        let energy = |x: DVec3, v: DVec3| 0.5 * v.length_squared() + law.field(x, 1.0).1;
        let (e0, l0) = (energy(x, v), x.cross(v).length());
        let (mut x, mut v) = (x, v);
        let mut a = law.field(x, 1.0).0;
        let (mut de, mut dl) = (0.0f64, 0.0f64);
        for _ in 0..steps {
            v += a * (0.5 * dt);
            x += v * dt;
            a = law.field(x, 1.0).0;
            v += a * (0.5 * dt);
            de = de.max(((energy(x, v) - e0) / e0).abs());
            dl = dl.max(((x.cross(v).length() - l0) / l0.max(1e-300)).abs());
        }
        (de, dl, x)
    }

    /// A circular orbit from `x0` at `v0` (perpendicular, at the circular speed) keeps its
    /// energy to 1e-6 and `|L|` to 1e-12 and is back at `x0` after ten periods.
    pub fn closes_after_ten_circular_orbits<P: Law>(law: &P, x0: DVec3, v0: DVec3) {
        let period = 2.0 * std::f64::consts::PI * x0.length() / v0.length();
        let steps = 10 * 20_000;
        let (de, dl, x) = drift(law, x0, v0, 10.0 * period / steps as f64, steps);
        assert!(de < 1e-6 && dl < 1e-12, "{de} {dl}");
        assert!((x - x0).length() < 1e-4 * x0.length(), "{x}");
    }

    /// The pull is minus the potential's gradient, by central differences at `x`.
    pub fn is_the_gradient<P: Law>(law: &P, x: DVec3) {
        let (a, _) = law.field(x, 1.0);
        let e = 1e-6;
        for k in 0..3 {
            let mut d = DVec3::ZERO;
            d[k] = e;
            let grad = (law.field(x + d, 1.0).1 - law.field(x - d, 1.0).1) / (2.0 * e);
            assert!(
                (a[k] + grad).abs() < 1e-7 * (1.0 + a.length()),
                "axis {k}: a = {}, -grad phi = {}",
                a[k],
                -grad
            );
        }
    }
}
