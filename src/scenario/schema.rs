//! The scenario file: what to simulate, in RON. Unknown keys are refused; every setting
//! not given takes the default written here (the paper's values), and the run writes the
//! resolved scenario, defaults included, into its output folder.

use serde::{Deserialize, Serialize};

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub name: String,
    /// 1, 2 or 3.
    pub dimension: u8,
    #[serde(default = "default_gamma")]
    pub gamma: f64,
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
    pub verify: Option<Verify>,
}

fn default_gamma() -> f64 {
    1.4
}

/// Gas filling a shape, placed on a lattice.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub shape: Shape,
    /// Distance between neighbouring particles; the particle mass is `rho * spacing^D`.
    pub spacing: f64,
    #[serde(default)]
    pub lattice: Lattice,
    pub state: State,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub enum Shape {
    /// The box `min <= x < max` (one entry per dimension).
    Box { min: Vec<f64>, max: Vec<f64> },
}

/// How a region's particles are placed. Every lattice has one particle per `spacing^D` of
/// volume, so the particle mass is `rho * spacing^D` (for `Random`, `rho V / N`).
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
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

/// Uniform gas state of a region.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct State {
    pub density: f64,
    /// One entry per dimension.
    pub velocity: Vec<f64>,
    pub pressure: f64,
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

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Hydro {
    pub kernel: KernelKind,
    /// `h = eta (m / rho)^(1/D)`.
    pub eta: f64,
    pub h_tolerance: f64,
    pub neighbour_margin: f64,
    /// Include the grad-h (`Omega`) terms in the pressure force and the `p dV` work, as
    /// Gadget-2, Phantom and SWIFT do; `false` gives the paper's equations literally.
    pub grad_h: bool,
    pub viscosity: Viscosity,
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
        }
    }
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
pub enum KernelKind {
    /// The M4 cubic spline, support `2h`.
    #[default]
    CubicSpline,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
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

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
pub enum SwitchKind {
    /// `f_i` of Balsara (1995).
    #[default]
    Balsara,
    /// Constant viscosity, `f_i = 1`.
    None,
}

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub enum Integrator {
    /// Second-order Runge-Kutta (midpoint).
    Rk2 {
        #[serde(default = "default_courant")]
        courant: f64,
        #[serde(default = "default_acceleration")]
        acceleration: f64,
        #[serde(default = "default_min_dt")]
        min_dt: f64,
    },
}

fn default_courant() -> f64 {
    0.3
}
fn default_acceleration() -> f64 {
    0.25
}
fn default_min_dt() -> f64 {
    1e-12
}

impl Default for Integrator {
    fn default() -> Self {
        Integrator::Rk2 {
            courant: default_courant(),
            acceleration: default_acceleration(),
            min_dt: default_min_dt(),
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
    pub maps: Vec<crate::io::render::MapSpec>,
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
pub enum Verify {
    /// The Riemann problem of two uniform states meeting at `x0`, errors on `interval`.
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
