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

use super::atomic;
use super::fields::{FieldInfo as Field, FieldValues};
use super::snapshot::{Row, Snapshot};
use crate::dim::Vector;
use crate::domain::{Boundaries, Boundary};
use crate::hydro::settings::Hydro;
use crate::io::units::Units;
use crate::ranks::Ranks;
use hdf5_pure::{AttrValue, FileBuilder, Layout, make_f64_type, make_u64_type};
use std::io::{Seek, SeekFrom, Write};
use std::path::Path;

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

/// How many rows the first rank gathers and writes at a time, when the snapshot streams into
/// its file: what bounds the memory a snapshot takes besides the particles (about 100 bytes
/// a row, so 26 MB, with the window's column).
pub const WINDOW: usize = 1 << 18;

/// Write the snapshot `snap` at time `t` to `path`, which the first rank passes (a collective
/// operation). Every rank passes its part, sorted by id: its own particles, or,
/// [gathered](Snapshot::gathered), all of them on the first rank and none on the others.
///
/// The first rank lays out the file with every dataset's storage reserved (zeros, left as
/// holes), and then writes the gas `window` rows at a time in id order, each rank sending the
/// rows of ids in the window's range: the file is the one a builder given every row makes,
/// whatever the ranks or the window. It goes to a temporary name renamed into place. Every
/// rank returns the first rank's error.
pub fn write<V: Vector>(
    path: Option<&Path>,
    snap: &Snapshot<V>,
    t: f64,
    run: &RunInfo,
    ranks: &Ranks,
    window: usize,
) -> Result<(), String> {
    let total = ranks.sum(snap.rows.len() as u64);
    let extent = std::array::from_fn(|a| {
        let xs = snap.rows.iter().filter(|_| a < V::D).map(|r| r.x.get(a));
        let lo = xs.clone().fold(f64::INFINITY, f64::min);
        ranks.min_max((lo, xs.fold(f64::NEG_INFINITY, f64::max)))
    });
    let (size, shift) = box_and_shift::<V>(extent, run.boundaries);
    let h_scale = run.hydro.kernel.support(V::D) / run.hydro.kernel.gamma(V::D);
    let columns: Vec<Source> = (0..FIELDS.len())
        .map(Source::Core)
        .chain((0..snap.fields.len()).map(Source::Plugin))
        .collect();
    let widths: Vec<u64> = columns
        .iter()
        .map(|c| c.kind(&snap.fields).width())
        .collect();
    let mut file = None;
    let mut failed = None;
    if let Some(path) = path {
        let laid = layout(snap, &columns, total, t, (size, shift), run);
        let names: Vec<&str> = columns.iter().map(|c| c.name(&snap.fields)).collect();
        match atomic::begin(path) {
            Ok((mut f, tmp)) => match reserve(laid, &names, &mut f) {
                Ok(addresses) => file = Some((f, tmp, addresses)),
                Err(e) => {
                    let _ = std::fs::remove_file(&tmp);
                    failed = Some(e.to_string());
                }
            },
            Err(e) => failed = Some(e.to_string()),
        }
    }
    stream(snap, ranks, window, |row0, rows, fields, order| {
        let Some((f, _, addresses)) = file.as_mut().filter(|_| failed.is_none()) else {
            return;
        };
        for (k, column) in columns.iter().enumerate() {
            let bytes = column.bytes(rows, fields, order, shift, h_scale);
            let at = addresses[k] + row0 * widths[k];
            if let Err(e) = f
                .seek(SeekFrom::Start(at))
                .and_then(|_| f.write_all(&bytes))
            {
                failed = Some(e.to_string());
                return;
            }
        }
    });
    if let Some(((f, tmp, _), path)) = file.zip(path) {
        let done = match failed.take() {
            None => atomic::finish(f, &tmp, path),
            Some(e) => Err(std::io::Error::other(e)),
        };
        if let Err(e) = done {
            let _ = std::fs::remove_file(&tmp);
            failed = Some(e.to_string());
        }
    }
    match ranks.first_text(failed.as_deref()) {
        Some((_, e)) => Err(e),
        None => Ok(()),
    }
}

/// The file of `snap` with `total` gas rows in every dataset, their storage zeros.
fn layout<V: Vector>(
    snap: &Snapshot<V>,
    columns: &[Source],
    total: u64,
    t: f64,
    (size, shift): ([f64; 3], [f64; 3]),
    run: &RunInfo,
) -> FileBuilder {
    let mut file = FileBuilder::new();
    header::<V>(
        &mut file,
        total as usize,
        snap.bodies.len(),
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
    let mut gas = file.create_group("PartType0");
    for column in columns {
        let field = column.field(&snap.fields);
        let kind = column.kind(&snap.fields);
        let ds = gas.create_dataset(field.name);
        let n = total * kind.width() / 8;
        let datatype = if kind == Kind::Ids {
            make_u64_type()
        } else {
            make_f64_type()
        };
        // Zeros from the allocator's zeroed pages: reserved, not resident.
        ds.with_raw_data(datatype, vec![0; (n * 8) as usize], n);
        if kind == Kind::Vectors {
            ds.with_shape(&[total, 3]);
        }
        swift_attrs(ds, field, kernel_gamma, run.units);
    }
    file.add_group(gas.finish());
    if !snap.bodies.is_empty() {
        let b = &snap.bodies;
        let n = b.len() as u64;
        let mut sinks = file.create_group("PartType3");
        for field in FIELDS.iter().filter(|f| BODY_FIELDS.contains(&f.name)) {
            let ds = sinks.create_dataset(field.name);
            let vectors = |v: &mut dyn Iterator<Item = [f64; 3]>| v.flatten().collect::<Vec<_>>();
            match field.name {
                "Coordinates" => ds
                    .with_f64_data(&vectors(&mut b.iter().map(|r| padded(r.x, shift))))
                    .with_shape(&[n, 3]),
                "Velocities" => ds
                    .with_f64_data(&vectors(&mut b.iter().map(|r| padded(r.v, [0.0; 3]))))
                    .with_shape(&[n, 3]),
                "Masses" => ds.with_f64_data(&b.iter().map(|r| r.m).collect::<Vec<_>>()),
                _ => ds.with_u64_data(&b.iter().map(|r| r.id).collect::<Vec<_>>()),
            };
            swift_attrs(ds, field, kernel_gamma, run.units);
        }
        file.add_group(sinks.finish());
    }
    file
}

/// Write `laid` to `f`, skipping its runs of zeros, and find where the storage of each of the
/// gas datasets `names` lies.
fn reserve(laid: FileBuilder, names: &[&str], f: &mut std::fs::File) -> std::io::Result<Vec<u64>> {
    let other = |e: &dyn std::fmt::Display| std::io::Error::other(e.to_string());
    let mut holes = Holes { file: f, len: 0 };
    laid.finish_to(&mut holes).map_err(|e| other(&e))?;
    let len = holes.len;
    f.set_len(len)?;
    let source = hdf5_pure::ReadSeekSource::new(f.try_clone()?).map_err(|e| other(&e))?;
    let read = hdf5_pure::File::from_source(source).map_err(|e| other(&e))?;
    let mut addresses = Vec::new();
    for name in names {
        let ds = read
            .dataset(&format!("PartType0/{name}"))
            .map_err(|e| other(&e))?;
        match ds.layout().map_err(|e| other(&e))? {
            Layout::Contiguous {
                address: Some(a), ..
            } => addresses.push(a),
            // A dataset of no rows has no storage.
            Layout::Contiguous { address: None, .. } => addresses.push(0),
            layout => return Err(other(&format!("{name}: laid out as {layout:?}"))),
        }
    }
    Ok(addresses)
}

/// A file written forward that seeks over long runs of zeros instead of writing them: they
/// are left as holes, which read back as zeros.
struct Holes<'a> {
    file: &'a mut std::fs::File,
    len: u64,
}

impl Write for Holes<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if buf.len() >= 4096 && buf.iter().all(|&b| b == 0) {
            self.file.seek(SeekFrom::Current(buf.len() as i64))?;
        } else {
            self.file.write_all(buf)?;
        }
        self.len += buf.len() as u64;
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

/// The rows of every rank in id order, on the first rank, at most `window` at a time (a
/// collective operation): `put(first row, rows, fields, order)` gets each window's rows and
/// plug-in fields as the ranks sent them and the order that sorts them by id.
///
/// A window is a range of ids, found from the counts of ids below a bound summed over the
/// ranks: halved while it holds more than `window` rows, doubled after one that holds fewer
/// than half, so that ids numbered densely take one count a window and sparse ones a few.
fn stream<V: Vector>(
    snap: &Snapshot<V>,
    ranks: &Ranks,
    window: usize,
    mut put: impl FnMut(u64, &[Row<V>], &[FieldValues], &[usize]),
) {
    let total = ranks.sum(snap.rows.len() as u64);
    let window = window.max(1) as u64;
    let mut lo = ranks.min(snap.rows.first().map_or(u64::MAX, |r| r.id));
    let (mut span, mut row0, mut start) = (window, 0, 0);
    while row0 < total {
        let hi = lo.saturating_add(span);
        let end = start + snap.rows[start..].partition_point(|r| r.id < hi || hi == u64::MAX);
        let count = ranks.sum((end - start) as u64);
        if count > window && span > 1 {
            span /= 2;
            continue;
        }
        let rows = ranks.gather_root(&snap.rows[start..end]);
        let fields: Vec<FieldValues> = snap
            .fields
            .iter()
            .map(|(_, v)| v.gather_root(start..end, ranks))
            .collect();
        if ranks.is_root() {
            let mut order: Vec<usize> = (0..rows.len()).collect();
            order.sort_by_key(|&k| rows[k].id);
            put(row0, &rows, &fields, &order);
        }
        row0 += count;
        start = end;
        lo = hi;
        if count < window / 2 {
            span = span.saturating_mul(2);
        }
    }
}

/// How a gas dataset is stored: `N` values of 8 bytes, or `N x 3`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Kind {
    Scalars,
    Vectors,
    Ids,
}

impl Kind {
    /// Bytes per row.
    fn width(self) -> u64 {
        if self == Kind::Vectors { 24 } else { 8 }
    }
}

/// Where a gas dataset's values come from: a core field (by its place in [`FIELDS`]) or a
/// plug-in's (by its place among the snapshot's fields).
#[derive(Clone, Copy, Debug)]
enum Source {
    Core(usize),
    Plugin(usize),
}

impl Source {
    fn field(self, fields: &[(Field, FieldValues)]) -> &Field {
        match self {
            Source::Core(k) => &FIELDS[k],
            Source::Plugin(k) => &fields[k].0,
        }
    }

    fn name(self, fields: &[(Field, FieldValues)]) -> &'static str {
        self.field(fields).name
    }

    fn kind(self, fields: &[(Field, FieldValues)]) -> Kind {
        match self {
            Source::Core(k) => match FIELDS[k].name {
                "Coordinates" | "Velocities" => Kind::Vectors,
                "ParticleIDs" => Kind::Ids,
                _ => Kind::Scalars,
            },
            Source::Plugin(k) => match fields[k].1 {
                FieldValues::Scalars(_) => Kind::Scalars,
                FieldValues::Vectors(_) => Kind::Vectors,
            },
        }
    }

    /// The little-endian bytes of `rows` (and of their plug-in `fields`) taken in `order`.
    fn bytes<V: Vector>(
        self,
        rows: &[Row<V>],
        fields: &[FieldValues],
        order: &[usize],
        shift: [f64; 3],
        h_scale: f64,
    ) -> Vec<u8> {
        let mut out = Vec::with_capacity(order.len() * 24);
        for &k in order {
            let r = &rows[k];
            let three = |v: [f64; 3]| v.map(f64::to_le_bytes);
            match self {
                Source::Core(c) => match FIELDS[c].name {
                    "Coordinates" => out.extend(three(padded(r.x, shift)).as_flattened()),
                    "Velocities" => out.extend(three(padded(r.v, [0.0; 3])).as_flattened()),
                    "Masses" => out.extend(r.m.to_le_bytes()),
                    "Densities" => out.extend(r.rho.to_le_bytes()),
                    "InternalEnergies" => out.extend(r.u.to_le_bytes()),
                    "SmoothingLengths" => out.extend((r.h * h_scale).to_le_bytes()),
                    "Pressures" => out.extend(r.p.to_le_bytes()),
                    _ => out.extend(r.id.to_le_bytes()),
                },
                Source::Plugin(f) => match &fields[f] {
                    FieldValues::Scalars(v) => out.extend(v[k].to_le_bytes()),
                    FieldValues::Vectors(v) => out.extend(three(v[k]).as_flattened()),
                },
            }
        }
        out
    }
}

/// `v + offset`, zero-padded to three components.
fn padded<V: Vector>(v: V, offset: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|a| if a < V::D { v.get(a) + offset[a] } else { 0.0 })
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
/// added to nebula's coordinates to put them there (SWIFT-aware tools clip to that box), for
/// particles that span `extent`, `(lo, hi)` by axis. A periodic axis is its period, shifted
/// by `-min`; an open or walled axis spans every particle and wall with 1% of the extent to
/// spare on both sides (so the box follows an expanding gas from snapshot to snapshot);
/// unused axes are 1 long, unshifted.
pub fn box_and_shift<V: Vector>(extent: [(f64, f64); 3], b: &Boundaries) -> ([f64; 3], [f64; 3]) {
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
        let lo = lo.map_or(extent[a].0, |w| w.min(extent[a].0));
        let hi = hi.map_or(extent[a].1, |w| w.max(extent[a].1));
        let pad = 0.01 * (hi - lo).max(1e-300);
        size[a] = hi - lo + 2.0 * pad;
        shift[a] = pad - lo;
    }
    (size, shift)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::snapshot::BodyRow;
    use crate::testing::on_ranks;
    use glam::DVec2;

    fn snapshot(ids: impl Iterator<Item = u64>) -> Snapshot<DVec2> {
        let rows: Vec<Row<DVec2>> = ids
            .map(|id| {
                let s = id as f64;
                Row {
                    id,
                    x: DVec2::new(s.sin(), s.cos()),
                    v: DVec2::new(-s, 2.0 * s),
                    m: 1.0 + s,
                    h: 0.1 * s,
                    rho: 3.0 * s,
                    p: 4.0 * s,
                    u: 5.0 * s,
                }
            })
            .collect();
        let info = Field {
            name: "Heat",
            description: "a test field",
            units: (0.0, 2.0, -3.0),
        };
        let heat = FieldValues::Scalars(rows.iter().map(|r| -r.u).collect());
        let bodies = vec![BodyRow {
            id: 1_000_000,
            x: DVec2::ZERO,
            v: DVec2::X,
            m: 2.0,
        }];
        Snapshot {
            rows,
            fields: vec![(info, heat)],
            bodies,
        }
    }

    /// The snapshot written on `size` ranks, each holding the rows `k mod size == rank` of
    /// `snap`, `window` rows at a time.
    fn written(snap: &Snapshot<DVec2>, size: usize, window: usize, path: &Path) -> Vec<u8> {
        let results = write_on(snap, size, window, path);
        assert!(results.iter().all(Result::is_ok), "{results:?}");
        std::fs::read(path).unwrap()
    }

    /// What every rank's [`write`] returns.
    fn write_on(
        snap: &Snapshot<DVec2>,
        size: usize,
        window: usize,
        path: &Path,
    ) -> Vec<Result<(), String>> {
        let hydro = Hydro::default();
        let run = RunInfo {
            name: "windows",
            units: None,
            boundaries: &Boundaries::default(),
            self_gravity: false,
            hydro: &hydro,
            gamma: 5.0 / 3.0,
            settings: serde_json::json!({"a": 1}),
        };
        on_ranks(size, |r, ranks| {
            let keep: Vec<usize> = (0..snap.rows.len()).filter(|k| k % size == r).collect();
            let FieldValues::Scalars(heat) = &snap.fields[0].1 else {
                unreachable!()
            };
            let part = Snapshot {
                rows: keep.iter().map(|&k| snap.rows[k]).collect(),
                fields: vec![(
                    snap.fields[0].0,
                    FieldValues::Scalars(keep.iter().map(|&k| heat[k]).collect()),
                )],
                bodies: snap.bodies.clone(),
            };
            write(
                Some(path).filter(|_| r == 0),
                &part,
                0.5,
                &run,
                &ranks,
                window,
            )
        })
    }

    #[test]
    fn a_snapshot_is_the_same_file_in_any_windows_on_any_ranks() {
        let dir = std::env::temp_dir().join(format!("nebula-windows-{}", std::process::id()));
        let path = dir.join("snap.hdf5");
        // Ids with gaps: windows of ids hold fewer rows than their span.
        let snap = snapshot((0..300u64).map(|k| k * (k + 1) / 2));
        let whole = written(&snap, 1, 1 << 20, &path);
        for (size, window) in [(1, 7), (3, 5), (2, 16), (4, 1000)] {
            assert!(
                written(&snap, size, window, &path) == whole,
                "{size} ranks, {window}"
            );
        }
        let file = hdf5_pure::File::open(&path).unwrap();
        let mut sorted = snap.rows.clone();
        sorted.sort_by_key(|r| r.id);
        let ids = file
            .dataset("PartType0/ParticleIDs")
            .unwrap()
            .read_u64()
            .unwrap();
        assert_eq!(ids, sorted.iter().map(|r| r.id).collect::<Vec<_>>());
        let heat = file.dataset("PartType0/Heat").unwrap().read_f64().unwrap();
        assert_eq!(heat, sorted.iter().map(|r| -r.u).collect::<Vec<_>>());
        let x = file.dataset("PartType0/Coordinates").unwrap();
        assert_eq!(x.shape().unwrap(), [300, 3]);
        let x = x.read_f64().unwrap();
        assert_eq!(x[3 * 299 + 2], 0.0);
        // The open box spans the particles with 1% of their extent to spare on both sides.
        let xs = sorted.iter().map(|r| r.x.x);
        let (lo, hi) = (xs.clone().fold(1.0, f64::min), xs.fold(-1.0, f64::max));
        let pad = 0.01 * (hi - lo);
        let header = file.group("Header").unwrap().attrs().unwrap();
        let Some(AttrValue::F64Array(size)) = header.get("BoxSize") else {
            panic!("a box")
        };
        assert_eq!(size[0], hi - lo + 2.0 * pad);
        assert_eq!(x[3 * 299], sorted[299].x.x + (pad - lo));
        let m = file
            .dataset("PartType3/Masses")
            .unwrap()
            .read_f64()
            .unwrap();
        assert_eq!(m, [2.0]);
        // No temporary is left beside the file.
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        // The first rank's failure to write is every rank's, and leaves nothing behind.
        std::fs::create_dir_all(dir.join("taken.hdf5/x")).unwrap();
        let failed = write_on(&snap, 3, 16, &dir.join("taken.hdf5"));
        assert!(
            failed
                .iter()
                .all(|e| e.as_ref().is_err_and(|e| e.contains("directory"))),
            "{failed:?}"
        );
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 2);
        let _ = std::fs::remove_dir_all(dir);
    }
}
