//! The headless driver: build a world from a scenario and its plug-ins, advance it step by
//! step, write the outputs, and measure the result against an exact solution when the
//! scenario names one.

use super::progress::Progress;
use super::registry;
use super::report::Report;
use super::{RunError, RunOptions, write};
use crate::components::{ParticleInit, PointMass, spawn_particles};
use crate::dim::Vector;
use crate::domain::{AxisBoundary, Domain, MAX_PARTICLES};
use crate::io::diagnostics::{Drift, Totals};
use crate::io::snapshot::{self, Row};
use crate::plugins::Plugin;
use crate::resources::{GuardLog, Health, NeighbourList, SimTime, Timings, Unphysical};
use crate::scenario::{Boundary, EquationOfState, Scenario, init};
use crate::schedule;
use crate::sets::{Derivatives, Step};
use crate::systems::gravity::GravityStats;
use crate::systems::sinks::SinkLog;
use crate::verify::Check;
use bevy_ecs::prelude::World;
use std::time::Instant;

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
    /// The names of the plug-ins installed, in order.
    pub plugins: Vec<&'static str>,
    _dim: std::marker::PhantomData<V>,
}

impl<V: Vector> Simulation<V> {
    /// The world of `scenario` with the plug-ins it asks for, and `extra` plug-ins after them.
    pub fn new(scenario: Scenario, extra: Vec<Box<dyn Plugin<V>>>) -> Result<Self, RunError> {
        let particles = init::particles::<V>(&scenario).map_err(RunError::Input)?;
        Self::with_particles(scenario, &particles, extra)
    }

    /// The world of `scenario`'s settings holding `particles` in place of its regions' (initial
    /// conditions made in code); `extra` plug-ins after the scenario's.
    pub fn with_particles(
        scenario: Scenario,
        particles: &[ParticleInit<V>],
        extra: Vec<Box<dyn Plugin<V>>>,
    ) -> Result<Self, RunError> {
        assert_eq!(scenario.dimension as usize, V::D, "dimension mismatch");
        if particles.len() > MAX_PARTICLES {
            return Err(RunError::Setup(format!(
                "{} particles: at most {MAX_PARTICLES} are supported",
                particles.len()
            )));
        }
        let mut world = World::new();
        spawn_particles(&mut world, particles);
        let b = &scenario.boundaries;
        schedule::insert_core_resources(
            &mut world,
            Domain::<V>::new([axis(b.x), axis(b.y), axis(b.z)]),
            EquationOfState {
                gamma: scenario.gamma,
            },
            &scenario.hydro,
            &scenario.integrator,
        );
        let mut plugins = registry::plugins::<V>(&scenario);
        plugins.extend(extra);
        schedule::install::<V>(&mut world, scenario.hydro.kernel, &plugins);
        Ok(Simulation {
            world,
            scenario,
            plugins: plugins.iter().map(|p| p.name()).collect(),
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

    /// The plug-ins' fields and the point masses for the snapshot.
    pub fn extras(&mut self) -> snapshot::Extras<V> {
        snapshot::extras::<V>(&mut self.world)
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
            let step = self.time().step;
            if opts.max_steps.is_some_and(|n| step >= n) && self.failure().is_none() {
                let time = self.time();
                let stop = Unphysical {
                    system: "driver",
                    particle: time.limiting,
                    time: time.t,
                    what: format!("step limit reached: {step} steps (--max-steps)"),
                    limit: true,
                };
                self.world.resource_mut::<Health>().fail(stop);
            }
            match self.failure() {
                None => self.evaluate(),
                // A clean stop keeps a consistent final state: density, pressure and
                // potential at the final positions, not the midpoint's.
                Some(stop) if stop.limit => {
                    self.world.resource_mut::<Health>().0 = None;
                    self.evaluate();
                    self.world.resource_mut::<Health>().0 = Some(stop);
                }
                Some(_) => {}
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
            sinks: self
                .world
                .get_resource::<SinkLog>()
                .cloned()
                .unwrap_or_default(),
            gravity_interactions: self.world.get_resource::<GravityStats>().map(|g| {
                let n = g.particles.max(1) as f64;
                (g.last.nodes as f64 / n, g.last.pairs as f64 / n)
            }),
            measurements,
            kernel: self.scenario.hydro.kernel.name(),
            plugins: self.plugins.clone(),
            guards: self.world.resource::<GuardLog>().clone(),
        };
        if let Some(dir) = out {
            self.final_outputs(dir, &log, &report, &rows, check)?;
        }
        if report.failure.as_ref().is_some_and(|f| !f.limit) {
            return Err(RunError::Unphysical(Box::new(report)));
        }
        Ok(report)
    }
}
