//! Particle snapshots: one CSV row per particle, sorted by id, header
//! `id,x[,y,z],vx[,vy,vz],m,h,rho,p,u` (`u` the specific internal energy, `h` the smoothing
//! length of [`crate::kernel`]). Numbers are written in the shortest form that reads
//! back to the same `f64`.

use crate::components::*;
use crate::dim::Vector;
use crate::halo::own;
use crate::io::fields::{FieldInfo, FieldValues, OutputFields};
use crate::ranks::Ranks;
use bevy_ecs::prelude::World;
use std::fmt::Write;

/// One particle's state as written to a snapshot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Row<V: Vector> {
    pub id: u64,
    pub x: V,
    pub v: V,
    pub m: f64,
    pub h: f64,
    pub rho: f64,
    pub p: f64,
    pub u: f64,
}

/// This rank's own particles' states (every particle's, alone), sorted by id.
pub fn own_rows<V: Vector>(world: &mut World) -> Vec<Row<V>> {
    let mut q = world.query::<(
        &ParticleId,
        &Position<V>,
        &Velocity<V>,
        &Mass,
        &SmoothingLength,
        &Density,
        &Pressure,
        &InternalEnergy,
    )>();
    let rows = q.iter(world).map(|(id, x, v, m, h, rho, p, u)| Row {
        id: id.0,
        x: x.0,
        v: v.0,
        m: m.0,
        h: h.0,
        rho: rho.0,
        p: p.0,
        u: u.0,
    });
    let mut out = own(world, rows);
    out.sort_by_key(|r| r.id);
    out
}

/// Every particle's state, sorted by id (with several ranks, on the first rank only: every
/// rank's own particles; the others get none; a collective operation).
pub fn rows<V: Vector>(world: &mut World) -> Vec<Row<V>> {
    let mine = own_rows::<V>(world);
    let Some(ranks) = world.get_resource::<Ranks>().filter(|r| r.shared()) else {
        return mine;
    };
    let mut out = ranks.gather_root(&mine);
    out.sort_by_key(|r| r.id);
    out
}

/// A point mass as written to a snapshot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyRow<V: Vector> {
    pub id: u64,
    pub x: V,
    pub v: V,
    pub m: f64,
}

/// What a snapshot holds: gas rows sorted by id, the plug-ins' fields (each in the rows'
/// order) and the point masses (which every rank holds). [`Snapshot::own`] takes a rank's
/// own gas; [`Snapshot::gathered`] puts every rank's on the first.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Snapshot<V: Vector> {
    pub rows: Vec<Row<V>>,
    pub fields: Vec<(FieldInfo, FieldValues)>,
    pub bodies: Vec<BodyRow<V>>,
}

impl<V: Vector> Snapshot<V> {
    /// This rank's own gas particles (every one, alone) and the point masses.
    pub fn own(world: &mut World) -> Self {
        let registered = world
            .get_resource::<OutputFields>()
            .map(|f| f.0.clone())
            .unwrap_or_default();
        let fields = registered
            .iter()
            .map(|f| (f.info, (f.read)(world)))
            .collect();
        let mut q = world.query::<(&PointMass, &Position<V>, &Velocity<V>, &Mass)>();
        let mut bodies: Vec<BodyRow<V>> = q
            .iter(world)
            .map(|(b, x, v, m)| BodyRow {
                id: b.id,
                x: x.0,
                v: v.0,
                m: m.0,
            })
            .collect();
        bodies.sort_by_key(|b| b.id);
        Self {
            rows: own_rows(world),
            fields,
            bodies,
        }
    }

    /// Every rank's gas on the first rank, sorted by id, and none on the others (a collective
    /// operation); alone, the same snapshot.
    pub fn gathered(self, ranks: &Ranks) -> Self {
        if !ranks.shared() {
            return self;
        }
        let all = 0..self.rows.len();
        let rows = ranks.gather_root(&self.rows);
        let mut order: Vec<usize> = (0..rows.len()).collect();
        order.sort_by_key(|&k| rows[k].id);
        let fields = self
            .fields
            .iter()
            .map(|(info, v)| {
                let v = match v.gather_root(all.clone(), ranks) {
                    FieldValues::Scalars(v) => {
                        FieldValues::Scalars(order.iter().map(|&k| v[k]).collect())
                    }
                    FieldValues::Vectors(v) => {
                        FieldValues::Vectors(order.iter().map(|&k| v[k]).collect())
                    }
                };
                (*info, v)
            })
            .collect();
        Self {
            rows: order.iter().map(|&k| rows[k]).collect(),
            fields,
            bodies: self.bodies,
        }
    }
}

/// The point masses as CSV, header `id,x[,y,z],vx[,vy,vz],m`.
pub fn bodies_csv<V: Vector>(bodies: &[BodyRow<V>]) -> String {
    let mut s = kinematic_header(V::D);
    s.push_str(",m\n");
    for b in bodies {
        write_kinematics(&mut s, b.id, b.x, b.v);
        writeln!(s, ",{:?}", b.m).unwrap();
    }
    s
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// `id,x[,y,z],vx[,vy,vz]`.
fn kinematic_header(d: usize) -> String {
    let mut h = String::from("id");
    for a in AXES.iter().take(d) {
        h.push(',');
        h.push_str(a);
    }
    for a in AXES.iter().take(d) {
        h.push_str(",v");
        h.push_str(a);
    }
    h
}

/// `id,x...,v...` of one row, numbers in shortest round-trip form.
fn write_kinematics<V: Vector>(s: &mut String, id: u64, x: V, v: V) {
    write!(s, "{id}").unwrap();
    for a in 0..V::D {
        write!(s, ",{:?}", x.get(a)).unwrap();
    }
    for a in 0..V::D {
        write!(s, ",{:?}", v.get(a)).unwrap();
    }
}

pub fn header(d: usize) -> String {
    kinematic_header(d) + ",m,h,rho,p,u"
}

pub fn to_csv<V: Vector>(rows: &[Row<V>]) -> String {
    let mut s = header(V::D);
    s.push('\n');
    for r in rows {
        write_kinematics(&mut s, r.id, r.x, r.v);
        writeln!(s, ",{:?},{:?},{:?},{:?},{:?}", r.m, r.h, r.rho, r.p, r.u).unwrap();
    }
    s
}

/// Read a snapshot CSV written by [`to_csv`] for dimension `V`.
pub fn read_csv<V: Vector>(path: &std::path::Path) -> Result<Vec<Row<V>>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    // Every row the writer makes ends its line: a file that does not was cut short.
    if !text.is_empty() && !text.ends_with('\n') {
        return Err(format!(
            "{}:{}: the last line is cut short (no line end)",
            path.display(),
            text.lines().count()
        ));
    }
    let mut lines = text.lines();
    let head = lines.next().unwrap_or_default();
    if head != header(V::D) {
        return Err(format!(
            "{}:1: expected the header `{}` of a {}D snapshot, found `{head}`",
            path.display(),
            header(V::D),
            V::D
        ));
    }
    let d = V::D;
    lines
        .enumerate()
        .map(|(k, line)| {
            let bad = |what: &str| format!("{}:{}: {what}", path.display(), k + 2);
            let f: Vec<&str> = line.split(',').collect();
            if f.len() != 2 * d + 6 {
                return Err(bad(&format!(
                    "expected {} columns, found {}",
                    2 * d + 6,
                    f.len()
                )));
            }
            let num = |i: usize| {
                f[i].parse::<f64>()
                    .map_err(|_| bad(&format!("`{}` is not a number", f[i])))
            };
            Ok(Row {
                id: f[0]
                    .parse()
                    .map_err(|_| bad(&format!("`{}` is not an id", f[0])))?,
                x: V::from_fn(|a| num(1 + a).unwrap_or(f64::NAN)),
                v: V::from_fn(|a| num(1 + d + a).unwrap_or(f64::NAN)),
                m: num(2 * d + 1)?,
                h: num(2 * d + 2)?,
                rho: num(2 * d + 3)?,
                p: num(2 * d + 4)?,
                u: num(2 * d + 5)?,
            })
            .and_then(|r: Row<V>| {
                if (0..d).all(|a| r.x.get(a).is_finite() && r.v.get(a).is_finite()) {
                    Ok(r)
                } else {
                    Err(bad("a position or velocity is not a number"))
                }
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    #[test]
    fn header_and_rows_follow_the_contract() {
        assert_eq!(header(1), "id,x,vx,m,h,rho,p,u");
        assert_eq!(header(3), "id,x,y,z,vx,vy,vz,m,h,rho,p,u");
        let row = Row {
            id: 3,
            x: DVec2::new(0.1, 0.2),
            v: DVec2::new(-1.0, 0.0),
            m: 1.0,
            h: 0.5,
            rho: 2.0,
            p: 0.4,
            u: 0.5,
        };
        let csv = to_csv(std::slice::from_ref(&row));
        assert_eq!(
            csv,
            "id,x,y,vx,vy,m,h,rho,p,u\n3,0.1,0.2,-1.0,0.0,1.0,0.5,2.0,0.4,0.5\n"
        );
        let path = std::env::temp_dir().join(format!("nebula-csv-{}.csv", std::process::id()));
        std::fs::write(&path, &csv).unwrap();
        assert_eq!(read_csv::<DVec2>(&path).unwrap(), vec![row]);
        std::fs::write(&path, csv.replace("0.4", "x")).unwrap();
        assert!(
            read_csv::<DVec2>(&path)
                .unwrap_err()
                .contains(":2: `x` is not a number")
        );
        std::fs::remove_file(&path).unwrap();
    }
}
