//! Global state of a run: time, settings, neighbour lists, timings and health.

use bevy_ecs::prelude::Resource;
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

/// Physics and numerics of a run, resolved from the scenario (every default filled in).
#[derive(Resource, Clone, Debug)]
pub struct Settings {
    pub gamma: f64,
    /// `h = eta (m / rho)^(1/D)`.
    pub eta: f64,
    /// Relative tolerance of the `h`-`rho` iteration.
    pub h_tolerance: f64,
    /// Neighbour lists are built for `h (1 + margin)`, so `h` may grow that much before
    /// a new search is needed.
    pub neighbour_margin: f64,
    pub alpha: f64,
    pub beta: f64,
    pub epsilon: f64,
    /// Pressure forces with the grad-h terms of Springel & Hernquist (2002); without them,
    /// the paper's equations with the kernel-averaged gradient.
    pub grad_h: bool,
    /// Balsara switch on (`f_i` computed) or off (`f_i = 1`).
    pub balsara: bool,
    pub courant: f64,
    pub acceleration_factor: f64,
    /// A time step below this stops the run as collapsed.
    pub min_dt: f64,
    pub leaf_size: usize,
    /// The gravitational constant (self-gravity and point masses).
    pub g: f64,
    /// Tree self-gravity, when on.
    pub self_gravity: Option<crate::gravity::Params>,
    /// Clean stops and sinks for a runaway collapse (the scenario's section as it stands).
    pub collapse: crate::scenario::Collapse,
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

impl Default for Settings {
    fn default() -> Self {
        Settings {
            gamma: 1.4,
            eta: 1.2,
            h_tolerance: 1e-4,
            neighbour_margin: 0.1,
            alpha: 1.0,
            beta: 0.5,
            epsilon: 0.01,
            grad_h: true,
            balsara: true,
            courant: 0.3,
            acceleration_factor: 0.25,
            min_dt: 1e-12,
            leaf_size: 8,
            g: 1.0,
            self_gravity: None,
            collapse: crate::scenario::Collapse::default(),
        }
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
}

impl NeighbourList {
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

/// Calls and wall time of each system, in registration order.
#[derive(Resource, Clone, Debug, Default)]
pub struct Timings {
    pub systems: Vec<SystemStat>,
}

#[derive(Clone, Debug)]
pub struct SystemStat {
    pub name: &'static str,
    pub calls: u64,
    pub time: Duration,
}

impl Timings {
    /// Make a system known, so that a system that never runs is reported as skipped.
    pub fn register(&mut self, name: &'static str) {
        if !self.systems.iter().any(|s| s.name == name) {
            self.systems.push(SystemStat {
                name,
                calls: 0,
                time: Duration::ZERO,
            });
        }
    }

    /// Record one call of `name` that began at `start`.
    pub fn record(&mut self, name: &'static str, start: Instant) {
        let elapsed = start.elapsed();
        self.register(name);
        let stat = self
            .systems
            .iter_mut()
            .find(|s| s.name == name)
            .expect("registered above");
        stat.calls += 1;
        stat.time += elapsed;
    }

    pub fn calls(&self, name: &str) -> u64 {
        self.systems
            .iter()
            .find(|s| s.name == name)
            .map_or(0, |s| s.calls)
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

/// Run condition: nothing has gone unphysical yet.
pub fn healthy(health: bevy_ecs::prelude::Res<Health>) -> bool {
    health.is_ok()
}
