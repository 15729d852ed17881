//! What a run writes: snapshots (CSV and HDF5), maps, the profile plot, the measurements,
//! each through a temporary file renamed into place.

use super::driver::Simulation;
use super::step_log::{self, StepLog};
use super::{Report, RunError, write};
use crate::dim::Vector;
use crate::domain::{AxisBoundary, Domain};
use crate::io::hdf5;
use crate::io::plot::{self, Panel};
use crate::io::render;
use crate::io::snapshot::{self, Row, Snapshot};
use crate::io::step_plot;
use crate::measure::Record;
use crate::scenario::{FieldKind, Scenario, SnapshotFormat};
use crate::verify::Check;
use glam::DVec2;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Whether the outputs of `s` read every particle at once on the first rank (the CSV
/// snapshots, the maps, the measurements, the profile plot and the check): else a snapshot
/// streams each rank's particles into its file ([`hdf5::write`]) and no rank holds them all.
pub fn gathers(s: &Scenario) -> bool {
    let o = &s.outputs;
    (o.snapshots && o.format != SnapshotFormat::Hdf5)
        || (s.dimension == 2 && !o.maps.is_empty())
        || !s.measure.is_empty()
        || o.profile_plot
        || s.verify.is_some()
}

impl<V: Vector> Simulation<V> {
    /// What the HDF5 snapshots record of the scenario.
    fn run_info(&self) -> hdf5::RunInfo<'_> {
        let s = &self.scenario;
        hdf5::RunInfo {
            name: &s.name,
            units: s.units.as_ref(),
            boundaries: &s.boundaries,
            self_gravity: s.gravity.is_some(),
            hydro: &s.hydro,
            gamma: s.gamma,
            settings: serde_json::to_value(s).expect("plain data"),
        }
    }

    /// What a run writes at its end: `diagnostics.csv`, `measurements.csv`, `summary.json`
    /// and, in 1D, `profiles.png`.
    pub(super) fn final_outputs(
        &self,
        dir: &Path,
        log: &[String],
        report: &Report,
        rows: &[Row<V>],
        check: Option<&Check>,
    ) -> Result<(), RunError> {
        write(
            &dir.join("diagnostics.csv"),
            (log.join("\n") + "\n").as_bytes(),
        )?;
        if !report.measurements.is_empty() {
            write(
                &dir.join("measurements.csv"),
                measurements_csv(&report.measurements).as_bytes(),
            )?;
        }
        let json = serde_json::to_string_pretty(&report.summary_json()).expect("plain data");
        write(&dir.join("summary.json"), json.as_bytes())?;
        if self.scenario.outputs.profile_plot && report.failure.is_none() {
            self.plot(&dir.join("profiles.png"), rows, check)?;
        }
        Ok(())
    }

    /// `timesteps.csv` and its picture, `timesteps.png` ([`crate::io::step_plot`]).
    pub(super) fn step_outputs(&self, dir: &Path, steps: &StepLog) -> Result<(), RunError> {
        write(&dir.join(step_log::FILE), steps.csv().as_bytes())?;
        let points: Vec<(f64, f64)> = steps
            .points()
            .into_iter()
            .map(|(_, updates, wall)| (updates as f64, wall))
            .collect();
        let path = dir.join("timesteps.png");
        step_plot::draw(&path, &self.scenario.name, &points)
            .map_err(|error| RunError::Output { path, error })
    }

    /// The scenario's measurements of `rows` (on the first rank, which holds them).
    pub(super) fn measure(&self, rows: &[Row<V>], out: &mut Vec<Record>) {
        if !self.ranks().is_root() {
            return;
        }
        let t = self.time().t;
        let mut values = Vec::new();
        let mut rings = Vec::new();
        for m in &self.scenario.measure {
            let r = m.take(rows, t);
            values.extend(r.values);
            rings.extend(r.rings);
        }
        if !self.scenario.measure.is_empty() {
            out.push(Record { t, values, rings });
        }
    }

    /// Write snapshot `written.len()` of `snap` into `out` (the first rank's, where the run
    /// writes; a collective operation). `snap` is every rank's own part, or everything
    /// gathered on the first rank when the outputs need it ([`gathers`]).
    pub(super) fn write_snapshot(
        &self,
        out: Option<&Path>,
        snap: &Snapshot<V>,
        check: Option<&Check>,
        written: &mut Vec<PathBuf>,
    ) -> Result<(), RunError> {
        if !self.scenario.outputs.snapshots || !self.ranks().any(out.is_some()) {
            return Ok(());
        }
        let stem = |dir: &Path| {
            dir.join("snapshots")
                .join(format!("snap_{:04}", written.len()))
        };
        let format = self.scenario.outputs.format;
        let mut first = None;
        if let Some(dir) = out.filter(|_| format != SnapshotFormat::Hdf5) {
            let path = stem(dir).with_extension("csv");
            write(&path, snapshot::to_csv(&snap.rows).as_bytes())?;
            first = Some(path);
            if !snap.bodies.is_empty() {
                let bodies = dir
                    .join("snapshots")
                    .join(format!("snap_{:04}_bodies.csv", written.len()));
                write(&bodies, snapshot::bodies_csv(&snap.bodies).as_bytes())?;
            }
        }
        if format != SnapshotFormat::Csv {
            let path = out.map(|dir| stem(dir).with_extension("hdf5"));
            let ranks = self.ranks();
            hdf5::write(
                path.as_deref(),
                snap,
                self.time().t,
                &self.run_info(),
                &ranks,
                hdf5::WINDOW,
            )
            .map_err(|error| RunError::Output {
                path: path.clone().unwrap_or_default(),
                error,
            })?;
            if let Some(path) = path {
                first.get_or_insert(path);
            }
        }
        let Some(dir) = out else { return Ok(()) };
        let index = written.len();
        written.extend(first);
        if V::D == 2 {
            self.maps(dir, index, &snap.rows, check)?;
        }
        Ok(())
    }

    /// The maps of `outputs.maps` for snapshot `index`.
    fn maps(
        &self,
        dir: &Path,
        index: usize,
        rows: &[Row<V>],
        check: Option<&Check>,
    ) -> Result<(), RunError> {
        let specs = &self.scenario.outputs.maps;
        if specs.is_empty() {
            return Ok(());
        }
        let t = self.time().t;
        let domain = self.world.resource::<Domain<V>>();
        let mut plane: Vec<Row<DVec2>> = rows.iter().map(to_plane).collect();
        mirror_walls(&mut plane, domain, self.scenario.hydro.kernel.support(V::D));
        let periods = [0, 1].map(|a| domain.period(a).unwrap_or(0.0));
        let exact = check
            .filter(|c| c.along_x())
            .map(|c| move |x: f64| c.exact.at(x, t).density);
        let title = format!("{}: t = {t}", self.scenario.name);
        for (k, spec) in specs.iter().enumerate() {
            let suffix = if specs.len() > 1 {
                format!("_{k}")
            } else {
                String::new()
            };
            let map_path = dir.join("maps").join(format!("map_{index:04}{suffix}.png"));
            let particles_path = dir
                .join("maps")
                .join(format!("particles_{index:04}{suffix}.png"));
            let overlay = exact
                .as_ref()
                .filter(|_| spec.field == FieldKind::Density)
                .map(|f| f as &dyn Fn(f64) -> f64);
            render::render(
                &plane,
                self.scenario.hydro.kernel,
                spec,
                None,
                periods,
                &render::Picture {
                    title: &title,
                    exact_y: overlay,
                    map_path: &map_path,
                    particles_path: &particles_path,
                },
            )
            .map_err(|error| RunError::Output {
                path: map_path.clone(),
                error,
            })?;
        }
        Ok(())
    }

    pub(super) fn plot(
        &self,
        path: &Path,
        rows: &[Row<V>],
        check: Option<&Check>,
    ) -> Result<(), RunError> {
        let t = self.time().t;
        let located: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| check.map_or((r.x.get(0), r.v.get(0)), |c| c.coordinate(r)))
            .collect();
        let xs = located.iter().map(|l| l.0);
        let (lo, hi) = match check {
            Some(c) => c.interval,
            None => xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            }),
        };
        let exact: Vec<(f64, [f64; 4])> = match check {
            Some(c) => (0..=2000)
                .map(|k| {
                    let x = lo + (hi - lo) * k as f64 / 2000.0;
                    let s = c.exact.at(x, t);
                    let u = s.pressure / ((self.scenario.gamma - 1.0) * s.density);
                    (x, [s.density, u, s.pressure, s.velocity])
                })
                .collect(),
            None => Vec::new(),
        };
        let names = [
            "density",
            "specific internal energy",
            "pressure",
            "velocity",
        ];
        let panels: Vec<Panel> = (0..4)
            .map(|k| Panel {
                name: names[k],
                points: rows
                    .iter()
                    .zip(&located)
                    .map(|(r, &(x, v))| (x, [r.rho, r.u, r.p, v][k]))
                    .collect(),
                exact: exact.iter().map(|(x, q)| (*x, q[k])).collect(),
            })
            .collect();
        let title = format!("{}: N = {}, t = {}", self.scenario.name, rows.len(), t);
        plot::profiles(path, &title, (lo, hi), &panels).map_err(|error| RunError::Output {
            path: path.to_path_buf(),
            error,
        })
    }
}

/// Add the mirror images of the particles near walls, which the pair loops see, so that a
/// map does not fade at a wall.
fn mirror_walls<V: Vector>(plane: &mut Vec<Row<DVec2>>, domain: &Domain<V>, reach: f64) {
    for axis in 0..2 {
        let AxisBoundary::Wall { min, max } = domain.axis(axis) else {
            continue;
        };
        let mut images = Vec::new();
        for r in plane.iter() {
            for w in [min, max].into_iter().flatten() {
                if (r.x[axis] - w).abs() < reach * r.h {
                    let mut m = *r;
                    m.x[axis] = 2.0 * w - r.x[axis];
                    m.v[axis] = -r.v[axis];
                    images.push(m);
                }
            }
        }
        plane.extend(images);
    }
}

/// A row of a 2D run as a plane row (the first two axes).
fn to_plane<V: Vector>(r: &Row<V>) -> Row<DVec2> {
    Row {
        id: r.id,
        x: DVec2::new(r.x.get(0), r.x.get(1)),
        v: DVec2::new(r.v.get(0), r.v.get(1)),
        m: r.m,
        h: r.h,
        rho: r.rho,
        p: r.p,
        u: r.u,
    }
}

/// One line per snapshot: `t` and every measured value.
fn measurements_csv(records: &[Record]) -> String {
    let mut s = String::from("t");
    for (k, _) in &records[0].values {
        write!(s, ",{k}").unwrap();
    }
    s.push('\n');
    for r in records {
        write!(s, "{:?}", r.t).unwrap();
        for (_, v) in &r.values {
            write!(s, ",{v:?}").unwrap();
        }
        s.push('\n');
    }
    s
}
