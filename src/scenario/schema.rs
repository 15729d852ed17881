//! The scenario file: what to simulate, in RON. Unknown keys are refused; every setting
//! not given takes the default written here (the paper's values), and the run writes the
//! resolved scenario, defaults included, into its output folder.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

pub use super::quantity::Quantity;
pub use crate::domain::{Boundaries, Boundary};
pub use crate::exact::settings::{Primitive, Verify};
pub use crate::hydro::eos::Eos;
pub use crate::hydro::settings::{
    ConductionSignal, Conductivity, EquationOfState, Hydro, SwitchKind, Viscosity, default_gamma,
};
pub use crate::integrator::{CourantSignal, Integrator};
pub use crate::io::map_spec::{Colours, FieldKind, MapSpec};
pub use crate::kernel::KernelKind;
pub use crate::plugins::collapse_guard::Collapse;
pub use crate::plugins::physics::Physics;
pub use crate::plugins::point_masses::PointMassSpec;
pub use crate::plugins::self_gravity::Gravity;
pub use crate::plugins::sinks::Sinks;

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    /// 1, 2 or 3.
    pub dimension: u8,
    /// The ideal gas's adiabatic index (also what turns the regions' pressures into `u`).
    #[serde(default = "default_gamma")]
    pub gamma: f64,
    /// The equation of state; none: the ideal gas of `gamma`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eos: Option<Eos>,
    pub end_time: f64,
    pub regions: Vec<Region>,
    #[serde(default)]
    pub boundaries: Boundaries,
    #[serde(default)]
    pub hydro: Hydro,
    #[serde(default)]
    pub integrator: Integrator,
    #[serde(default)]
    pub outputs: Outputs,
    #[serde(default)]
    pub gravity: Option<Gravity>,
    #[serde(default)]
    pub collapse: Collapse,
    #[serde(default)]
    pub verify: Option<Verify>,
    /// Measurements taken at every snapshot (2D).
    #[serde(default)]
    pub measure: Vec<crate::measure::Measure>,
    /// Optional physics by plug-in, each at most once (self-gravity, point masses, sinks and
    /// the collapse guard come from the `gravity` and `collapse` sections).
    #[serde(default)]
    pub physics: Vec<Physics>,
    /// Named expressions of the position that the regions' profiles may use by name
    /// (`{"vphi": "if(r < 0.2, 5*r, 0)"}`); a definition may use earlier-resolved others.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub definitions: BTreeMap<String, String>,
    /// The units of the scenario's numbers, for the snapshots' metadata
    /// ([`crate::io::units`]); none: dimensionless.
    #[serde(default)]
    pub units: Option<crate::io::units::Units>,
}

/// Gas filling a shape, placed on a lattice, or read from a particle file.
///
/// Regions may not overlap unless one of the two says `superpose: true`; then both keep their
/// particles where they overlap, and the densities add. A file region (`FromFile`) is taken
/// as it is: it needs no `spacing`, `lattice` or `state`, and is not checked for overlap.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub shape: Shape,
    /// Distance between neighbouring lattice sites; a particle's mass is its density times
    /// `spacing^D`. Required for a lattice region.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        with = "plain_option"
    )]
    pub spacing: Option<f64>,
    #[serde(default, skip_serializing_if = "is_default")]
    pub lattice: Lattice,
    /// Required for a lattice region.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        with = "plain_option"
    )]
    pub state: Option<State>,
    #[serde(default, skip_serializing_if = "is_default")]
    pub superpose: bool,
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// An optional field written as its plain value (`spacing: 0.01`, not `Some(0.01)`), and left
/// out when absent.
mod plain_option {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer, T: Serialize>(v: &Option<T>, s: S) -> Result<S::Ok, S::Error> {
        match v {
            Some(x) => x.serialize(s),
            None => s.serialize_none(),
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>, T: Deserialize<'de>>(
        d: D,
    ) -> Result<Option<T>, D::Error> {
        T::deserialize(d).map(Some)
    }
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Shape {
    /// The box `min <= x < max` (one entry per dimension).
    Box { min: Vec<f64>, max: Vec<f64> },
    /// `|x - centre| < radius`: a disk in 2D, a sphere in 3D. The lattice is laid over the
    /// bounding box `centre -+ radius` and cut to the ball.
    Ball { centre: Vec<f64>, radius: f64 },
    /// `inner <= |x - centre| < outer` in 2D: a ring.
    Annulus {
        centre: Vec<f64>,
        inner: f64,
        outer: f64,
    },
    /// `inner <= |x - centre| < outer` in 3D: a spherical shell.
    Shell {
        centre: Vec<f64>,
        inner: f64,
        outer: f64,
    },
    /// The gas particles of a file ([`crate::io::ics`]): a SWIFT or GADGET HDF5 file
    /// (`PartType0`), or a nebula snapshot (HDF5 or CSV). A relative path is taken from the
    /// scenario file's folder.
    FromFile { path: String },
}

impl Shape {
    /// The centre and the inner and outer radii of a round shape.
    fn radial(&self) -> Option<(&[f64], f64, f64)> {
        match self {
            Shape::Ball { centre, radius } => Some((centre, 0.0, *radius)),
            Shape::Annulus {
                centre,
                inner,
                outer,
            }
            | Shape::Shell {
                centre,
                inner,
                outer,
            } => Some((centre, *inner, *outer)),
            Shape::Box { .. } | Shape::FromFile { .. } => None,
        }
    }

    /// The bounding box `(min, max)`; `None` for a file, known only once it is read.
    pub fn bounds(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        if let Shape::Box { min, max } = self {
            return Some((min.clone(), max.clone()));
        }
        let (centre, _, outer) = self.radial()?;
        Some((
            centre.iter().map(|c| c - outer).collect(),
            centre.iter().map(|c| c + outer).collect(),
        ))
    }

    /// Whether the interiors of two shapes meet (never, for a file, which is not checked).
    pub fn overlaps(&self, other: &Shape) -> bool {
        let distance = |a: &[f64], b: &[f64]| -> f64 {
            a.iter()
                .zip(b)
                .map(|(x, y)| (x - y).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        match (self, other) {
            (Shape::FromFile { .. }, _) | (_, Shape::FromFile { .. }) => false,
            (Shape::Box { min: a0, max: a1 }, Shape::Box { min: b0, max: b1 }) => a0
                .iter()
                .zip(a1)
                .zip(b0.iter().zip(b1))
                .all(|((a0, a1), (b0, b1))| a0.max(*b0) < a1.min(*b1)),
            (round, Shape::Box { min, max }) | (Shape::Box { min, max }, round) => {
                let (centre, inner, outer) = round.radial().expect("a round shape");
                // The box's nearest point must be inside the outer circle and its farthest
                // outside the inner one.
                let (mut near, mut far) = (0.0, 0.0);
                for (c, (lo, hi)) in centre.iter().zip(min.iter().zip(max)) {
                    near += (c - c.clamp(*lo, hi.max(*lo))).powi(2);
                    far += (c - lo).abs().max((c - hi).abs()).powi(2);
                }
                near < outer * outer && far > inner * inner
            }
            (a, b) => {
                let (c1, in1, out1) = a.radial().expect("a round shape");
                let (c2, in2, out2) = b.radial().expect("a round shape");
                let d = distance(c1, c2);
                // Apart, or one inside the other's hole.
                let apart = d >= out1 + out2;
                let in_hole = d + out2 <= in1 || d + out1 <= in2;
                !(apart || in_hole)
            }
        }
    }

    pub fn contains(&self, x: &[f64]) -> bool {
        match self.radial() {
            None => true,
            Some((centre, inner, outer)) => {
                let r2 = x
                    .iter()
                    .zip(centre)
                    .map(|(a, c)| (a - c) * (a - c))
                    .sum::<f64>();
                r2 < outer * outer && r2 >= inner * inner
            }
        }
    }
}

/// How a region's particles are placed. Every lattice has one particle per `spacing^D` of
/// volume, so the particle mass is `rho * spacing^D` (for `Random`, `rho V / N`).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum Lattice {
    /// Rows: particles at `min + (k + 1/2) spacing` along every axis (square / cubic).
    #[default]
    Regular,
    /// The paper's "chessboard": rows along x at `(k + 1/4)` and `(k + 3/4)` spacings in
    /// turn; in 3D each layer is such a plane and alternate layers are also shifted by half a
    /// spacing in y (the body-centred analogue). Use an even number of rows across a periodic
    /// axis, so the pattern closes on itself.
    Staggered,
    /// `Staggered`, then each coordinate of each particle shifted by a random amount from
    /// `[0, fraction * spacing)` (the paper: 1/4), from a seeded generator.
    StaggeredRandom {
        #[serde(default = "default_fraction")]
        fraction: f64,
        #[serde(default)]
        seed: u64,
    },
    /// `V / spacing^D` particles placed uniformly at random (seeded); noisy as `N^-1/2`.
    Random {
        #[serde(default)]
        seed: u64,
    },
}

fn default_fraction() -> f64 {
    0.25
}

/// Gas state of a region. Density, pressure (or internal energy) and velocity are numbers or
/// expressions of the position ([`crate::scenario::profile`]), evaluated at each particle;
/// the rotation, if given, is added to the velocity.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct State {
    pub density: Quantity,
    /// One entry per dimension.
    pub velocity: Vec<Quantity>,
    /// Give `pressure` or `internal_energy` (the specific `u`), not both.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        with = "plain_option"
    )]
    pub pressure: Option<Quantity>,
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        with = "plain_option"
    )]
    pub internal_energy: Option<Quantity>,
    #[serde(default)]
    pub rotation: Option<Rotation>,
    /// Where the expressions' `r` and `phi` are measured from (default: the origin).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub centre: Vec<f64>,
}

/// Rotation about the z axis through `centre`: `v += omega(phi) z x (x - centre)`, with
/// `omega(phi) = omega (1 + amplitude sin(m phi))`, `phi` the polar angle about `centre`.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Rotation {
    pub omega: f64,
    /// Default: the origin.
    #[serde(default)]
    pub centre: Vec<f64>,
    #[serde(default)]
    pub perturbation: Option<Perturbation>,
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Perturbation {
    pub amplitude: f64,
    pub m: u32,
}

impl Rotation {
    /// The rotation's velocity at `x` (first two axes).
    pub fn velocity_at(&self, x: [f64; 2]) -> [f64; 2] {
        let c = |a: usize| self.centre.get(a).copied().unwrap_or(0.0);
        let (dx, dy) = (x[0] - c(0), x[1] - c(1));
        let factor = self.perturbation.map_or(1.0, |p| {
            1.0 + p.amplitude * (p.m as f64 * dy.atan2(dx)).sin()
        });
        let omega = self.omega * factor;
        [-omega * dy, omega * dx]
    }
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Outputs {
    /// Snapshot interval (besides `t = 0` and the end time).
    pub every: Option<f64>,
    /// Further snapshot times.
    pub times: Vec<f64>,
    /// Write snapshots.
    pub snapshots: bool,
    /// Which snapshot files: CSV (`id,x,...`), HDF5 in SWIFT's layout, or both.
    pub format: SnapshotFormat,
    /// Draw `profiles.png` (rho, u, p, v against x) at the end, with the exact solution.
    pub profile_plot: bool,
    /// Write `timesteps.csv`, a line per step with its active particles and wall time, and
    /// draw `timesteps.png` from it at the end ([`crate::run::step_log`]).
    pub timesteps: bool,
    /// 2D maps (with cuts, and the particles if asked) drawn at every snapshot into
    /// `maps/map_NNNN.png` and `maps/particles_NNNN.png`.
    pub maps: Vec<MapSpec>,
    /// Write `checkpoint` ([`crate::run::checkpoint`]) this often, in simulation time or wall
    /// minutes; `nebula resume DIR` goes on from it. A run stopped by SIGINT, SIGTERM or
    /// `--max-steps` writes one whatever this says.
    pub checkpoint_every: Option<CheckpointEvery>,
}

/// How often a run writes its checkpoint.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum CheckpointEvery {
    /// Whenever the simulation time passes another multiple of this.
    Time(f64),
    /// Whenever this many minutes of wall time have passed since the last.
    WallMinutes(f64),
}

impl Default for Outputs {
    fn default() -> Self {
        Outputs {
            every: None,
            times: Vec::new(),
            snapshots: true,
            format: SnapshotFormat::Both,
            profile_plot: false,
            timesteps: false,
            maps: Vec::new(),
            checkpoint_every: None,
        }
    }
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
pub enum SnapshotFormat {
    Csv,
    Hdf5,
    #[default]
    Both,
}
