//! Snapshots in the HDF5 layout of SWIFT (and, for the common part, Gadget), written by a
//! pure-Rust HDF5 writer: `h5py`, `swiftsimio`, `yt` and `sarracen` read them.
//!
//! Layout: `/Header` (`Time`, `Dimension`, `BoxSize`, `Shift`, `NumPart_ThisFile`, `NumPart_Total`,
//! `NumPart_Total_HighWord`, `MassTable`, `NumFilesPerSnapshot`, `Redshift`, `Scale-factor`,
//! `Flag_Entropy_ICs`, `Code`, ...), `/Units` and `/InternalCodeUnits` (the scenario's
//! [`Units`] in cgs; without units, 1 and every dataset's exponents 0: dimensionless),
//! `/Cosmology` (not cosmological), `/Policy`,
//! `/SubgridScheme` (empty), `/HydroScheme`,
//! `/Parameters` (every setting of the resolved scenario as a string attribute) and
//! `/PartType0` with `Coordinates` and `Velocities` (N x 3, zero-padded below 3D),
//! `Masses`, `Densities`, `InternalEnergies`, `SmoothingLengths`, `Pressures`, `ParticleIDs`,
//! and with gravity `Potentials` and `GravitationalAccelerations`; point masses (external bodies
//! and sinks) go to `/PartType3` (SWIFT's sinks) with `Coordinates`, `Velocities`, `Masses`,
//! `ParticleIDs`. Every dataset carries SWIFT's unit attributes.
//!
//! **Coordinates.** SWIFT-aware tools take the particles to lie in `[0, BoxSize)`, so the
//! snapshot's `Coordinates` are nebula's positions plus `Header/Shift` ([`box_and_shift`]):
//! subtract it to get the run's own coordinates (the CSV snapshots hold those).
//!
//! **Smoothing lengths.** nebula's `h` has kernel support `s_K h` ([`crate::kernel`]). SWIFT
//! writes `H / gamma_K` instead, `H` the support and `gamma_K` the kernel's ratio of support to
//! twice its standard deviation (1.732051, 1.778002, 1.825742 for the cubic spline in 1, 2, 3D),
//! and swiftsimio's projections assume that. So `SmoothingLengths = s_K h / gamma_K`: the
//! kernel of a SWIFT-aware tool then reaches exactly nebula's support. The CSV snapshots keep
//! nebula's `h`. The dataset's attributes say so (`Kernel support in units of this quantity`),
//! and `/HydroScheme` names the kernel used.

use super::fields::{FieldInfo as Field, FieldValues};
use super::snapshot::{Extras, Row};
use crate::dim::Vector;
use crate::domain::{Boundaries, Boundary};
use crate::hydro::settings::Hydro;
use crate::io::units::Units;
use hdf5_pure::{AttrValue, FileBuilder};

const BODY_FIELDS: [&str; 4] = ["Coordinates", "Velocities", "Masses", "ParticleIDs"];

const FIELDS: [Field; 8] = [
    Field {
        name: "Coordinates",
        description: "Positions of the particles",
        units: (0.0, 1.0, 0.0),
    },
    Field {
        name: "Velocities",
        description: "Velocities of the particles",
        units: (0.0, 1.0, -1.0),
    },
    Field {
        name: "Masses",
        description: "Masses of the particles",
        units: (1.0, 0.0, 0.0),
    },
    Field {
        name: "Densities",
        description: "Densities of the particles (SPH sums)",
        units: (1.0, -3.0, 0.0),
    },
    Field {
        name: "InternalEnergies",
        description: "Specific internal energies of the particles",
        units: (0.0, 2.0, -2.0),
    },
    Field {
        name: "SmoothingLengths",
        description: "Smoothing lengths in SWIFT's convention: the kernel reaches gamma_K times this",
        units: (0.0, 1.0, 0.0),
    },
    Field {
        name: "Pressures",
        description: "Pressures of the particles",
        units: (1.0, -1.0, -2.0),
    },
    Field {
        name: "ParticleIDs",
        description: "Unique identifiers of the particles",
        units: (0.0, 0.0, 0.0),
    },
];

/// SWIFT's unit group: the cgs values of the code units, 1 and named "dimensionless" when the
/// scenario names no units.
fn unit_attrs(builder: &mut hdf5_pure::GroupBuilder, units: Option<&Units>) {
    let (m, l, t) = units.map_or((1.0, 1.0, 1.0), Units::cgs);
    for (key, value) in [
        ("Unit mass in cgs (U_M)", m),
        ("Unit length in cgs (U_L)", l),
        ("Unit time in cgs (U_t)", t),
        ("Unit current in cgs (U_I)", 1.0),
        ("Unit temperature in cgs (U_T)", 1.0),
    ] {
        builder.set_attr(key, AttrValue::F64Array(vec![value]));
    }
}

/// SWIFT's parameter-file entries of the unit system, and its name.
fn unit_parameters(units: Option<&Units>) -> Vec<(String, String)> {
    let (m, l, t) = units.map_or((1.0, 1.0, 1.0), Units::cgs);
    let name = units.map_or("dimensionless: the scenario names no units", Units::name);
    [
        ("UnitMass_in_cgs", format!("{m:e}")),
        ("UnitLength_in_cgs", format!("{l:e}")),
        ("UnitVelocity_in_cgs", format!("{:e}", l / t)),
        ("UnitCurrent_in_cgs", "1".into()),
        ("UnitTemp_in_cgs", "1".into()),
        ("name", name.into()),
    ]
    .into_iter()
    .map(|(k, v)| (format!("InternalUnitSystem:{k}"), v))
    .collect()
}

/// Flatten a JSON view of the scenario into `key.path = value` strings.
fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, String)>) {
    match v {
        serde_json::Value::Object(map) => {
            for (k, x) in map {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}:{k}")
                };
                flatten(&key, x, out);
            }
        }
        other => out.push((prefix.to_string(), other.to_string())),
    }
}

/// What a snapshot records of the run besides its particles: its name, units, boundaries and
/// scheme, and every setting (`/Parameters`).
pub struct RunInfo<'a> {
    pub name: &'a str,
    pub units: Option<&'a Units>,
    pub boundaries: &'a Boundaries,
    pub self_gravity: bool,
    pub hydro: &'a Hydro,
    pub gamma: f64,
    /// The resolved scenario as JSON, flattened into `/Parameters`.
    pub settings: serde_json::Value,
}

/// The snapshot of `rows` at time `t` as HDF5 bytes.
pub fn to_hdf5<V: Vector>(
    rows: &[Row<V>],
    extras: &Extras<V>,
    t: f64,
    run: &RunInfo,
) -> Result<Vec<u8>, String> {
    let mut file = FileBuilder::new();
    let (size, shift) = box_and_shift(rows, run.boundaries);
    header::<V>(
        &mut file,
        rows.len(),
        extras.bodies.len(),
        t,
        (size, shift),
        run.name,
    );
    for group in ["Units", "InternalCodeUnits"] {
        let mut g = file.create_group(group);
        unit_attrs(&mut g, run.units);
        file.add_group(g.finish());
    }
    scheme::<V>(&mut file, run);
    parameters::<V>(&mut file, run);
    let kernel_gamma = run.hydro.kernel.gamma(V::D);
    let vec3 = |v: &mut dyn Iterator<Item = V>, offset: [f64; 3]| -> Column {
        Column::Vectors(
            v.flat_map(|v| [0, 1, 2].map(|a| if a < V::D { v.get(a) + offset[a] } else { 0.0 }))
                .collect(),
        )
    };
    let mut gas = file.create_group("PartType0");
    let h_scale = run.hydro.kernel.support(V::D) / kernel_gamma;
    for field in &FIELDS {
        let column = match field.name {
            "Coordinates" => vec3(&mut rows.iter().map(|r| r.x), shift),
            "Velocities" => vec3(&mut rows.iter().map(|r| r.v), [0.0; 3]),
            "Masses" => Column::Scalars(rows.iter().map(|r| r.m).collect()),
            "Densities" => Column::Scalars(rows.iter().map(|r| r.rho).collect()),
            "InternalEnergies" => Column::Scalars(rows.iter().map(|r| r.u).collect()),
            "SmoothingLengths" => Column::Scalars(rows.iter().map(|r| r.h * h_scale).collect()),
            "Pressures" => Column::Scalars(rows.iter().map(|r| r.p).collect()),
            _ => Column::Ids(rows.iter().map(|r| r.id).collect()),
        };
        add_dataset(&mut gas, field, column, kernel_gamma, run.units);
    }
    for (field, values) in &extras.fields {
        let column = match values {
            FieldValues::Scalars(v) => Column::Scalars(v.clone()),
            FieldValues::Vectors(v) => Column::Vectors(v.iter().flatten().copied().collect()),
        };
        add_dataset(&mut gas, field, column, kernel_gamma, run.units);
    }
    file.add_group(gas.finish());
    if !extras.bodies.is_empty() {
        let b = &extras.bodies;
        let mut sinks = file.create_group("PartType3");
        for field in FIELDS.iter().filter(|f| BODY_FIELDS.contains(&f.name)) {
            let column = match field.name {
                "Coordinates" => vec3(&mut b.iter().map(|r| r.x), shift),
                "Velocities" => vec3(&mut b.iter().map(|r| r.v), [0.0; 3]),
                "Masses" => Column::Scalars(b.iter().map(|r| r.m).collect()),
                _ => Column::Ids(b.iter().map(|r| r.id).collect()),
            };
            add_dataset(&mut sinks, field, column, kernel_gamma, run.units);
        }
        file.add_group(sinks.finish());
    }
    file.finish().map_err(|e| e.to_string())
}

/// `/Header`: the time, the dimension, the box and the particle counts in SWIFT's layout.
fn header<V: Vector>(
    file: &mut FileBuilder,
    gas: usize,
    bodies: usize,
    t: f64,
    (size, shift): ([f64; 3], [f64; 3]),
    name: &str,
) {
    let mut header = file.create_group("Header");
    header.set_attr("Time", AttrValue::F64Array(vec![t]));
    header.set_attr("Dimension", AttrValue::I32Array(vec![V::D as i32]));
    header.set_attr("BoxSize", AttrValue::F64Array(size.to_vec()));
    header.set_attr("Shift", AttrValue::F64Array(shift.to_vec()));
    let mut counts = vec![0u64; 7];
    counts[0] = gas as u64;
    counts[3] = bodies as u64;
    header.set_attr("NumPart_ThisFile", AttrValue::U64Array(counts.clone()));
    header.set_attr("NumPart_Total", AttrValue::U64Array(counts));
    header.set_attr("NumPart_Total_HighWord", AttrValue::U64Array(vec![0; 7]));
    header.set_attr("MassTable", AttrValue::F64Array(vec![0.0; 7]));
    header.set_attr("NumFilesPerSnapshot", AttrValue::I32Array(vec![1]));
    header.set_attr("ThisFile", AttrValue::I32Array(vec![0]));
    header.set_attr("Redshift", AttrValue::F64Array(vec![0.0]));
    header.set_attr("Scale-factor", AttrValue::F64Array(vec![1.0]));
    header.set_attr("Flag_Entropy_ICs", AttrValue::I32Array(vec![0; 7]));
    // Readers take `Code` for the layout (yt picks its SWIFT frontend by it); the writer is
    // named beside it.
    header.set_attr("Code", AttrValue::String("SWIFT".into()));
    header.set_attr(
        "Producer",
        AttrValue::String(format!("nebula {}", env!("CARGO_PKG_VERSION"))),
    );
    header.set_attr("RunName", AttrValue::String(name.to_string()));
    header.set_attr("OutputType", AttrValue::String("FullVolume".into()));
    header.set_attr("SelectOutput", AttrValue::String("Default".into()));
    header.set_attr("Virtual", AttrValue::I32Array(vec![0]));
    header.set_attr(
        "CanHaveTypes",
        AttrValue::I32Array(vec![1, 0, 0, i32::from(bodies > 0), 0, 0, 0]),
    );
    header.set_attr(
        "PartTypeNames",
        AttrValue::String("Gas, DM, DMBackground, Sink, Stars, BH, Neutrino".into()),
    );
    file.add_group(header.finish());
}

/// `/Cosmology`, `/Policy`, `/SubgridScheme` and `/HydroScheme`: SWIFT's run policy and
/// scheme groups, which yt's SWIFT frontend reads.
fn scheme<V: Vector>(file: &mut FileBuilder, run: &RunInfo) {
    let mut cosmo = file.create_group("Cosmology");
    cosmo.set_attr("Cosmological run", AttrValue::I32Array(vec![0]));
    cosmo.set_attr("Redshift", AttrValue::F64Array(vec![0.0]));
    cosmo.set_attr("Scale-factor", AttrValue::F64Array(vec![1.0]));
    file.add_group(cosmo.finish());
    let mut policy = file.create_group("Policy");
    policy.set_attr("cosmological integration", AttrValue::I32Array(vec![0]));
    policy.set_attr("hydro", AttrValue::I32Array(vec![1]));
    let gravity = i32::from(run.self_gravity);
    policy.set_attr("self gravity", AttrValue::I32Array(vec![gravity]));
    file.add_group(policy.finish());
    let subgrid = file.create_group("SubgridScheme");
    file.add_group(subgrid.finish());
    let d = V::D;
    let mut hydro = file.create_group("HydroScheme");
    let kernel = run.hydro.kernel;
    let scheme = if run.hydro.grad_h {
        "nebula SPH with grad-h terms and Monaghan viscosity"
    } else {
        "nebula SPH, kernel-averaged pressure force (the paper's) and Monaghan viscosity"
    };
    hydro.set_attr("Scheme", AttrValue::String(scheme.into()));
    hydro.set_attr("Kernel function", AttrValue::String(kernel.name().into()));
    hydro.set_attr("Adiabatic index", AttrValue::F64Array(vec![run.gamma]));
    hydro.set_attr(
        "Kernel eta",
        AttrValue::F64Array(vec![run.hydro.kernel_eta()]),
    );
    hydro.set_attr("Kernel gamma", AttrValue::F64Array(vec![kernel.gamma(d)]));
    hydro.set_attr("Dimension", AttrValue::I32Array(vec![d as i32]));
    file.add_group(hydro.finish());
}

/// `/Parameters`: every setting as a string, SWIFT's periodicity flag and the units.
fn parameters<V: Vector>(file: &mut FileBuilder, run: &RunInfo) {
    let mut params = file.create_group("Parameters");
    let mut flat = Vec::new();
    flatten("", &run.settings, &mut flat);
    // SWIFT's one periodicity flag: all axes in use periodic, or none treated so.
    let b = run.boundaries;
    let periodic = [b.x, b.y, b.z]
        .iter()
        .take(V::D)
        .all(|a| matches!(a, Boundary::Periodic { .. }));
    flat.push((
        "InitialConditions:periodic".into(),
        i32::from(periodic).to_string(),
    ));
    flat.extend(unit_parameters(run.units));
    for (k, v) in flat {
        params.set_attr(&k, AttrValue::String(v));
    }
    file.add_group(params.finish());
}

/// The values of one dataset.
enum Column {
    Scalars(Vec<f64>),
    /// `N x 3`, flattened.
    Vectors(Vec<f64>),
    Ids(Vec<u64>),
}

/// Write `column` as the dataset `field` of `group`, with SWIFT's attributes (`gamma` the
/// kernel's, for the smoothing lengths).
fn add_dataset(
    group: &mut hdf5_pure::GroupBuilder,
    field: &Field,
    column: Column,
    gamma: f64,
    units: Option<&Units>,
) {
    let ds = group.create_dataset(field.name);
    match column {
        Column::Scalars(v) => ds.with_f64_data(&v),
        Column::Vectors(v) => ds.with_f64_data(&v).with_shape(&[v.len() as u64 / 3, 3]),
        Column::Ids(v) => ds.with_u64_data(&v),
    };
    swift_attrs(ds, field, gamma, units);
}

/// SWIFT's unit and description attributes of a dataset.
fn swift_attrs(
    ds: &mut hdf5_pure::DatasetBuilder,
    field: &Field,
    gamma: f64,
    units: Option<&Units>,
) {
    // Without units every quantity is a pure number: exponents 0, so that readers that build
    // units from them (swiftsimio) label nothing as cgs.
    let exponents = units.map_or((0.0, 0.0, 0.0), |_| field.units);
    let (factor, expression) =
        units.map_or((1.0, "[ - ] ".to_string()), |u| u.conversion(exponents));
    let (um, ul, ut) = exponents;
    for (key, value) in [
        ("U_M exponent", um),
        ("U_L exponent", ul),
        ("U_t exponent", ut),
    ] {
        ds.set_attr(key, AttrValue::F64Array(vec![value]));
    }
    for key in [
        "U_I exponent",
        "U_T exponent",
        "a-scale exponent",
        "h-scale exponent",
    ] {
        ds.set_attr(key, AttrValue::F64Array(vec![0.0]));
    }
    ds.set_attr(
        "Conversion factor to CGS (not including cosmological corrections)",
        AttrValue::F64Array(vec![factor]),
    );
    ds.set_attr(
        "Conversion factor to physical CGS (including cosmological corrections)",
        AttrValue::F64Array(vec![factor]),
    );
    ds.set_attr(
        "Expression for physical CGS units",
        AttrValue::String(expression),
    );
    ds.set_attr("Description", AttrValue::String(field.description.into()));
    ds.set_attr("Lossy compression filter", AttrValue::String("None".into()));
    ds.set_attr("Value stored as physical", AttrValue::I32Array(vec![1]));
    ds.set_attr(
        "Property can be converted to comoving",
        AttrValue::I32Array(vec![0]),
    );
    if field.name == "SmoothingLengths" {
        ds.set_attr(
            "Kernel support in units of this quantity",
            AttrValue::F64Array(vec![gamma]),
        );
    }
}

/// The box the snapshot's coordinates lie in, `[0, BoxSize)` on every axis, and the shift
/// added to nebula's coordinates to put them there (SWIFT-aware tools clip to that box). A
/// periodic axis is its period, shifted by `-min`; an open or walled axis spans every particle
/// and wall with 1% of the extent to spare on both sides (so the box follows an expanding gas
/// from snapshot to snapshot); unused axes are 1 long, unshifted.
pub fn box_and_shift<V: Vector>(rows: &[Row<V>], b: &Boundaries) -> ([f64; 3], [f64; 3]) {
    let axes = [b.x, b.y, b.z];
    let (mut size, mut shift) = ([1.0; 3], [0.0; 3]);
    for (a, bc) in axes.iter().enumerate().take(V::D) {
        let (lo, hi) = match *bc {
            Boundary::Periodic { min, max } => {
                size[a] = max - min;
                shift[a] = -min;
                continue;
            }
            Boundary::Wall { min, max } => (min, max),
            Boundary::Open => (None, None),
        };
        let xs = rows.iter().map(|r| r.x.get(a));
        let lo = xs.clone().chain(lo).fold(f64::INFINITY, f64::min);
        let hi = xs.chain(hi).fold(f64::NEG_INFINITY, f64::max);
        let pad = 0.01 * (hi - lo).max(1e-300);
        size[a] = hi - lo + 2.0 * pad;
        shift[a] = pad - lo;
    }
    (size, shift)
}
