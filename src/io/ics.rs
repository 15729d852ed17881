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

use hdf5_pure::AttrValue;
use std::path::Path;

/// The gas of a file, in nebula's conventions, each vector with three entries.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FileGas {
    pub x: Vec<[f64; 3]>,
    pub v: Vec<[f64; 3]>,
    pub m: Vec<f64>,
    pub u: Vec<f64>,
    /// Smoothing lengths (support `2h`), when the file has them.
    pub h: Option<Vec<f64>>,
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

fn is_hdf5(path: &Path) -> Result<bool, String> {
    hdf5_pure::is_hdf5(path).map_err(|e| format!("cannot read: {e}"))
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

/// The gas of `path` for a run in `dim` dimensions with adiabatic index `gamma`.
pub fn read(path: &Path, dim: usize) -> Result<FileGas, String> {
    let gas = if is_hdf5(path)? {
        Hdf5::open(path)?.gas(dim)?
    } else {
        csv(&read_text(path)?, dim)?
    };
    check(&gas, dim)?;
    Ok(gas)
}

fn read_text(path: &Path) -> Result<String, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    String::from_utf8(bytes)
        .map_err(|_| "neither an HDF5 file nor a CSV snapshot (not UTF-8 text)".to_string())
}

/// Every value usable: finite, masses and smoothing lengths positive, energies non-negative.
fn check(g: &FileGas, dim: usize) -> Result<(), String> {
    if g.x.is_empty() {
        return Err("the file holds no gas particles".into());
    }
    for k in 0..g.x.len() {
        let bad = |what: &str, value: String| {
            Err(format!(
                "particle {k} (row {k} of the file): {what}, got {value}"
            ))
        };
        if g.x[k][..dim].iter().any(|c| !c.is_finite()) {
            return bad(
                "coordinates must be finite",
                format!("{:?}", &g.x[k][..dim]),
            );
        }
        if g.v[k][..dim].iter().any(|c| !c.is_finite()) {
            return bad("velocities must be finite", format!("{:?}", &g.v[k][..dim]));
        }
        if !(g.m[k].is_finite() && g.m[k] > 0.0) {
            return bad("mass must be > 0", g.m[k].to_string());
        }
        if !(g.u[k].is_finite() && g.u[k] >= 0.0) {
            return bad("internal energy must be >= 0", g.u[k].to_string());
        }
        if let Some(h) = &g.h
            && !(h[k].is_finite() && h[k] > 0.0)
        {
            return bad("smoothing length must be > 0", h[k].to_string());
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

    fn gas(&self, dim: usize) -> Result<FileGas, String> {
        if let Some(d) = self.header_int("Dimension")?
            && d as usize != dim
        {
            return Err(format!(
                "the file is {d}-dimensional (Header/Dimension), the scenario {dim}-dimensional"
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
        let m = match self.find(&["Masses"]) {
            Some(path) => self.scalars(&path, n)?,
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
        let u = match self.find(&["InternalEnergy", "InternalEnergies"]) {
            Some(path) => self.scalars(&path, n)?,
            None => return Err("no dataset PartType0/InternalEnergy (or InternalEnergies)".into()),
        };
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
                Some(values.iter().map(|h| 0.5 * gamma * h).collect())
            }
            None => None,
        };
        Ok(FileGas { x, v, m, u, h })
    }
}

/// A nebula CSV snapshot: `id,x[,y,z],vx[,vy,vz],m,h,...,u`, columns found by name.
fn csv(text: &str, dim: usize) -> Result<FileGas, String> {
    let mut lines = text.lines().enumerate();
    let header: Vec<&str> = lines
        .next()
        .map(|(_, l)| l.split(',').map(str::trim).collect())
        .unwrap_or_default();
    let col = |name: &str| -> Result<usize, String> {
        header.iter().position(|h| *h == name).ok_or_else(|| {
            format!(
                "line 1: no column `{name}` (a nebula CSV snapshot starts `id,x,...,vx,...,m,h,rho,p,u`)"
            )
        })
    };
    let axes = ["x", "y", "z"];
    let vels = ["vx", "vy", "vz"];
    let xs: Vec<usize> = axes[..dim]
        .iter()
        .map(|a| col(a))
        .collect::<Result<_, _>>()?;
    let vs: Vec<usize> = vels[..dim]
        .iter()
        .map(|a| col(a))
        .collect::<Result<_, _>>()?;
    if dim < 3 && header.contains(&axes[dim]) {
        return Err(format!(
            "line 1: the snapshot has a `{}` column: it is of a higher dimension than the \
             scenario ({dim})",
            axes[dim]
        ));
    }
    let (cm, ch, cu) = (col("m")?, col("h")?, col("u")?);
    let mut g = FileGas {
        h: Some(Vec::new()),
        ..FileGas::default()
    };
    for (k, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split(',').collect();
        let get = |c: usize| -> Result<f64, String> {
            let cell = cells.get(c).ok_or_else(|| {
                format!(
                    "line {}: {} cells, expected {}",
                    k + 1,
                    cells.len(),
                    header.len()
                )
            })?;
            cell.trim().parse().map_err(|_| {
                format!(
                    "line {}: `{}` in column `{}` is not a number",
                    k + 1,
                    cell,
                    header[c]
                )
            })
        };
        let mut x = [0.0; 3];
        let mut v = [0.0; 3];
        for a in 0..dim {
            x[a] = get(xs[a])?;
            v[a] = get(vs[a])?;
        }
        g.x.push(x);
        g.v.push(v);
        g.m.push(get(cm)?);
        g.u.push(get(cu)?);
        g.h.as_mut().expect("set above").push(get(ch)?);
    }
    Ok(g)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_csv_snapshot_reads_back_by_column_name() {
        let text = "id,x,y,vx,vy,m,h,rho,p,u\n0,0.5,0.25,1,-1,0.01,0.02,1,0.4,1.5\n\
                    1,0.75,0.25,0,0,0.01,0.02,1,0.4,2\n";
        let g = csv(text, 2).unwrap();
        assert_eq!(g.x, vec![[0.5, 0.25, 0.0], [0.75, 0.25, 0.0]]);
        assert_eq!(g.v[0], [1.0, -1.0, 0.0]);
        assert_eq!(g.m, vec![0.01, 0.01]);
        assert_eq!(g.u, vec![1.5, 2.0]);
        assert_eq!(g.h, Some(vec![0.02, 0.02]));
        assert!(csv(text, 1).unwrap_err().contains("higher dimension"));
        assert!(csv(text, 3).unwrap_err().contains("no column `z`"));
        let bad = "id,x,vx,m,h,rho,p,u\n0,0.5,zero,1,1,1,1,1\n";
        assert_eq!(
            csv(bad, 1).unwrap_err(),
            "line 2: `zero` in column `vx` is not a number"
        );
    }

    #[test]
    fn values_are_checked_per_particle() {
        let mut g = csv(
            "id,x,vx,m,h,rho,p,u\n0,0.5,0,1,1,1,1,1\n1,0.6,0,1,1,1,1,-1\n",
            1,
        )
        .unwrap();
        assert_eq!(
            check(&g, 1).unwrap_err(),
            "particle 1 (row 1 of the file): internal energy must be >= 0, got -1"
        );
        g.u[1] = 1.0;
        g.m[0] = f64::NAN;
        assert!(check(&g, 1).unwrap_err().contains("mass must be > 0"));
        assert!(check(&FileGas::default(), 1).is_err());
    }
}
