//! Global state of a run: time, neighbour lists, step limits, timings and health. The
//! physics settings are the scenario's sections, each its own resource ([`crate::scenario`]).

use bevy_ecs::prelude::{Res, ResMut, Resource};
use bevy_ecs::system::SystemParam;
use std::time::{Duration, Instant};

/// Simulation clock.
#[derive(Resource, Clone, Debug, Default)]
pub struct SimTime {
    /// Current time `t`.
    pub t: f64,
    /// Step being taken (`t -> t + dt`), set by the time-step system.
    pub dt: f64,
    /// Completed steps.
    pub step: u64,
    /// Next time the run must land on exactly (an output or the end).
    pub next_stop: f64,
    /// The current step was cut to end exactly on `next_stop`.
    pub lands: bool,
    /// Time at the start of the current step.
    pub step_start: f64,
    /// The step the stability conditions allow (before any cut to land on a stop), and the
    /// particle that sets it.
    pub stable_dt: f64,
    pub limiting: u64,
}

impl SimTime {
    /// End the step that began at `step_start`: the clock on `step_start + dt`, or exactly on
    /// the next stop when the step was cut to reach it.
    pub fn complete_step(&mut self) {
        self.t = if self.lands {
            self.next_stop
        } else {
            self.step_start + self.dt
        };
        self.step += 1;
    }
}

/// The steps the plug-ins allow this step: their limit systems lower it before the time-step
/// system runs, which then resets it. It keeps each limit both ways, so it needs no mode:
/// * `dt`, the smallest of them all, and the `particle` that set it (0 for a limit that is no
///   gas particle's): the run's step with global time steps;
/// * for individual time steps, the limits on every particle (`every`, set by
///   `every_particle`), each gas row's own (`rows`, by gas row, empty when no plug-in set one),
///   and those that are no gas particle's, a point mass's (`run`), which bound the run's step
///   but cut no other particle's bin.
#[derive(Resource, Clone, Debug, PartialEq)]
pub struct StepLimit {
    pub dt: f64,
    pub particle: u64,
    pub every: f64,
    pub every_particle: u64,
    pub rows: Vec<f64>,
    pub run: f64,
}

impl Default for StepLimit {
    fn default() -> Self {
        StepLimit {
            dt: f64::INFINITY,
            particle: 0,
            every: f64::INFINITY,
            every_particle: 0,
            rows: Vec::new(),
            run: f64::INFINITY,
        }
    }
}

impl StepLimit {
    /// Lower every particle's limit to `dt` (set by `particle`) if that is smaller.
    pub fn lower(&mut self, dt: f64, particle: u64) {
        self.lower_least(dt, particle);
        if dt < self.every {
            self.every = dt;
            self.every_particle = particle;
        }
    }

    /// Lower the limit of gas row `row` (of `rows`, particle `particle`) to `dt`.
    pub fn lower_row(&mut self, row: usize, rows: usize, dt: f64, particle: u64) {
        self.lower_least(dt, particle);
        if self.rows.len() != rows {
            self.rows.clear();
            self.rows.resize(rows, f64::INFINITY);
        }
        self.rows[row] = self.rows[row].min(dt);
    }

    /// Lower the limit that is no gas particle's (reported as particle 0 with global steps).
    pub fn lower_run(&mut self, dt: f64) {
        self.lower_least(dt, 0);
        self.run = self.run.min(dt);
    }

    /// No limit, for the next step; the rows' buffer is kept for the next plug-in to fill.
    pub fn reset(&mut self) {
        let mut rows = std::mem::take(&mut self.rows);
        rows.clear();
        *self = StepLimit {
            rows,
            ..StepLimit::default()
        };
    }

    fn lower_least(&mut self, dt: f64, particle: u64) {
        if dt < self.dt {
            self.dt = dt;
            self.particle = particle;
        }
    }

    /// Gas row `row`'s own limit from `rows`, besides `dt`.
    pub fn of_row(&self, row: usize) -> f64 {
        self.rows.get(row).copied().unwrap_or(f64::INFINITY)
    }
}

/// Gravitational potential energy of the last evaluation: `self_gravity = 1/2 sum m phi_self`,
/// `external` that of the gas in the point masses' field plus the point masses' mutual energy.
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq)]
pub struct PotentialEnergy {
    pub self_gravity: f64,
    pub external: f64,
}

impl PotentialEnergy {
    pub fn total(&self) -> f64 {
        self.self_gravity + self.external
    }
}

/// Symmetric neighbour lists in compressed rows: the entries of slot `i` are
/// `entries[offsets[i]..offsets[i + 1]]`, each packed as in [`crate::domain::encode`].
#[derive(Resource, Clone, Debug, Default)]
pub struct NeighbourList {
    pub offsets: Vec<u32>,
    pub entries: Vec<u32>,
    /// Smoothing length each list was built for, times `1 + margin`.
    pub reach_h: Vec<f64>,
    /// The rows whose lists were built (`None`: every row); the others' lists are empty.
    pub rows: Option<Vec<bool>>,
    /// With `rows`: the rows listed, ascending.
    pub listed_rows: Vec<u32>,
    /// With `rows`: the rows listed and every row their lists name, each once. These are the
    /// rows an evaluation reads: a quantity that is a function of a row's own state (the
    /// pressure, the switch factor, the force terms) is needed on these only.
    pub reached: Vec<u32>,
    /// Every row `false`: the search's scratch mask for `reached`.
    pub seen: Vec<bool>,
    /// A particle outgrew its list in the density iteration, and the lists are to be searched
    /// again once the ghosts hold their owners' new `h` (several ranks only).
    pub outgrown: bool,
}

impl NeighbourList {
    /// Whether row `i`'s list was built.
    pub fn listed(&self, i: usize) -> bool {
        self.rows.as_ref().is_none_or(|r| r[i])
    }

    /// The rows listed, ascending; `None` when every row is.
    pub fn listed_rows(&self) -> Option<&[u32]> {
        self.rows.as_ref().map(|_| &self.listed_rows[..])
    }

    /// The listed rows when they hold every active row of a table of `rows` rows: the lists
    /// are of that table, on one process (`!shared`; on several ranks the active ghosts are
    /// not listed). `None` otherwise, or when every row is listed.
    pub fn listed_for(&self, rows: usize, shared: bool) -> Option<&[u32]> {
        self.listed_rows().filter(|_| !shared && self.len() == rows)
    }

    /// Set `reached` from the listed rows and their entries, in a table of `n` rows: each row
    /// once, marked in `seen`, which is left clear.
    pub fn mark_reached(&mut self, n: usize) {
        let NeighbourList {
            listed_rows,
            entries,
            reached,
            seen,
            ..
        } = self;
        reached.clear();
        seen.resize(n, false);
        let named = entries.iter().map(|&e| crate::domain::decode(e).0 as u32);
        for j in listed_rows.iter().copied().chain(named) {
            if !std::mem::replace(&mut seen[j as usize], true) {
                reached.push(j);
            }
        }
        for &j in reached.iter() {
            seen[j as usize] = false;
        }
    }

    /// The rows an evaluation reads ([`NeighbourList::reached`]), each once, in no particular
    /// order; `None` when every row is listed.
    pub fn reached_rows(&self) -> Option<&[u32]> {
        self.rows.as_ref().map(|_| &self.reached[..])
    }

    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.entries[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Mean number of entries per particle.
    pub fn mean_count(&self) -> f64 {
        if self.is_empty() {
            0.0
        } else {
            self.entries.len() as f64 / self.len() as f64
        }
    }
}

/// Calls and wall time of each system, in registration order, and the particles it
/// evaluated (the systems that count them: the density's are the run's particle updates).
#[derive(Resource, Clone, Debug, Default)]
pub struct Timings {
    pub systems: Vec<SystemStat>,
    /// The most heap live in each span of the run outside the systems (the setup, the
    /// outputs), by name ([`crate::heap`]).
    pub heap_marks: Vec<(&'static str, u64)>,
}

#[derive(Clone, Debug)]
pub struct SystemStat {
    pub name: &'static str,
    pub calls: u64,
    pub time: Duration,
    pub particles: u64,
    /// Bytes the system keeps from call to call (its scratch buffers), as it last said.
    pub held: u64,
    /// The most heap live during any of its calls ([`crate::heap`]; 0 when not counted).
    pub heap_peak: u64,
}

impl Timings {
    /// Make a system known, so that a system that never runs is reported as skipped.
    pub fn register(&mut self, name: &'static str) {
        if !self.systems.iter().any(|s| s.name == name) {
            self.systems.push(SystemStat {
                name,
                calls: 0,
                time: Duration::ZERO,
                particles: 0,
                held: 0,
                heap_peak: 0,
            });
        }
    }

    /// Record one call of `name` that began at `start`. The heap's mark since the last
    /// record is this call's: the systems run one at a time, and nothing between them holds
    /// much.
    pub fn record(&mut self, name: &'static str, start: Instant) {
        let elapsed = start.elapsed();
        let stat = self.stat(name);
        stat.calls += 1;
        stat.time += elapsed;
        stat.heap_peak = stat
            .heap_peak
            .max(crate::heap::counters().take_window() as u64);
    }

    /// Record the heap's mark since the last record as that of the span `name`.
    pub fn mark_heap(&mut self, name: &'static str) {
        let mark = crate::heap::counters().take_window() as u64;
        match self.heap_marks.iter_mut().find(|(n, _)| *n == name) {
            Some((_, m)) => *m = (*m).max(mark),
            None => self.heap_marks.push((name, mark)),
        }
    }

    /// Say that `name` keeps `bytes` from call to call.
    pub fn hold(&mut self, name: &'static str, bytes: u64) {
        self.stat(name).held = bytes;
    }

    fn stat(&mut self, name: &'static str) -> &mut SystemStat {
        self.register(name);
        self.systems
            .iter_mut()
            .find(|s| s.name == name)
            .expect("registered above")
    }

    /// Count `n` particles evaluated by `name`.
    pub fn count(&mut self, name: &'static str, n: u64) {
        self.stat(name).particles += n;
    }

    pub fn calls(&self, name: &str) -> u64 {
        self.systems
            .iter()
            .find(|s| s.name == name)
            .map_or(0, |s| s.calls)
    }

    /// The particles `name` has counted so far.
    pub fn particles(&self, name: &str) -> u64 {
        self.systems
            .iter()
            .find(|s| s.name == name)
            .map_or(0, |s| s.particles)
    }
}

/// What went unphysical, where and when.
#[derive(Clone, Debug, PartialEq)]
pub struct Unphysical {
    pub system: &'static str,
    pub particle: u64,
    pub time: f64,
    pub what: String,
    /// A bound the scenario set (a clean stop), not a failure.
    pub limit: bool,
}

impl std::fmt::Display for Unphysical {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} at t = {:.9e}: particle {}: {}",
            self.system, self.time, self.particle, self.what
        )
    }
}

/// The first unphysical state met; once set, the remaining systems of the step are skipped
/// and the driver stops the run after writing a final snapshot.
#[derive(Resource, Clone, Debug, Default)]
pub struct Health(pub Option<Unphysical>);

impl Health {
    pub fn is_ok(&self) -> bool {
        self.0.is_none()
    }

    pub fn fail(&mut self, failure: Unphysical) {
        if self.0.is_none() {
            self.0 = Some(failure);
        }
    }
}

/// What a system reports to: the health a failure goes to, stamped with the time, and the
/// timings its run is recorded in.
#[derive(SystemParam)]
pub struct Reporting<'w> {
    pub time: Res<'w, SimTime>,
    pub health: ResMut<'w, Health>,
    pub timings: ResMut<'w, Timings>,
}

/// Run condition: nothing has gone unphysical yet.
pub fn healthy(health: bevy_ecs::prelude::Res<Health>) -> bool {
    health.is_ok()
}

/// Energy that left the gas through plug-ins, so the energy budget of the diagnostics still
/// closes: `accreted`, carried into point masses with accreted gas (its internal energy, its
/// kinetic energy relative to the body and its potential energy in the body's field), and
/// `radiated`, taken by source terms (cooling). A plug-in that adds to it keeps it in
/// checkpoints ([`crate::plugins::App::keep`]).
#[derive(Resource, Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyLedger {
    pub accreted: f64,
    pub radiated: f64,
}

/// The gravitational constant `G`: the scenario's `gravity.constant`, 1 without gravity. Its
/// one home: self-gravity, point masses, sinks and external potentials all read it here.
#[derive(Resource, Clone, Copy, Debug, PartialEq)]
pub struct GravitationalConstant(pub f64);

/// One particle a numerical guard acted on.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct GuardEvent {
    pub particle: u64,
    pub time: f64,
    pub what: String,
    /// How far from what it wanted: `|ln(h_wanted / h)|` for a smoothing length.
    #[serde(skip)]
    pub miss: f64,
}

/// What the numerical guards did over the run, counted in particle-evaluations: smoothing
/// lengths the solver left unconverged after its iterations or held at the 0.5-2x bound of one
/// evaluation, and the optional floors (`hydro.u_min`, `hydro.rho_min`) applied.
#[derive(Resource, Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct GuardLog {
    pub h_unconverged: u64,
    pub h_limited: u64,
    /// The particle whose accepted `h` was furthest from the one its density asked for.
    pub worst_h: Option<GuardEvent>,
    pub u_floored: u64,
    /// Energy the `u` floor added (sum of `m (u_min - u)`).
    pub u_floor_energy: f64,
    pub rho_floored: u64,
}

impl GuardLog {
    /// Keep `event` as the worst smoothing length if it misses by more.
    pub fn note_h(&mut self, event: GuardEvent) {
        if self.worst_h.as_ref().is_none_or(|w| event.miss > w.miss) {
            self.worst_h = Some(event);
        }
    }

    /// Whether any guard acted.
    pub fn acted(&self) -> bool {
        self.h_unconverged + self.h_limited + self.u_floored + self.rho_floored > 0
    }
}
