//! The headless driver: build a world from a scenario, advance it step by step, write the
//! outputs, and measure the result against an exact solution when the scenario names one.

use crate::components::{PointMass, spawn_particles, spawn_point_mass};
use crate::dim::{DVec1, Vector};
use crate::domain::{AxisBoundary, Domain, MAX_PARTICLES};
use crate::gravity;
use crate::io::atomic::write_atomic;
use crate::io::diagnostics::{Drift, Totals};
use crate::io::hdf5;
use crate::io::plot::{self, Panel};
use crate::io::render::{self, FieldKind};
use crate::io::snapshot::{self, Row};
use crate::measure::Record;
use crate::particles::Particles;
use crate::plugin::Plugin;
use crate::resources::{
    Health, NeighbourList, PotentialEnergy, Settings, SimTime, SystemStat, Timings, Unphysical,
};
use crate::scenario::{Boundary, Integrator, Scenario, SnapshotFormat, SwitchKind, init};
use crate::schedule::{self, Derivatives, Step};
use crate::systems::gravity::GravityStats;
use crate::systems::sinks::SinkLog;
use crate::tree::Tree;
use crate::verify::{Check, VerifyReport};
use bevy_ecs::prelude::World;
use glam::{DVec2, DVec3};
use indicatif::{ProgressBar, ProgressStyle};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How the run reports its progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgressMode {
    /// A progress bar (for a terminal).
    Bar,
    /// A plain line every tenth of the run.
    Lines,
    Quiet,
}

#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output folder; `None` writes nothing.
    pub out: Option<PathBuf>,
    pub progress: ProgressMode,
}

/// What a finished (or stopped) run measured.
#[derive(Clone, Debug)]
pub struct Report {
    pub name: String,
    pub dimension: usize,
    pub particles: usize,
    pub steps: u64,
    pub end_time: f64,
    pub wall_seconds: f64,
    pub systems: Vec<SystemStat>,
    pub drift: Drift,
    pub mean_neighbours: f64,
    pub verify: Option<VerifyReport>,
    pub failure: Option<Unphysical>,
    pub snapshots: Vec<PathBuf>,
    /// The scenario's measurements at every snapshot.
    pub measurements: Vec<Record>,
    /// Point masses at the end, sinks formed, gas accreted.
    pub bodies: usize,
    pub sinks: SinkLog,
    /// Tree interactions per particle in the last gravity walk (nodes, pairs).
    pub gravity_interactions: Option<(f64, f64)>,
}

impl Report {
    /// Wall time per particle per step.
    pub fn seconds_per_particle_step(&self) -> f64 {
        self.wall_seconds / (self.particles as f64 * self.steps.max(1) as f64)
    }

    pub fn summary_json(&self) -> serde_json::Value {
        let systems: serde_json::Map<String, serde_json::Value> = self
            .systems
            .iter()
            .map(|s| {
                (
                    s.name.to_string(),
                    serde_json::json!({"calls": s.calls, "seconds": s.time.as_secs_f64()}),
                )
            })
            .collect();
        serde_json::json!({
            "name": self.name,
            "dimension": self.dimension,
            "status": match &self.failure {
                None => "completed".to_string(),
                Some(f) => format!("stopped: {f}"),
            },
            "steps": self.steps,
            "particles": self.particles,
            "end_time": self.end_time,
            "wall_seconds": self.wall_seconds,
            "seconds_per_particle_step": self.seconds_per_particle_step(),
            "mean_neighbours": self.mean_neighbours,
            "systems": systems,
            "conservation_drift": self.drift,
            "verify": self.verify,
            "measurements": self.measurements,
            "point_masses": self.bodies,
            "sinks_formed": self.sinks.formed,
            "accreted_particles": self.sinks.accreted_particles,
            "accreted_mass": self.sinks.accreted_mass,
            "gravity_interactions_per_particle": self.gravity_interactions,
        })
    }

    /// The end-of-run summary for people.
    pub fn text(&self) -> String {
        let mut s = String::new();
        let status = match &self.failure {
            None => "completed".to_string(),
            Some(f) => format!("STOPPED: {f}"),
        };
        writeln!(s, "{}: {status}", self.name).unwrap();
        writeln!(
            s,
            "  {} particles, {} steps to t = {}, wall {:.3} s, {:.3e} s per particle-step, {:.1} neighbours",
            self.particles,
            self.steps,
            self.end_time,
            self.wall_seconds,
            self.seconds_per_particle_step(),
            self.mean_neighbours
        )
        .unwrap();
        writeln!(s, "  system              calls     seconds").unwrap();
        for st in &self.systems {
            if st.calls == 0 {
                writeln!(s, "  {:<18} skipped", st.name).unwrap();
            } else {
                writeln!(
                    s,
                    "  {:<18} {:>6} {:>11.4}",
                    st.name,
                    st.calls,
                    st.time.as_secs_f64()
                )
                .unwrap();
            }
        }
        writeln!(
            s,
            "  drift: energy {:.3e}, momentum {:.3e}, angular momentum {:.3e}, mass {:.1e}",
            self.drift.energy, self.drift.momentum, self.drift.angular_momentum, self.drift.mass
        )
        .unwrap();
        if let Some((nodes, pairs)) = self.gravity_interactions {
            writeln!(
                s,
                "  gravity: {nodes:.0} nodes and {pairs:.0} particles per particle in the last walk"
            )
            .unwrap();
        }
        if self.bodies > 0 {
            writeln!(
                s,
                "  {} point masses at the end; {} sinks formed; {} gas particles ({:.4e} in mass) accreted",
                self.bodies,
                self.sinks.formed.len(),
                self.sinks.accreted_particles,
                self.sinks.accreted_mass
            )
            .unwrap();
        }
        for rec in &self.measurements {
            let values: Vec<String> = rec
                .values
                .iter()
                .map(|(k, v)| format!("{k} {v:.4e}"))
                .collect();
            writeln!(s, "  t = {:<8} {}", rec.t, values.join(", ")).unwrap();
        }
        if let Some(v) = &self.verify {
            writeln!(
                s,
                "  L1 vs {} on [{}, {}] ({} particles): rho {:.4e}  v {:.4e}  p {:.4e}  u {:.4e}",
                v.solution,
                v.interval.0,
                v.interval.1,
                v.particles,
                v.l1.rho,
                v.l1.v,
                v.l1.p,
                v.l1.u
            )
            .unwrap();
            if let Some(h) = &v.head {
                writeln!(
                    s,
                    "  rarefaction head (density {:.0}% down) at x = {:.4}, exact {:.4} (kink at {:.4})",
                    h.drop * 100.0,
                    h.measured,
                    h.exact,
                    h.exact_kink
                )
                .unwrap();
            }
            if let Some(spread) = v.y_spread {
                writeln!(
                    s,
                    "  density spread across y in the flat band: {:.3}%",
                    spread * 100.0
                )
                .unwrap();
            }
        }
        s
    }
}

#[derive(Debug)]
pub enum RunError {
    /// The run went unphysical; the report and the final snapshot were written.
    Unphysical(Box<Report>),
    Output {
        path: PathBuf,
        error: String,
    },
    Setup(String),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Unphysical(r) => {
                let failure = r.failure.as_ref().expect("an unphysical run has a failure");
                write!(f, "run stopped: {failure}")?;
                if let Some(last) = r.snapshots.last() {
                    write!(f, "; final snapshot {}", last.display())?;
                }
                Ok(())
            }
            RunError::Output { path, error } => write!(f, "{}: {error}", path.display()),
            RunError::Setup(m) => write!(f, "{m}"),
        }
    }
}

impl std::error::Error for RunError {}

/// Physics settings of a scenario.
pub fn settings(s: &Scenario) -> Settings {
    let Integrator::Rk2 {
        courant,
        acceleration,
        min_dt,
    } = s.integrator;
    Settings {
        gamma: s.gamma,
        eta: s.hydro.eta,
        h_tolerance: s.hydro.h_tolerance,
        neighbour_margin: s.hydro.neighbour_margin,
        alpha: s.hydro.viscosity.alpha,
        beta: s.hydro.viscosity.beta,
        epsilon: s.hydro.viscosity.epsilon,
        grad_h: s.hydro.grad_h,
        balsara: s.hydro.viscosity.switch == SwitchKind::Balsara,
        courant,
        acceleration_factor: acceleration,
        min_dt,
        g: s.gravity.as_ref().map_or(1.0, |g| g.constant),
        self_gravity: s
            .gravity
            .as_ref()
            .filter(|g| g.self_gravity)
            .map(|g| gravity::Params {
                g: g.constant,
                opening: g.opening,
                quadrupole: g.quadrupole,
                softening: g.softening,
            }),
        collapse: s.collapse,
        ..Settings::default()
    }
}

fn axis(b: Boundary) -> AxisBoundary {
    match b {
        Boundary::Open => AxisBoundary::Open,
        Boundary::Periodic { min, max } => AxisBoundary::Periodic { min, max },
        Boundary::Wall { min, max } => AxisBoundary::Wall { min, max },
    }
}

/// A world built from a scenario, ready to step.
pub struct Simulation<V: Vector> {
    pub world: World,
    pub scenario: Scenario,
    _dim: std::marker::PhantomData<V>,
}

impl<V: Vector> Simulation<V> {
    pub fn new(scenario: Scenario, plugins: &[Box<dyn Plugin<V>>]) -> Result<Self, RunError> {
        assert_eq!(scenario.dimension as usize, V::D, "dimension mismatch");
        let particles = init::particles::<V>(&scenario);
        if particles.len() > MAX_PARTICLES {
            return Err(RunError::Setup(format!(
                "{} particles: at most {MAX_PARTICLES} are supported",
                particles.len()
            )));
        }
        let mut world = World::new();
        spawn_particles(&mut world, &particles);
        for (k, pm) in scenario
            .gravity
            .iter()
            .flat_map(|g| g.point_masses.iter())
            .enumerate()
        {
            let vec = |c: &[f64]| V::from_fn(|a| c.get(a).copied().unwrap_or(0.0));
            let v = if pm.live { vec(&pm.velocity) } else { V::ZERO };
            spawn_point_mass(
                &mut world,
                PointMass {
                    id: k as u64,
                    softening: pm.softening,
                    live: pm.live,
                    accretion_radius: pm.accretion_radius,
                    spin: glam::DVec3::ZERO,
                },
                vec(&pm.position),
                v,
                pm.mass,
            );
        }
        let b = &scenario.boundaries;
        world.insert_resource(Domain::<V>::new([axis(b.x), axis(b.y), axis(b.z)]));
        world.insert_resource(settings(&scenario));
        world.insert_resource(SimTime::default());
        world.insert_resource(Particles::<V>::default());
        world.insert_resource(Tree::<V>::default());
        world.insert_resource(NeighbourList::default());
        world.insert_resource(Timings::default());
        world.insert_resource(Health::default());
        world.insert_resource(PotentialEnergy::default());
        world.insert_resource(GravityStats::default());
        world.insert_resource(SinkLog::default());
        schedule::install::<V>(&mut world, plugins);
        Ok(Simulation {
            world,
            scenario,
            _dim: std::marker::PhantomData,
        })
    }

    /// Evaluate the derivatives of the current state.
    pub fn evaluate(&mut self) {
        self.world.run_schedule(Derivatives);
    }

    /// One RK2 step towards `next_stop` (the derivatives at `t` must be current).
    pub fn step(&mut self, next_stop: f64) {
        self.world.resource_mut::<SimTime>().next_stop = next_stop;
        self.world.run_schedule(Step);
    }

    pub fn time(&self) -> &SimTime {
        self.world.resource::<SimTime>()
    }

    pub fn failure(&self) -> Option<Unphysical> {
        self.world.resource::<Health>().0.clone()
    }

    pub fn rows(&mut self) -> Vec<Row<V>> {
        snapshot::rows::<V>(&mut self.world)
    }

    /// Gravity fields and point masses for the snapshot.
    pub fn extras(&mut self) -> snapshot::Extras<V> {
        let gravity = self.scenario.gravity.is_some();
        snapshot::extras::<V>(&mut self.world, gravity)
    }

    /// Run to the end time, writing outputs as the scenario asks.
    ///
    /// The loop runs on a thread of rayon's pool, so that a system whose loop is too small to
    /// split runs inline instead of waking another thread.
    pub fn run(&mut self, opts: &RunOptions) -> Result<Report, RunError> {
        let mut result = None;
        rayon::scope(|_| result = Some(self.run_in_pool(opts)));
        result.expect("the scope ran its body")
    }

    fn run_in_pool(&mut self, opts: &RunOptions) -> Result<Report, RunError> {
        let wall = Instant::now();
        let out = opts.out.as_deref();
        let check = Check::of(&self.scenario)
            .map_err(|e| RunError::Setup(format!("{}: {e}", self.scenario.name)))?;
        if let Some(dir) = out {
            let text = format!(
                "// resolved by nebula {}\n{}\n",
                env!("CARGO_PKG_VERSION"),
                self.scenario.to_ron()
            );
            write(&dir.join("scenario.ron"), text.as_bytes())?;
        }
        let stops = self.scenario.output_times();
        let end = self.scenario.end_time;
        let mut progress = Progress::new(opts.progress, end);
        let mut snapshots = Vec::new();
        let mut log = vec![Totals::<V>::header()];
        let mut measurements = Vec::new();

        self.evaluate();
        let mut rows = self.rows();
        let extras = self.extras();
        let first = Totals::<V>::of_world(&mut self.world, 0.0, 0.0, 0);
        let mut momentum_scale = first.momentum_scale;
        let mut last = first.clone();
        log.push(first.csv_row());
        self.snapshot(out, &rows, &extras, check, &mut snapshots)?;
        self.measure(&rows, &mut measurements);
        let mut next = 0;
        while self.failure().is_none() && next < stops.len() {
            self.step(stops[next]);
            if self.failure().is_none() {
                self.evaluate();
            }
            let time = self.time().clone();
            let landed = time.t == stops[next];
            let failed = self.failure().is_some();
            last = Totals::of_world(&mut self.world, time.t, time.dt, time.step);
            momentum_scale = momentum_scale.max(last.momentum_scale);
            log.push(last.csv_row());
            progress.update(time.t, time.step);
            if landed || failed {
                rows = self.rows();
                let extras = self.extras();
                self.snapshot(out, &rows, &extras, check, &mut snapshots)?;
                self.measure(&rows, &mut measurements);
                if let Some(dir) = out {
                    write(
                        &dir.join("diagnostics.csv"),
                        (log.join("\n") + "\n").as_bytes(),
                    )?;
                }
                if landed {
                    next += 1;
                }
            }
        }
        progress.finish();

        let verify = check.map(|c| c.measure(&rows, end));
        let report = Report {
            name: self.scenario.name.clone(),
            dimension: V::D,
            particles: rows.len(),
            steps: self.time().step,
            end_time: self.time().t,
            wall_seconds: wall.elapsed().as_secs_f64(),
            systems: self.world.resource::<Timings>().systems.clone(),
            drift: Drift::between(&first, &last, momentum_scale),
            mean_neighbours: self.world.resource::<NeighbourList>().mean_count(),
            verify,
            failure: self.failure(),
            snapshots,
            bodies: self.world.query::<&PointMass>().iter(&self.world).count(),
            sinks: self.world.resource::<SinkLog>().clone(),
            gravity_interactions: self
                .scenario
                .gravity
                .as_ref()
                .filter(|g| g.self_gravity)
                .map(|_| {
                    let g = self.world.resource::<GravityStats>();
                    let n = g.particles.max(1) as f64;
                    (g.last.nodes as f64 / n, g.last.pairs as f64 / n)
                }),
            measurements,
        };
        if let Some(dir) = out {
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
                self.plot(&dir.join("profiles.png"), &rows, check)?;
            }
        }
        if report.failure.as_ref().is_some_and(|f| !f.limit) {
            return Err(RunError::Unphysical(Box::new(report)));
        }
        Ok(report)
    }

    /// Take the scenario's measurements of `rows`.
    fn measure(&self, rows: &[Row<V>], out: &mut Vec<Record>) {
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

    fn snapshot(
        &self,
        out: Option<&Path>,
        rows: &[Row<V>],
        extras: &snapshot::Extras<V>,
        check: Option<Check>,
        written: &mut Vec<PathBuf>,
    ) -> Result<(), RunError> {
        let Some(dir) = out else { return Ok(()) };
        if !self.scenario.outputs.snapshots {
            return Ok(());
        }
        let stem = dir
            .join("snapshots")
            .join(format!("snap_{:04}", written.len()));
        let format = self.scenario.outputs.format;
        let mut first = None;
        if format != SnapshotFormat::Hdf5 {
            let path = stem.with_extension("csv");
            write(&path, snapshot::to_csv(rows).as_bytes())?;
            first = Some(path);
            if !extras.bodies.is_empty() {
                let bodies = dir
                    .join("snapshots")
                    .join(format!("snap_{:04}_bodies.csv", written.len()));
                write(&bodies, snapshot::bodies_csv(&extras.bodies).as_bytes())?;
            }
        }
        if format != SnapshotFormat::Csv {
            let path = stem.with_extension("hdf5");
            let bytes =
                hdf5::to_hdf5(rows, extras, self.time().t, &self.scenario).map_err(|error| {
                    RunError::Output {
                        path: path.clone(),
                        error,
                    }
                })?;
            write(&path, &bytes)?;
            first.get_or_insert(path);
        }
        let index = written.len();
        written.extend(first);
        if V::D == 2 {
            self.maps(dir, index, rows, check)?;
        }
        Ok(())
    }

    /// The maps of `outputs.maps` for snapshot `index`.
    fn maps(
        &self,
        dir: &Path,
        index: usize,
        rows: &[Row<V>],
        check: Option<Check>,
    ) -> Result<(), RunError> {
        let specs = &self.scenario.outputs.maps;
        if specs.is_empty() {
            return Ok(());
        }
        let t = self.time().t;
        let domain = self.world.resource::<Domain<V>>();
        let mut plane: Vec<Row<DVec2>> = rows.iter().map(to_plane).collect();
        mirror_walls(&mut plane, domain);
        let periods = [0, 1].map(|a| domain.period(a).unwrap_or(0.0));
        let exact = check.map(|c| move |x: f64| c.exact.at(x, t).density);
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
                spec,
                None,
                periods,
                &title,
                overlay,
                &map_path,
                &particles_path,
            )
            .map_err(|error| RunError::Output {
                path: map_path.clone(),
                error,
            })?;
        }
        Ok(())
    }

    fn plot(&self, path: &Path, rows: &[Row<V>], check: Option<Check>) -> Result<(), RunError> {
        let t = self.time().t;
        let xs = rows.iter().map(|r| r.x.get(0));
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
                    .map(|r| {
                        let y = [r.rho, r.u, r.p, r.v.get(0)][k];
                        (r.x.get(0), y)
                    })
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
fn mirror_walls<V: Vector>(plane: &mut Vec<Row<DVec2>>, domain: &Domain<V>) {
    for axis in 0..2 {
        let AxisBoundary::Wall { min, max } = domain.axis(axis) else {
            continue;
        };
        let mut images = Vec::new();
        for r in plane.iter() {
            for w in [min, max].into_iter().flatten() {
                if (r.x[axis] - w).abs() < 2.0 * r.h {
                    let mut m = r.clone();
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

fn write(path: &Path, bytes: &[u8]) -> Result<(), RunError> {
    write_atomic(path, bytes).map_err(|e| RunError::Output {
        path: path.to_path_buf(),
        error: e.to_string(),
    })
}

struct Progress {
    mode: ProgressMode,
    bar: Option<ProgressBar>,
    end: f64,
    next_line: f64,
    start: Instant,
}

impl Progress {
    fn new(mode: ProgressMode, end: f64) -> Self {
        let bar = (mode == ProgressMode::Bar).then(|| {
            let bar = ProgressBar::new(1000);
            bar.set_style(
                ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} [{elapsed} < {eta}]")
                    .expect("a valid template"),
            );
            bar
        });
        Progress {
            mode,
            bar,
            end,
            next_line: 0.1,
            start: Instant::now(),
        }
    }

    fn update(&mut self, t: f64, step: u64) {
        let frac = (t / self.end).clamp(0.0, 1.0);
        match self.mode {
            ProgressMode::Bar => {
                if let Some(bar) = &self.bar {
                    bar.set_position((frac * 1000.0) as u64);
                    bar.set_message(format!("t = {t:.5} step {step}"));
                }
            }
            ProgressMode::Lines => {
                if frac >= self.next_line * (1.0 - 1e-12) {
                    eprintln!(
                        "t = {t:.6} ({:.0}%), step {step}, wall {:.1} s",
                        frac * 100.0,
                        self.start.elapsed().as_secs_f64()
                    );
                    while self.next_line <= frac * (1.0 + 1e-12) {
                        self.next_line += 0.1;
                    }
                }
            }
            ProgressMode::Quiet => {}
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// Build and run a scenario in its dimension.
pub fn run_scenario(scenario: Scenario, opts: &RunOptions) -> Result<Report, RunError> {
    match scenario.dimension {
        1 => Simulation::<DVec1>::new(scenario, &[])?.run(opts),
        2 => Simulation::<DVec2>::new(scenario, &[])?.run(opts),
        _ => Simulation::<DVec3>::new(scenario, &[])?.run(opts),
    }
}
