//! Initial conditions from particle files: the gas (`PartType0`) of a SWIFT or GADGET-format
//! HDF5 file, or a nebula snapshot (HDF5, or the CSV of [`crate::io::snapshot`]).
//!
//! HDF5: `Coordinates` (N x 3, or N x D), `Velocities`, `Masses` (or the header's
//! `MassTable[0]`), `InternalEnergy` or `InternalEnergies` (specific, in the scenario's units;
//! a file with `Flag_Entropy_ICs` set holds entropies and is refused), optional
//! `SmoothingLength(s)`; `ParticleIDs` and `Density` are not used (particles are numbered in
//! region order, densities computed). `Header/Shift`, where present, is subtracted from the
//! coordinates, undoing the shift into `[0, BoxSize)` of nebula's and SWIFT's snapshots. A
//! file's smoothing lengths are SWIFT's `h` (kernel support `gamma_K h`, the dataset's
//! "Kernel support in units of this quantity" attribute, else the cubic spline's); they become
//! nebula's `h` (support `2h`) and are only the density solver's first guess. Values are taken
//! as numbers in the scenario's units; the file's `Units` group is not applied.

use crate::dim::Vector;
use crate::io::snapshot::{Row, read_csv};
use hdf5_pure::AttrValue;
use std::path::Path;

/// The gas of a file as snapshot rows, and what the file did not hold (those values are 0).
#[derive(Clone, Debug, PartialEq)]
pub struct FileGas<V: Vector> {
    pub rows: Vec<Row<V>>,
    /// The file gave smoothing lengths (support `2h`).
    pub has_h: bool,
    /// The file gave densities and pressures (a snapshot's, not initial conditions').
    pub has_density: bool,
    /// The header's time, if any.
    pub time: Option<f64>,
}

/// What a file's header says, read without its particles.
#[derive(Clone, Debug, PartialEq)]
pub struct FileHeader {
    pub count: usize,
    pub dimension: Option<usize>,
    pub box_size: Option<[f64; 3]>,
}

/// The cubic spline's support in units of SWIFT's `h` (Dehnen & Aly 2012, table 1), for a
/// file that does not say.
fn cubic_gamma(dim: usize) -> f64 {
    match dim {
        1 => 1.732051,
        2 => 1.778002,
        _ => 1.825742,
    }
}

/// The header of `path`.
pub fn inspect(path: &Path) -> Result<FileHeader, String> {
    if is_hdf5(path)? {
        let file = Hdf5::open(path)?;
        let shape = file.shape("Coordinates")?;
        Ok(FileHeader {
            count: shape[0] as usize,
            dimension: file.header_int("Dimension")?.map(|d| d as usize),
            box_size: file.box_size()?,
        })
    } else {
        let text = read_text(path)?;
        let count = text
            .lines()
            .skip(1)
            .filter(|l| !l.trim().is_empty())
            .count();
        let header = text.lines().next().unwrap_or("");
        let dimension = ["x", "y", "z"]
            .iter()
            .filter(|c| header.split(',').any(|h| h.trim() == **c))
            .count();
        Ok(FileHeader {
            count,
            dimension: Some(dimension),
            box_size: None,
        })
    }
}

fn read_text(path: &Path) -> Result<String, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    String::from_utf8(bytes)
        .map_err(|_| "neither an HDF5 file nor a CSV snapshot (not UTF-8 text)".to_string())
}

/// Whether `path` is an HDF5 file (else it is read as CSV). Only a regular file is read (a
/// device or a pipe could be endless).
pub fn is_hdf5(path: &Path) -> Result<bool, String> {
    let meta = std::fs::metadata(path).map_err(|e| format!("cannot read: {e}"))?;
    if !meta.is_file() {
        return Err("cannot read: not a regular file".into());
    }
    hdf5_pure::is_hdf5(path).map_err(|e| format!("cannot read: {e}"))
}

/// The gas of `path`, every value checked.
pub fn read<V: Vector>(path: &Path) -> Result<FileGas<V>, String> {
    let gas = if is_hdf5(path)? {
        Hdf5::open(path)?.gas::<V>()?
    } else {
        let shown = path.display().to_string();
        let rows = read_csv::<V>(path).map_err(|e| match e.strip_prefix(shown.as_str()) {
            Some(rest) => format!("line {}", rest.trim_start_matches(':')),
            None => e,
        })?;
        FileGas {
            rows,
            has_h: true,
            has_density: true,
            time: None,
        }
    };
    check(&gas)?;
    Ok(gas)
}

/// Every value usable: finite, masses and smoothing lengths positive, energies non-negative.
fn check<V: Vector>(g: &FileGas<V>) -> Result<(), String> {
    if g.rows.is_empty() {
        return Err("the file holds no gas particles".into());
    }
    for (k, r) in g.rows.iter().enumerate() {
        let bad = |what: &str, value: String| {
            Err(format!(
                "particle {k} (row {k} of the file): {what}, got {value}"
            ))
        };
        let x: Vec<f64> = (0..V::D).map(|a| r.x.get(a)).collect();
        let v: Vec<f64> = (0..V::D).map(|a| r.v.get(a)).collect();
        if x.iter().any(|c| !c.is_finite()) {
            return bad("coordinates must be finite", format!("{x:?}"));
        }
        if v.iter().any(|c| !c.is_finite()) {
            return bad("velocities must be finite", format!("{v:?}"));
        }
        if !(r.m.is_finite() && r.m > 0.0) {
            return bad("mass must be > 0", r.m.to_string());
        }
        if !(r.u.is_finite() && r.u >= 0.0) {
            return bad("internal energy must be >= 0", r.u.to_string());
        }
        if g.has_h && !(r.h.is_finite() && r.h > 0.0) {
            return bad("smoothing length must be > 0", r.h.to_string());
        }
    }
    Ok(())
}

struct Hdf5 {
    file: hdf5_pure::File,
}

fn number(v: &AttrValue) -> Option<Vec<f64>> {
    Some(match v {
        AttrValue::F64(x) => vec![*x],
        AttrValue::F64Array(x) => x.clone(),
        AttrValue::F32(x) => vec![*x as f64],
        AttrValue::F32Array(x) => x.iter().map(|&a| a as f64).collect(),
        AttrValue::I32(x) => vec![*x as f64],
        AttrValue::I32Array(x) => x.iter().map(|&a| a as f64).collect(),
        AttrValue::I64(x) => vec![*x as f64],
        AttrValue::I64Array(x) => x.iter().map(|&a| a as f64).collect(),
        AttrValue::U32(x) => vec![*x as f64],
        AttrValue::U32Array(x) => x.iter().map(|&a| a as f64).collect(),
        AttrValue::U64(x) => vec![*x as f64],
        AttrValue::U64Array(x) => x.iter().map(|&a| a as f64).collect(),
        _ => return None,
    })
}

impl Hdf5 {
    fn open(path: &Path) -> Result<Self, String> {
        let file = hdf5_pure::File::open(path).map_err(|e| format!("cannot open as HDF5: {e}"))?;
        Ok(Hdf5 { file })
    }

    fn header(&self, key: &str) -> Result<Option<Vec<f64>>, String> {
        let Ok(group) = self.file.group("Header") else {
            return Ok(None);
        };
        let attrs = group.attrs().map_err(|e| format!("Header: {e}"))?;
        match attrs.get(key) {
            None => Ok(None),
            Some(v) => number(v)
                .map(Some)
                .ok_or_else(|| format!("Header/{key} is not a number")),
        }
    }

    fn header_int(&self, key: &str) -> Result<Option<i64>, String> {
        Ok(self
            .header(key)?
            .and_then(|v| v.first().copied())
            .map(|v| v as i64))
    }

    /// BoxSize: one number (a cube) or one per axis.
    fn box_size(&self) -> Result<Option<[f64; 3]>, String> {
        Ok(self.header("BoxSize")?.map(|b| match b.as_slice() {
            [l] => [*l; 3],
            _ => [0, 1, 2].map(|a| b.get(a).copied().unwrap_or(1.0)),
        }))
    }

    /// The first of `names` present in `PartType0`.
    fn find(&self, names: &[&str]) -> Option<String> {
        names
            .iter()
            .map(|n| format!("PartType0/{n}"))
            .find(|p| self.file.dataset(p).is_ok())
    }

    fn shape(&self, name: &str) -> Result<Vec<u64>, String> {
        let path = self
            .find(&[name])
            .ok_or_else(|| format!("no dataset PartType0/{name}"))?;
        let ds = self
            .file
            .dataset(&path)
            .map_err(|e| format!("{path}: {e}"))?;
        let shape = ds.shape().map_err(|e| format!("{path}: {e}"))?;
        if shape.is_empty() {
            return Err(format!("{path} is a scalar, not one row per particle"));
        }
        Ok(shape)
    }

    /// A dataset of one value per particle (N or N x 1).
    fn scalars(&self, path: &str, n: usize) -> Result<Vec<f64>, String> {
        let ds = self
            .file
            .dataset(path)
            .map_err(|e| format!("{path}: {e}"))?;
        let values = ds.read_f64().map_err(|e| format!("{path}: {e}"))?;
        if values.len() != n {
            return Err(format!(
                "{path} holds {} values for {n} particles",
                values.len()
            ));
        }
        Ok(values)
    }

    /// A dataset of vectors (N x k, k <= 3; missing axes 0).
    fn vectors(&self, path: &str, n: usize, dim: usize) -> Result<Vec<[f64; 3]>, String> {
        let ds = self
            .file
            .dataset(path)
            .map_err(|e| format!("{path}: {e}"))?;
        let shape = ds.shape().map_err(|e| format!("{path}: {e}"))?;
        let k = if shape.len() == 1 {
            1
        } else {
            shape[1] as usize
        };
        if shape.first().copied() != Some(n as u64) || !(dim..=3).contains(&k) {
            return Err(format!(
                "{path} has shape {shape:?}: expected {n} rows of {dim} to 3 columns"
            ));
        }
        let values = ds.read_f64().map_err(|e| format!("{path}: {e}"))?;
        Ok(values
            .chunks_exact(k)
            .map(|c| [0, 1, 2].map(|a| c.get(a).copied().unwrap_or(0.0)))
            .collect())
    }

    fn optional(&self, names: &[&str], n: usize) -> Result<Option<Vec<f64>>, String> {
        self.find(names).map(|p| self.scalars(&p, n)).transpose()
    }

    fn gas<V: Vector>(&self) -> Result<FileGas<V>, String> {
        let dim = V::D;
        if let Some(d) = self.header_int("Dimension")?
            && d as usize != dim
        {
            return Err(format!(
                "the file is {d}-dimensional (Header/Dimension), not {dim}-dimensional"
            ));
        }
        let entropy = self.header("Flag_Entropy_ICs")?;
        if entropy.is_some_and(|f| f.iter().any(|&x| x != 0.0)) {
            return Err(
                "Header/Flag_Entropy_ICs is set: the file holds entropies, and nebula \
                        reads specific internal energies"
                    .into(),
            );
        }
        let n = self.shape("Coordinates")?[0] as usize;
        let mut x = self.vectors("PartType0/Coordinates", n, dim)?;
        if let Some(shift) = self.header("Shift")? {
            for p in &mut x {
                for (c, s) in p.iter_mut().zip(&shift) {
                    *c -= s;
                }
            }
        }
        let v = match self.find(&["Velocities"]) {
            Some(path) => self.vectors(&path, n, dim)?,
            None => return Err("no dataset PartType0/Velocities".into()),
        };
        let m = match self.optional(&["Masses"], n)? {
            Some(m) => m,
            None => {
                let table = self.header("MassTable")?.unwrap_or_default();
                match table.first() {
                    Some(&m) if m > 0.0 => vec![m; n],
                    _ => {
                        return Err("no dataset PartType0/Masses and no Header/MassTable[0] \
                                    mass for the gas"
                            .into());
                    }
                }
            }
        };
        let u = self
            .optional(&["InternalEnergy", "InternalEnergies"], n)?
            .ok_or("no dataset PartType0/InternalEnergy (or InternalEnergies)")?;
        let h = match self.find(&["SmoothingLength", "SmoothingLengths"]) {
            Some(path) => {
                let gamma = self
                    .file
                    .dataset(&path)
                    .ok()
                    .and_then(|ds| ds.attrs().ok())
                    .and_then(|a| {
                        a.get("Kernel support in units of this quantity")
                            .and_then(number)
                    })
                    .and_then(|g| g.first().copied())
                    .unwrap_or(cubic_gamma(dim));
                let values = self.scalars(&path, n)?;
                Some(values.iter().map(|h| 0.5 * gamma * h).collect::<Vec<_>>())
            }
            None => None,
        };
        let rho = self.optional(&["Densities", "Density"], n)?;
        let p = self.optional(&["Pressures", "Pressure"], n)?;
        let has_density = rho.is_some() && p.is_some();
        let rows = (0..n)
            .map(|k| Row {
                id: k as u64,
                x: V::from_fn(|a| x[k][a]),
                v: V::from_fn(|a| v[k][a]),
                m: m[k],
                h: h.as_ref().map_or(0.0, |h| h[k]),
                rho: rho.as_ref().map_or(0.0, |r| r[k]),
                p: p.as_ref().map_or(0.0, |p| p[k]),
                u: u[k],
            })
            .collect();
        Ok(FileGas {
            rows,
            has_h: h.is_some(),
            has_density,
            time: self.header("Time")?.and_then(|t| t.first().copied()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;

    fn gas(text: &str) -> Result<FileGas<DVec1>, String> {
        let path = std::env::temp_dir().join(format!("nebula-ics-{}.csv", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let g = read::<DVec1>(&path);
        std::fs::remove_file(&path).unwrap();
        g
    }

    #[test]
    fn a_csv_snapshot_reads_back_and_its_values_are_checked() {
        let g = gas("id,x,vx,m,h,rho,p,u\n0,0.5,1,0.01,0.02,1,0.4,1.5\n").unwrap();
        assert_eq!(g.rows[0].x.0, 0.5);
        assert_eq!((g.rows[0].m, g.rows[0].h, g.rows[0].u), (0.01, 0.02, 1.5));
        assert!(g.has_h && g.has_density && g.time.is_none());
        assert_eq!(
            gas("id,x,vx,m,h,rho,p,u\n0,0.5,1,1,1,1,1,1\n1,0.6,0,1,1,1,1,-1\n").unwrap_err(),
            "particle 1 (row 1 of the file): internal energy must be >= 0, got -1"
        );
        assert!(
            gas("id,x,vx,m,h,rho,p,u\n0,0.5,1,0,1,1,1,1\n")
                .unwrap_err()
                .contains("mass must be > 0")
        );
        assert_eq!(
            gas("id,x,vx,m,h,rho,p,u\n0,0.5,zero,1,1,1,1,1\n").unwrap_err(),
            "line 2: a position or velocity is not a number"
        );
        assert!(
            gas("id,x,y,vx,vy,m,h,rho,p,u\n")
                .unwrap_err()
                .contains("1D snapshot")
        );
        assert_eq!(
            gas("id,x,vx,m,h,rho,p,u\n").unwrap_err(),
            "the file holds no gas particles"
        );
    }
}
