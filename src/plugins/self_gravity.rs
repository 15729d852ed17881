//! Self-gravity of the gas: the tree walk of [`crate::systems::gravity`] in `Phase::Gravity`,
//! with the potential and gravitational acceleration in every HDF5 snapshot.
//!
//! Resources: `gravity::Method` (from the scenario's `gravity` section, an `Opening::Auto`
//! resolved for the run's dimension), `PotentialEnergy`, `GravityStats`. With an opening that
//! scales by the last acceleration (relative, FMM), the column `PreviousGravity`, set in
//! `Phase::Remember` and kept in checkpoints.

use super::persist::Persist;
use super::point_masses::PointMassSpec;
use super::{App, Plugin, Summary};
use crate::components::{GravityAcceleration, Potential};
use crate::dim::Vector;
use crate::gravity::{Method, Opening, Softening};
use crate::io::binary::{Reader, Writer};
use crate::io::fields::{FieldInfo, OutputField, scalars, vectors};
use crate::problem::{Path, Problem, num, positive};
use crate::resources::PotentialEnergy;
use crate::sets::Phase;
use crate::systems::gravity::{self, GravityStats, PreviousGravity};
use crate::with_kernel;
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

/// Gravity: the tree self-gravity of the gas and/or point masses. Open boundaries only (no
/// periodic images: there is no Ewald summation); walls' mirror images do not attract.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Gravity {
    /// `G`.
    pub constant: f64,
    /// The gas attracts itself (the tree walk); `false` leaves only the point masses.
    pub self_gravity: bool,
    pub opening: Opening,
    /// Quadrupole moments besides the monopoles.
    pub quadrupole: bool,
    pub softening: Softening,
    pub point_masses: Vec<PointMassSpec>,
}

impl Default for Gravity {
    fn default() -> Self {
        Gravity {
            constant: 1.0,
            self_gravity: true,
            opening: Opening::Auto,
            quadrupole: true,
            softening: Softening::Adaptive,
            point_masses: Vec::new(),
        }
    }
}

impl Gravity {
    /// What is wrong with the section in a run of dimension `dim`, at `at`.
    pub fn problems(&self, at: &Path, dim: usize, out: &mut Vec<Problem>) {
        positive(out, at.field("constant"), "constant", self.constant);
        match self.opening {
            Opening::Auto => {}
            Opening::Geometric { theta } => {
                opening_angle(out, at, theta, (0.0..=1.0).contains(&theta), "[0, 1]")
            }
            Opening::Relative { alpha } => positive(out, at.field("opening"), "alpha", alpha),
            Opening::Fmm { alpha, theta } => {
                positive(out, at.field("opening"), "alpha", alpha);
                opening_angle(out, at, theta, theta > 0.0 && theta < 1.0, "(0, 1)");
            }
        }
        if let Softening::Fixed(e) = self.softening {
            positive(out, at.field("softening"), "softening length", e);
        }
        for (k, pm) in self.point_masses.iter().enumerate() {
            pm.problems(&at.field("point_masses").index(k), dim, out);
        }
    }
}

/// The opening's `theta`, refused unless finite and `inside` the interval `shown`.
fn opening_angle(out: &mut Vec<Problem>, path: &Path, theta: f64, inside: bool, shown: &str) {
    if !(theta.is_finite() && inside) {
        out.push(Problem {
            path: path.field("opening"),
            message: format!("theta must be in {shown}, got {}", num(theta)),
        });
    }
}

pub struct SelfGravity {
    pub method: Method,
}

impl Persist for PreviousGravity {
    const SECTION: &'static str = "self-gravity: previous |g|";
    const VERSION: u32 = 1;
    fn save(&self, w: &mut Writer) {
        w.f64(self.0);
    }
    fn load(r: &mut Reader) -> Result<Self, String> {
        r.f64().map(PreviousGravity)
    }
}

/// The tree interactions per particle in the last walk (nodes, pairs).
fn summary(world: &mut World) -> Summary {
    let stats = world.resource::<GravityStats>();
    let n = stats.particles.max(1) as f64;
    let (nodes, pairs) = (stats.last.nodes as f64 / n, stats.last.pairs as f64 / n);
    let mut summary = Summary {
        lines: vec![format!(
            "gravity: {nodes:.0} nodes and {pairs:.0} particles per particle in the last walk"
        )],
        entries: vec![(
            "gravity_interactions_per_particle",
            serde_json::json!([nodes, pairs]),
        )],
    };
    if let Some(i) = stats.imported {
        let per = |k: u64| k as f64 / n;
        summary.lines.push(format!(
            "gravity on the ranks: each walk imported {:.3} nodes and {:.3} particles of \
             the others' per particle solved, {:.0} bytes",
            per(i.nodes),
            per(i.particles),
            per(i.bytes)
        ));
        summary.entries.push((
            "gravity_imported_per_particle",
            serde_json::json!([per(i.nodes), per(i.particles), per(i.bytes)]),
        ));
    }
    summary
}

/// The gravity fields every gravitating run writes, and the energy its forces add to.
pub fn gravitating<V: Vector>(app: &mut App<V>) {
    app.world.init_resource::<PotentialEnergy>();
    app.field(OutputField {
        info: FieldInfo {
            name: "Potentials",
            description: "Specific gravitational potentials of the particles",
            units: (0.0, 2.0, -2.0),
        },
        read: scalars::<Potential>,
    });
    app.field(OutputField {
        info: FieldInfo {
            name: "GravitationalAccelerations",
            description: "Gravitational accelerations of the particles (self-gravity and point masses)",
            units: (0.0, 1.0, -2.0),
        },
        read: vectors::<V, GravityAcceleration<V>>,
    });
}

impl<V: Vector> Plugin<V> for SelfGravity {
    fn name(&self) -> &'static str {
        "self-gravity"
    }

    fn systems(&self) -> Vec<&'static str> {
        vec![gravity::NAME]
    }

    fn build(&self, app: &mut App<V>) {
        let method = Method {
            opening: self.method.opening.for_dimension(V::D),
            ..self.method
        };
        app.world.insert_resource(method);
        app.world.init_resource::<GravityStats>();
        app.summary(summary);
        gravitating(app);
        if matches!(
            method.opening,
            Opening::Relative { .. } | Opening::Fmm { .. }
        ) {
            app.column(PreviousGravity(0.0));
            app.keep_column::<PreviousGravity>();
            app.derivatives
                .add_systems(gravity::remember_gravity::<V>.in_set(Phase::Remember));
        }
        with_kernel!(app.kernel(), K => {
            app.derivatives
                .add_systems(gravity::gravity::<V, K>.in_set(Phase::Gravity));
        });
    }
}
