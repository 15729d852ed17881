//! The scenario file: what to simulate, in RON. Unknown keys are refused; every setting
//! not given takes the default written here (the paper's values), and the run writes the
//! resolved scenario, defaults included, into its output folder.

use bevy_ecs::prelude::Resource;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

pub use super::quantity::Quantity;
pub use crate::gravity::settings::{Collapse, Gravity, PointMassSpec, Sinks};
pub use crate::hydro::eos::Eos;
pub use crate::kernel::KernelKind;
pub use crate::plugins::physics::Physics;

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
    /// ([`super::units`]); none: dimensionless.
    #[serde(default)]
    pub units: Option<super::units::Units>,
}

/// The equation of state of the run ([`crate::hydro::eos`]), and the ideal gas's `gamma`
/// (which the conduction's energy diffusion reads).
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct EquationOfState {
    pub gamma: f64,
    pub law: Eos,
}

impl EquationOfState {
    /// The scenario's `eos`, or the ideal gas of its `gamma`.
    pub fn of(s: &Scenario) -> Self {
        EquationOfState {
            gamma: s.gamma,
            law: s.eos.unwrap_or(Eos::IdealGas { gamma: s.gamma }),
        }
    }
}

impl Default for EquationOfState {
    fn default() -> Self {
        EquationOfState {
            gamma: default_gamma(),
            law: Eos::IdealGas {
                gamma: default_gamma(),
            },
        }
    }
}

fn default_gamma() -> f64 {
    1.4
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

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct Boundaries {
    #[serde(default)]
    pub x: Boundary,
    #[serde(default)]
    pub y: Boundary,
    #[serde(default)]
    pub z: Boundary,
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum Boundary {
    /// Nothing: gas may stream out into vacuum.
    #[default]
    Open,
    /// Periodic over `[min, max)`.
    Periodic { min: f64, max: f64 },
    /// Reflecting walls at `min` and/or `max`.
    Wall {
        #[serde(default)]
        min: Option<f64>,
        #[serde(default)]
        max: Option<f64>,
    },
}

/// The SPH scheme: kernel, smoothing lengths, pressure-force form and viscosity.
#[derive(Resource, Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Hydro {
    pub kernel: KernelKind,
    /// `h = eta (m / rho)^(1/D)` for the cubic spline; another kernel scales it to its own
    /// neighbour number ([`Hydro::kernel_eta`]).
    pub eta: f64,
    pub h_tolerance: f64,
    pub neighbour_margin: f64,
    /// Include the grad-h (`Omega`) terms in the pressure force and the `p dV` work, as
    /// Gadget-2, Phantom and SWIFT do; `false` gives the paper's equations literally.
    pub grad_h: bool,
    pub viscosity: Viscosity,
    /// Artificial conductivity in the energy equation (Price 2008); off unless given.
    pub conductivity: Option<Conductivity>,
    /// Stop the run when a smoothing length does not converge or is held at the 0.5-2x bound
    /// of one evaluation (otherwise counted and reported).
    pub h_strict: bool,
    /// Floors, off unless given: `u` is raised to `u_min` before the pressure is computed,
    /// the summed density to `rho_min`; every use is counted in the summary.
    pub u_min: Option<f64>,
    pub rho_min: Option<f64>,
}

impl Hydro {
    /// The `eta` of the kernel in use: `eta` times the kernel's scale.
    pub fn kernel_eta(&self) -> f64 {
        self.eta * self.kernel.eta_scale()
    }
}

impl Default for Hydro {
    fn default() -> Self {
        Hydro {
            kernel: KernelKind::CubicSpline,
            eta: 1.2,
            h_tolerance: 1e-4,
            neighbour_margin: 0.1,
            grad_h: true,
            viscosity: Viscosity::default(),
            conductivity: None,
            h_strict: false,
            u_min: None,
            rho_min: None,
        }
    }
}

/// The artificial viscosity ([`crate::hydro::viscosity`]).
#[derive(Resource, Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Viscosity {
    pub alpha: f64,
    pub beta: f64,
    pub epsilon: f64,
    pub switch: SwitchKind,
}

impl Default for Viscosity {
    fn default() -> Self {
        Viscosity {
            alpha: 1.0,
            beta: 0.5,
            epsilon: 0.01,
            switch: SwitchKind::Balsara,
        }
    }
}

/// Which per-particle factor scales the viscosity ([`crate::hydro::switches`]): `alpha` and
/// `beta` of [`Viscosity`] are its full strength, each particle carries the fraction `f_i` of it.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum SwitchKind {
    /// `f_i` of Balsara (1995).
    #[default]
    Balsara,
    /// Constant viscosity, `f_i = 1`.
    None,
    /// Morris & Monaghan (1997): `alpha_i` decays to `alpha_min` over `h / (decay c)` and is
    /// driven up by compression, `f_i = alpha_i / alpha`.
    MorrisMonaghan {
        #[serde(default = "default_mm_alpha_min")]
        alpha_min: f64,
        #[serde(default = "default_decay")]
        decay: f64,
    },
    /// Cullen & Dehnen (2010): `alpha_i` jumps to the value the growth of compression
    /// (`-d(div v)/dt`, limited by their `R` and a Balsara-like shear factor) asks for and decays
    /// to it over `h / (decay c)`, `f_i = alpha_i / alpha` (times Balsara's factor with
    /// `balsara: true`).
    CullenDehnen {
        #[serde(default)]
        alpha_min: f64,
        #[serde(default = "default_decay")]
        decay: f64,
        /// Multiply `f_i` by Balsara's factor as well (as SPHENIX does).
        #[serde(default)]
        balsara: bool,
    },
}

fn default_mm_alpha_min() -> f64 {
    0.1
}

fn default_decay() -> f64 {
    0.1
}

impl SwitchKind {
    /// Whether the switch needs `div v` and `|curl v|` from the density pass.
    pub fn needs_velocity_derivatives(self) -> bool {
        self != SwitchKind::None
    }

    /// `(alpha_min, decay)` of a time-dependent switch.
    pub fn time_dependent(self) -> Option<(f64, f64)> {
        match self {
            SwitchKind::MorrisMonaghan { alpha_min, decay }
            | SwitchKind::CullenDehnen {
                alpha_min, decay, ..
            } => Some((alpha_min, decay)),
            SwitchKind::Balsara | SwitchKind::None => None,
        }
    }
}

/// Artificial conductivity ([`crate::hydro::conductivity`]):
/// `hydro.conductivity: Some((alpha_u: 1.0, signal: Velocity))`.
#[derive(Resource, Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Conductivity {
    #[serde(default = "default_alpha_u")]
    pub alpha_u: f64,
    #[serde(default)]
    pub signal: ConductionSignal,
}

fn default_alpha_u() -> f64 {
    1.0
}

/// The signal speed of the conduction between two particles.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum ConductionSignal {
    /// `|v_ij . x_ij| / r_ij` (Wadsley et al. 2008; Price et al. 2018 for self-gravitating gas:
    /// no conduction in hydrostatic equilibrium).
    #[default]
    Velocity,
    /// `sqrt(|p_i - p_j| / rhobar_ij)` (Price 2008).
    Pressure,
}

/// The time integrator and its step control. Both take the step
/// `dt = min_i min(courant h_i / v_sig,i, acceleration sqrt(h_i / |a_i|), energy u_i / |du_i/dt|)`
/// ([`crate::systems::timestep`]), with the signal speed `v_sig,i` of [`CourantSignal`].
#[derive(Resource, Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Integrator {
    /// Second-order Runge-Kutta (midpoint), the paper's: two evaluations of the derivatives
    /// per step.
    Rk2 {
        #[serde(default = "default_courant")]
        courant: f64,
        #[serde(default = "default_acceleration")]
        acceleration: f64,
        /// `C_u`: a cooling particle loses at most this fraction of its `u` in a step.
        #[serde(default = "default_energy")]
        energy: f64,
        #[serde(default = "default_min_dt")]
        min_dt: f64,
        #[serde(default)]
        signal: CourantSignal,
    },
    /// Kick-drift-kick leapfrog with a global step (or individual ones, `block: true`), as
    /// Gadget-2, SWIFT and Phantom: one evaluation of the derivatives per step, at the drifted
    /// positions with the velocities and energies predicted to the end of the step.
    Leapfrog {
        #[serde(default = "default_leapfrog_courant")]
        courant: f64,
        #[serde(default = "default_acceleration")]
        acceleration: f64,
        #[serde(default = "default_energy")]
        energy: f64,
        #[serde(default = "default_min_dt")]
        min_dt: f64,
        #[serde(default = "pairwise")]
        signal: CourantSignal,
        /// Individual time steps in power-of-two bins ([`crate::blocks`]): each particle takes
        /// its own step, and an evaluation computes only the particles whose step ends.
        #[serde(default)]
        block: bool,
        /// With `block`: a particle's step is at most `2^limiter` times any neighbour's
        /// (Saitoh & Makino 2009; 2 as SWIFT). 0 keeps neighbours on one step and solves the
        /// density of the inactive ones afresh, which strong shocks need for their jump
        /// conditions ([`crate::blocks`]).
        #[serde(default = "default_limiter")]
        limiter: u32,
    },
}

fn default_limiter() -> u32 {
    2
}

/// The signal speed of the Courant condition.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum CourantSignal {
    /// The paper's (Monaghan 1992): `v_sig,i = c_i + 1.2 (alpha c_i + beta max_j |mu_ij|)`.
    #[default]
    Viscous,
    /// Monaghan (1997), as SWIFT and Phantom: the fastest signal between `i` and a neighbour,
    /// `v_sig,i = max_j (c_i + c_j - 3 min(0, v_ij . x_ij / r_ij))`.
    Pairwise,
}

fn default_courant() -> f64 {
    0.3
}
/// With the pairwise signal (`2c` at rest) this is Phantom's `C_cour = 0.3` on its `v_sig = c`
/// at rest: `dt = 0.3 h / c`.
fn default_leapfrog_courant() -> f64 {
    0.6
}
fn pairwise() -> CourantSignal {
    CourantSignal::Pairwise
}
fn default_acceleration() -> f64 {
    0.25
}
fn default_energy() -> f64 {
    0.3
}
fn default_min_dt() -> f64 {
    1e-12
}

impl Integrator {
    /// The Courant factor `C_cour`.
    pub fn courant(&self) -> f64 {
        match self {
            Integrator::Rk2 { courant, .. } | Integrator::Leapfrog { courant, .. } => *courant,
        }
    }

    /// The acceleration factor `C_acc`.
    pub fn acceleration(&self) -> f64 {
        match self {
            Integrator::Rk2 { acceleration, .. } | Integrator::Leapfrog { acceleration, .. } => {
                *acceleration
            }
        }
    }

    /// The energy factor `C_u`.
    pub fn energy(&self) -> f64 {
        match self {
            Integrator::Rk2 { energy, .. } | Integrator::Leapfrog { energy, .. } => *energy,
        }
    }

    /// A step below this stops the run as collapsed.
    pub fn min_dt(&self) -> f64 {
        match self {
            Integrator::Rk2 { min_dt, .. } | Integrator::Leapfrog { min_dt, .. } => *min_dt,
        }
    }

    /// The signal speed of the Courant condition.
    pub fn signal(&self) -> CourantSignal {
        match self {
            Integrator::Rk2 { signal, .. } | Integrator::Leapfrog { signal, .. } => *signal,
        }
    }

    pub fn is_leapfrog(&self) -> bool {
        matches!(self, Integrator::Leapfrog { .. })
    }

    /// With individual time steps, the most bins a particle may be above its neighbours.
    pub fn limiter(&self) -> u32 {
        match self {
            Integrator::Leapfrog { limiter, .. } => *limiter,
            Integrator::Rk2 { .. } => default_limiter(),
        }
    }

    /// Individual time steps whose active particles' inactive neighbours get their density
    /// solved afresh: with `limiter: 0` ([`crate::blocks`]).
    pub fn refreshes_neighbours(&self) -> bool {
        self.is_block() && self.limiter() == 0
    }

    /// Individual (block) time steps.
    pub fn is_block(&self) -> bool {
        matches!(self, Integrator::Leapfrog { block: true, .. })
    }
}

impl Default for Integrator {
    fn default() -> Self {
        Integrator::Rk2 {
            courant: default_courant(),
            acceleration: default_acceleration(),
            energy: default_energy(),
            min_dt: default_min_dt(),
            signal: CourantSignal::Viscous,
        }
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

/// An exact solution to measure the run against.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Verify {
    /// The Riemann problem of two uniform states meeting at `x0` (a plane in 2D and 3D), errors
    /// on `interval` in x over the particles there (`v` is `v_x`).
    Riemann {
        left: Primitive,
        right: Primitive,
        x0: f64,
        interval: (f64, f64),
    },
    /// Gas `(density, pressure)` at rest for `x < edge`, vacuum beyond: the centred
    /// rarefaction. Errors of the y-averaged profile (in `bins` bins) on `interval`, the head
    /// position, and the spread across y of the density in the band `flat`.
    VacuumFan {
        density: f64,
        pressure: f64,
        edge: f64,
        interval: (f64, f64),
        #[serde(default = "default_bins")]
        bins: usize,
        #[serde(default)]
        flat: Option<(f64, f64)>,
    },
    /// A point explosion of `energy` at `centre` in cold gas of `density` at rest
    /// (Sedov-Taylor, [`crate::exact::Sedov`]): errors particle by particle at distances
    /// `interval` from the centre (`v` is the radial velocity; `u` outside the hot core, where
    /// the exact density is above 1% of `density`), and the shock radius (the peak of the
    /// density averaged in `bins` shells over the interval) against the exact one.
    Sedov {
        energy: f64,
        density: f64,
        centre: Vec<f64>,
        interval: (f64, f64),
        #[serde(default = "default_shells")]
        bins: usize,
    },
}

fn default_shells() -> usize {
    100
}

fn default_bins() -> usize {
    200
}

/// A 1D primitive state `(rho, v, p)`.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Primitive {
    pub density: f64,
    pub velocity: f64,
    pub pressure: f64,
}

/// A map the scenario asks for at every snapshot (`outputs.maps`), or the command line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MapSpec {
    pub field: FieldKind,
    /// `y = C1` of the horizontal cut.
    pub cut_y: Option<f64>,
    /// `x = C2` of the vertical cut.
    pub cut_x: Option<f64>,
    /// Pixels along the longer side.
    pub pixels: usize,
    pub colours: Colours,
    /// Also draw the particles as dots.
    pub particles: bool,
    /// `[x0, x1, y0, y1]` of the map (default: the periodic box, else the particles' extent)
    pub window: Option<[f64; 4]>,
    /// Window of the particle plot (default: the map's).
    pub particle_window: Option<[f64; 4]>,
    /// Top of the colour scale and of the cuts (default: the map's maximum); higher values
    /// saturate, so every snapshot of a run can share one scale.
    pub max: Option<f64>,
}

impl Default for MapSpec {
    fn default() -> Self {
        MapSpec {
            field: FieldKind::Density,
            cut_y: None,
            cut_x: None,
            pixels: 400,
            colours: Colours::Grey,
            particles: false,
            window: None,
            particle_window: None,
            max: None,
        }
    }
}

/// The quantity a map shows.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum FieldKind {
    #[default]
    Density,
    Pressure,
    InternalEnergy,
    SpeedX,
    SpeedY,
}

impl FieldKind {
    pub fn parse(s: &str) -> Option<FieldKind> {
        Some(match s {
            "rho" | "density" => FieldKind::Density,
            "p" | "pressure" => FieldKind::Pressure,
            "u" | "e" | "energy" => FieldKind::InternalEnergy,
            "vx" => FieldKind::SpeedX,
            "vy" => FieldKind::SpeedY,
            _ => return None,
        })
    }

    pub fn label(self) -> &'static str {
        match self {
            FieldKind::Density => "rho",
            FieldKind::Pressure => "p",
            FieldKind::InternalEnergy => "u",
            FieldKind::SpeedX => "vx",
            FieldKind::SpeedY => "vy",
        }
    }
}

/// Colour scale of a map.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum Colours {
    /// White = high, black = zero (the paper's figures).
    #[default]
    Grey,
    /// A perceptual blue-green-yellow scale.
    Viridis,
}
