//! The scenario's `gravity` and `collapse` sections: the settings of the self-gravity,
//! point-mass, sink and collapse-guard plug-ins (written here, where the gravity code lives,
//! and read by the scenario's schema).

use bevy_ecs::prelude::Resource;
use serde::{Deserialize, Serialize};

/// Gravity: the tree self-gravity of the gas and/or point masses. Open boundaries only (no
/// periodic images: there is no Ewald summation); walls' mirror images do not attract.
#[derive(Resource, Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Gravity {
    /// `G`.
    pub constant: f64,
    /// The gas attracts itself (the tree walk); `false` leaves only the point masses.
    pub self_gravity: bool,
    pub opening: super::Opening,
    /// Quadrupole moments besides the monopoles.
    pub quadrupole: bool,
    pub softening: super::Softening,
    pub point_masses: Vec<PointMassSpec>,
}

impl Default for Gravity {
    fn default() -> Self {
        Gravity {
            constant: 1.0,
            self_gravity: true,
            opening: super::Opening::Auto,
            quadrupole: true,
            softening: super::Softening::Adaptive,
            point_masses: Vec::new(),
        }
    }
}

/// A softened point mass.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PointMassSpec {
    pub mass: f64,
    /// One entry per dimension.
    pub position: Vec<f64>,
    /// One entry per dimension (default at rest); a fixed mass must be at rest.
    #[serde(default)]
    pub velocity: Vec<f64>,
    /// Softening length (the pull is Newtonian beyond twice it).
    pub softening: f64,
    /// Moves under the gas's pull; otherwise fixed in place.
    #[serde(default)]
    pub live: bool,
    /// Accrete bound gas closer than this.
    #[serde(default)]
    pub accretion_radius: Option<f64>,
}

/// What to do when a collapse runs away: stop cleanly (final snapshot, exit status 0) when a
/// bound is crossed, and/or hand the densest gas to a sink.
#[derive(Resource, Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct Collapse {
    pub max_density: Option<f64>,
    pub min_dt: Option<f64>,
    pub sinks: Option<Sinks>,
}

/// Gas denser than `density` becomes a sink (a live point mass) with the gas within `radius`;
/// the sink accretes bound gas within `radius` from then on.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sinks {
    pub density: f64,
    pub radius: f64,
}
