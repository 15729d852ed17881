//! The headless driver: build a world from a scenario and its plug-ins, advance it step by
//! step, write the outputs, and measure the result against an exact solution when the
//! scenario names one.

use super::ProgressMode;
use super::checkpoint::{self, Checkpoint, Ledger};
use super::diagnostics::{Drift, Totals};
use super::progress::Progress;
use super::registry;
use super::report::{RankStat, Report};
use super::step_log::{self, StepLog};
use super::{RunError, RunOptions, outputs, write};
use crate::blocks::{BlockClock, BlockStep};
use crate::components::{
    OpeningRates, ParticleId, ParticleInit, PointMass, VelocityDivergence, ViscosityAlpha,
    spawn_particles, spawn_point_mass,
};
use crate::dim::Vector;
use crate::domain::{AxisBoundary, Domain, MAX_PARTICLES};
use crate::footprint::Memory;
use crate::halo::{Halo, HaloReach, agree_health};
use crate::io::snapshot::{self, Row, Snapshot};
use crate::plugins::{Plugin, Summaries};
use crate::ranks::{Bytes, Ranks, push_values, read_values};
use crate::resources::{
    GuardEvent, GuardLog, Health, NeighbourList, SimTime, SystemStat, Timings, Unphysical,
};
use crate::scenario::{Boundary, CheckpointEvery, Scenario, init};
use crate::schedule;
use crate::sets::{Finish, Step};
use crate::systems::{exchange_domains, exchange_halo};
use crate::table::Gas;
use crate::verify::Check;
use bevy_ecs::prelude::World;
use signal_hook::consts::SIGTERM;
use std::sync::atomic::Ordering;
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
    /// On several ranks each makes only its share of the lattice regions' particles.
    pub fn new(scenario: Scenario, extra: Vec<Box<dyn Plugin<V>>>) -> Result<Self, RunError> {
        let ranks = Ranks::default();
        let counted = if ranks.shared() {
            Some(init::count::<V>(&scenario).map_err(RunError::Region)?)
        } else {
            None
        };
        let keep = ranks.share_of(counted.unwrap_or(0));
        let (mine, made) = init::particles_kept::<V>(&scenario, &keep).map_err(RunError::Region)?;
        // Every rank finds the same two numbers: a file whose rows its header miscounts stops
        // them all, before a share could miss a particle.
        if let Some(total) = counted.filter(|&c| c != made) {
            return Err(RunError::Setup(format!(
                "{}: the regions were counted at {total} particles but made {made}",
                scenario.name
            )));
        }
        Self::from_share(scenario, made as usize, &mine, extra)
    }

    /// The world of `scenario`'s settings holding `particles` in place of its regions' (initial
    /// conditions made in code); `extra` plug-ins after the scenario's.
    pub fn with_particles(
        scenario: Scenario,
        particles: &[ParticleInit<V>],
        extra: Vec<Box<dyn Plugin<V>>>,
    ) -> Result<Self, RunError> {
        let mine = share(&Ranks::default(), particles);
        Self::from_share(scenario, particles.len(), mine, extra)
    }

    /// The world of `scenario` holding this rank's share `mine` of `total` particles.
    fn from_share(
        scenario: Scenario,
        total: usize,
        mine: &[ParticleInit<V>],
        extra: Vec<Box<dyn Plugin<V>>>,
    ) -> Result<Self, RunError> {
        assert_eq!(scenario.dimension as usize, V::D, "dimension mismatch");
        if total > MAX_PARTICLES {
            return Err(RunError::Setup(format!(
                "{total} particles: at most {MAX_PARTICLES} are supported"
            )));
        }
        let ranks = Ranks::default();
        let mut plugins = registry::plugins::<V>(&scenario);
        plugins.extend(extra);
        if ranks.shared() {
            too_few(&scenario, total, ranks.size()).map_err(RunError::Setup)?;
        }
        let mut world = World::new();
        let alpha = scenario.hydro.viscosity.alpha;
        spawn_particles(&mut world, mine, alpha, &scenario.integrator);
        let b = &scenario.boundaries;
        crate::systems::insert_core_resources(
            &mut world,
            Domain::<V>::new([axis(b.x), axis(b.y), axis(b.z)]),
            scenario.equation_of_state(),
            &scenario.hydro,
            &scenario.integrator,
            scenario.gravity.as_ref().map_or(1.0, |g| g.constant),
        );
        schedule::install::<V>(&mut world, &plugins);
        Ok(Simulation {
            world,
            scenario,
            plugins: plugins.iter().map(|p| p.name()).collect(),
            _dim: std::marker::PhantomData,
        })
    }

    /// Evaluate the derivatives of the current state.
    pub fn evaluate(&mut self) {
        crate::schedule::evaluate(&mut self.world);
        agree_health(&mut self.world);
    }

    /// The evaluation at the end of a step, and what completes the step after it (the
    /// leapfrog's closing kick).
    fn finish_step(&mut self) {
        crate::schedule::evaluate(&mut self.world);
        self.world.run_schedule(Finish);
        agree_health(&mut self.world);
    }

    /// One step towards `next_stop` (the derivatives at `t` must be current), up to the
    /// evaluation at its end.
    pub fn step(&mut self, next_stop: f64) {
        self.world.resource_mut::<SimTime>().next_stop = next_stop;
        self.world.run_schedule(Step);
        agree_health(&mut self.world);
        // Bevy keeps every removed component of a despawned row (the ghosts the domain
        // exchange drops, the gas a sink takes) for `RemovedComponents` readers until its
        // trackers are cleared, which only an app's frame loop does; nothing here reads them.
        self.world.clear_trackers();
    }

    pub(super) fn ranks(&self) -> Ranks {
        self.world.resource::<Ranks>().clone()
    }

    pub fn time(&self) -> &SimTime {
        self.world.resource::<SimTime>()
    }

    pub fn failure(&self) -> Option<Unphysical> {
        self.world.resource::<Health>().0.clone()
    }

    /// Every particle's state, sorted by id; on several ranks, on the first rank only (a
    /// collective operation).
    pub fn rows(&mut self) -> Vec<Row<V>> {
        snapshot::rows::<V>(&mut self.world)
    }

    /// Every particle's state with the plug-ins' fields, sorted by id, and the point masses;
    /// on several ranks the gas on the first rank only (a collective operation).
    pub fn snapshot(&mut self) -> Snapshot<V> {
        Snapshot::own(&mut self.world).gathered(&self.ranks())
    }

    /// This rank's part of a snapshot: its own particles, or all of them on the first rank
    /// when the outputs read them together ([`outputs::gathers`]; a collective operation).
    fn snapshot_part(&mut self) -> Snapshot<V> {
        let own = Snapshot::own(&mut self.world);
        if outputs::gathers(&self.scenario) {
            own.gathered(&self.ranks())
        } else {
            own
        }
    }

    /// How many gas particles are this rank's own (every one, alone).
    fn own_particles(&mut self) -> usize {
        let rows = self
            .world
            .query_filtered::<(), Gas>()
            .iter(&self.world)
            .count();
        rows - self.world.get_resource::<Halo>().map_or(0, Halo::ghosts)
    }

    /// Run to the end time, writing outputs as the scenario asks.
    ///
    /// The loop runs on a thread of rayon's pool, so that a system whose loop is too small to
    /// split runs inline instead of waking another thread.
    pub fn run(&mut self, opts: &RunOptions) -> Result<Report, RunError> {
        let mut result = None;
        rayon::scope(|_| result = Some(self.run_in_pool(opts, None)));
        result.expect("the scope ran its body")
    }

    /// The world of a checkpoint: the scenario it holds with its plug-ins and `extra` ones
    /// after them (those the run was built with in code), its particles and point masses in
    /// their order, its clock and the plug-ins' kept state.
    pub fn from_checkpoint(
        c: &Checkpoint<V>,
        extra: Vec<Box<dyn Plugin<V>>>,
    ) -> Result<(Self, Ledger<V>), RunError> {
        let scenario: Scenario = ron::from_str(&c.scenario)
            .map_err(|e| RunError::Input(format!("the checkpoint's scenario: {e}")))?;
        let particles: Vec<ParticleInit<V>> = c.gas.iter().map(|p| p.init).collect();
        let mut sim = Self::from_share(scenario, c.total as usize, &particles, extra)?;
        let world = &mut sim.world;
        let mut q = world.query::<(
            &ParticleId,
            &mut ViscosityAlpha,
            &mut VelocityDivergence,
            &mut OpeningRates<V>,
            &mut BlockStep,
        )>();
        for ((id, mut a, mut d, mut o, mut s), p) in q.iter_mut(world).zip(&c.gas) {
            if id.0 != p.init.id {
                return Err(RunError::Input(
                    "the checkpoint's particles are not in table order".into(),
                ));
            }
            a.0 = p.alpha;
            d.0 = p.div_v;
            *o = p.opening;
            *s = p.step;
        }
        // The scenario's bodies were spawned by its plug-in; the checkpoint's replace them.
        let spawned: Vec<_> = world
            .query_filtered::<bevy_ecs::entity::Entity, bevy_ecs::query::With<PointMass>>()
            .iter(world)
            .collect();
        for e in spawned {
            world.despawn(e);
        }
        for b in &c.bodies {
            let e = spawn_point_mass(world, b.body, b.x, b.v, b.m);
            *world
                .get_mut::<OpeningRates<V>>(e)
                .expect("a body has them") = b.opening;
        }
        c.restore_resources(world)
            .map_err(|e| RunError::Input(format!("the checkpoint's plug-in state: {e}")))?;
        Ok((sim, c.ledger.clone()))
    }

    /// Go on from a checkpoint ([`Self::from_checkpoint`]) to the end time.
    pub fn resume(&mut self, opts: &RunOptions, ledger: Ledger<V>) -> Result<Report, RunError> {
        let mut result = None;
        rayon::scope(|_| result = Some(self.run_in_pool(opts, Some(ledger))));
        result.expect("the scope ran its body")
    }

    fn run_in_pool(
        &mut self,
        opts: &RunOptions,
        resumed: Option<Ledger<V>>,
    ) -> Result<Report, RunError> {
        let wall = Instant::now();
        self.world.resource_mut::<Timings>().mark_heap("setup");
        let ranks = self.ranks();
        // The first rank writes the outputs and shows the progress.
        let out = opts.out.as_deref().filter(|_| ranks.is_root());
        let shown = if ranks.is_root() {
            opts.progress
        } else {
            ProgressMode::Quiet
        };
        let check_owned = Check::of(&self.scenario)
            .map_err(|e| RunError::Setup(format!("{}: {e}", self.scenario.name)))?;
        let check = check_owned.as_ref();
        let stops = self.scenario.output_times();
        let end = self.scenario.end_time;
        let mut progress = Progress::new(shown, end);
        let logged = self.scenario.outputs.timesteps;
        let mut steps = StepLog::new(logged, out, self.time().step);
        let (mut book, mut rows) = match resumed {
            // The checkpoint was taken after a step, before its evaluation: finish that step.
            Some(mut book) => {
                let rows =
                    self.after_step(&mut book, &stops, out, check, &mut progress, &mut steps)?;
                (book, rows)
            }
            None => self.start(out, check)?,
        };
        let mut last_checkpoint = Instant::now();
        let mut checkpoint_t = self.time().t;
        // Every rank takes the decisions the first one, which writes, takes.
        let writes = opts.out.is_some();
        while self.failure().is_none() && book.next < stops.len() {
            steps.start(&self.world);
            self.step(stops[book.next]);
            let step = self.time().step;
            let stop = stop_asked(opts, step, &ranks);
            let due = ranks.any(self.checkpoint_due(checkpoint_t, last_checkpoint));
            // With individual time steps a checkpoint or a stop waits for the end of the cycle
            // (a step that ends every particle's), so that the run goes on as if it had not.
            let clock = self.world.resource::<BlockClock>();
            if clock.on && !clock.synchronised && (stop.is_some() || (due && writes)) {
                rows = self.after_step(&mut book, &stops, out, check, &mut progress, &mut steps)?;
                continue;
            }
            if let Some(what) = stop.filter(|_| self.failure().is_none() && self.time().t < end) {
                let time = self.time();
                let stop = Unphysical {
                    system: "driver",
                    particle: time.limiting,
                    time: time.t,
                    what,
                    limit: true,
                };
                self.world.resource_mut::<Health>().fail(stop);
            }
            let due = due || self.failure().is_some_and(|f| f.system == "driver");
            if writes && due && self.time().t < end {
                let dir = opts.out.as_deref();
                self.checkpoint(dir, &mut book, wall.elapsed().as_secs_f64())?;
                self.world
                    .resource_mut::<Timings>()
                    .mark_heap("checkpoints");
                last_checkpoint = Instant::now();
                checkpoint_t = self.time().t;
            }
            rows = self.after_step(&mut book, &stops, out, check, &mut progress, &mut steps)?;
        }
        progress.finish();

        let report = self.report(&book, &rows, check, wall);
        if let Some(dir) = out {
            self.final_outputs(dir, &book.log, &report, &rows, check)?;
            if steps.on() {
                self.step_outputs(dir, &steps)?;
            }
        }
        if report.failure.as_ref().is_some_and(|f| !f.limit) {
            return Err(RunError::Unphysical(Box::new(report)));
        }
        Ok(report)
    }

    /// The first outputs of a fresh run: the resolved scenario, the evaluation at `t = 0`, its
    /// snapshot and measurements, and the ledger they start.
    fn start(
        &mut self,
        out: Option<&std::path::Path>,
        check: Option<&Check>,
    ) -> Result<(Ledger<V>, Vec<Row<V>>), RunError> {
        if let Some(dir) = out {
            let text = format!(
                "// resolved by nebula {}\n{}\n",
                env!("CARGO_PKG_VERSION"),
                self.scenario.to_ron()
            );
            write(&dir.join("scenario.ron"), text.as_bytes())?;
        }
        self.evaluate();
        let snap = self.snapshot_part();
        let first = Totals::<V>::of_world(&mut self.world, 0.0, 0.0, 0);
        let mut book = Ledger {
            next: 0,
            snapshots: Vec::new(),
            log: vec![Totals::<V>::header(), first.csv_row()],
            measurements: Vec::new(),
            momentum_scale: first.momentum_scale,
            first,
            wall_before: 0.0,
            checkpoints: 0,
        };
        self.write_snapshot(out, &snap, check, &mut book.snapshots)?;
        self.measure(&snap.rows, &mut book.measurements);
        self.world.resource_mut::<Timings>().mark_heap("outputs");
        Ok((book, self.kept(snap)))
    }

    /// The rows of snapshot `snap` that the run's end reads: every particle's on the first
    /// rank when the outputs read them together, none otherwise.
    fn kept(&self, snap: Snapshot<V>) -> Vec<Row<V>> {
        if outputs::gathers(&self.scenario) {
            snap.rows
        } else {
            Vec::new()
        }
    }

    /// Whether `outputs.checkpoint_every` has come round since the last checkpoint.
    fn checkpoint_due(&self, checkpoint_t: f64, last_checkpoint: Instant) -> bool {
        match self.scenario.outputs.checkpoint_every {
            Some(CheckpointEvery::Time(every)) => self.time().t >= checkpoint_t + every,
            Some(CheckpointEvery::WallMinutes(m)) => {
                last_checkpoint.elapsed().as_secs_f64() >= 60.0 * m
            }
            None => false,
        }
    }

    /// The run's summary at its end (or stop).
    fn report(
        &mut self,
        book: &Ledger<V>,
        rows: &[Row<V>],
        check: Option<&Check>,
        wall: Instant,
    ) -> Report {
        // Only the first rank holds the rows, and reports.
        let verify = check
            .filter(|_| self.ranks().is_root())
            .map(|c| c.measure(rows, self.scenario.end_time));
        Report {
            name: self.scenario.name.clone(),
            dimension: V::D,
            particles: self.ranks().sum(self.own_particles() as u64) as usize,
            steps: self.time().step,
            end_time: self.time().t,
            wall_seconds: book.wall_before + wall.elapsed().as_secs_f64(),
            systems: self.shared_systems(),
            drift: Drift::between(&book.first, &self.totals(), book.momentum_scale),
            mean_neighbours: self.mean_neighbours(),
            verify,
            failure: self.failure(),
            snapshots: book.snapshots.clone(),
            summaries: Summaries::of(&mut self.world),
            measurements: book.measurements.clone(),
            kernel: self.scenario.hydro.kernel.name(),
            plugins: self.plugins.clone(),
            guards: self.shared_guards(),
            ranks: self.rank_stats(),
            memory: Memory::of::<V>(&mut self.world, rows.len()),
        }
    }

    /// The systems' calls and times on this rank, and the particles they solved on every rank
    /// (a collective operation; every rank runs the same systems in the same order).
    fn shared_systems(&self) -> Vec<SystemStat> {
        let mut systems = self.world.resource::<Timings>().systems.clone();
        let counts: Vec<u64> = systems.iter().map(|s| s.particles).collect();
        let every = self.ranks().gather(&counts);
        if every.iter().all(|c| c.len() == counts.len()) {
            for (k, s) in systems.iter_mut().enumerate() {
                s.particles = every.iter().map(|c| c[k]).sum();
            }
        }
        systems
    }

    /// What the numerical guards did on every rank: the counts and the floor's energy
    /// summed, the worst smoothing length of any (a collective operation).
    fn shared_guards(&self) -> GuardLog {
        let mine = self.world.resource::<GuardLog>().clone();
        let ranks = self.ranks();
        if !ranks.shared() {
            return mine;
        }
        let counts = [
            mine.h_unconverged,
            mine.h_limited,
            mine.u_floored,
            mine.rho_floored,
        ];
        let every = ranks.gather(&counts);
        let sum = |k: usize| every.iter().map(|c| c[k]).sum();
        let energy = ranks.gather_one(mine.u_floor_energy).iter().sum();
        let worst = mine.worst_h.as_ref().map_or(String::new(), |w| {
            format!(
                "{}\u{1}{}\u{1}{}\u{1}{}",
                w.miss, w.particle, w.time, w.what
            )
        });
        let mut bytes = Bytes::new();
        push_values(&mut bytes, worst.as_bytes());
        let worst_h = ranks
            .0
            .all_gather(&bytes)
            .iter()
            .filter_map(|b| {
                let text = String::from_utf8(read_values::<u8>(b)).ok()?;
                let mut parts = text.splitn(4, '\u{1}');
                Some(GuardEvent {
                    miss: parts.next()?.parse().ok()?,
                    particle: parts.next()?.parse().ok()?,
                    time: parts.next()?.parse().ok()?,
                    what: parts.next()?.to_string(),
                })
            })
            .fold(None, |w: Option<GuardEvent>, e| match w {
                Some(w) if w.miss >= e.miss => Some(w),
                _ => Some(e),
            });
        GuardLog {
            h_unconverged: sum(0),
            h_limited: sum(1),
            worst_h,
            u_floored: sum(2),
            u_floor_energy: energy,
            rho_floored: sum(3),
        }
    }

    /// The mean length of the neighbour lists of every rank's own particles (a collective
    /// operation).
    fn mean_neighbours(&self) -> f64 {
        let list = self.world.resource::<NeighbourList>();
        let ranks = self.ranks();
        if !ranks.shared() {
            return list.mean_count();
        }
        let own = self
            .world
            .resource::<Halo>()
            .owned
            .iter()
            .filter(|&&o| o)
            .count();
        let entries = ranks.sum(list.entries.len() as u64);
        entries as f64 / ranks.sum(own as u64).max(1) as f64
    }

    /// Every rank's share and costs, when there are several (a collective operation).
    fn rank_stats(&mut self) -> Vec<RankStat> {
        let ranks = self.ranks();
        if !ranks.shared() {
            return Vec::new();
        }
        let widened = self.world.resource::<HaloReach>().widened;
        let own = self.own_particles();
        let ghosts = self.world.resource::<Halo>().ghosts();
        let timings = self.world.resource::<Timings>();
        let exchange_seconds: f64 = timings
            .systems
            .iter()
            .filter(|s| [exchange_domains::NAME, exchange_halo::NAME].contains(&s.name))
            .map(|s| s.time.as_secs_f64())
            .sum();
        let mine = (
            own as u64,
            ghosts as u64,
            exchange_seconds,
            ranks.0.seconds(),
            peak_mb(),
        );
        ranks
            .gather_one(mine)
            .into_iter()
            .map(|(p, g, x, c, m)| RankStat {
                particles: p as usize,
                ghosts: g as usize,
                exchange_seconds: x,
                collective_seconds: c,
                peak_mb: m,
                evaluations_widened: widened,
            })
            .collect()
    }

    /// The totals of the current state (after an evaluation).
    fn totals(&mut self) -> Totals<V> {
        let time = self.time().clone();
        Totals::of_world(&mut self.world, time.t, time.dt, time.step)
    }

    /// What follows a step: the derivatives at the new state, the diagnostics line, and the
    /// snapshot when the step landed on an output time or the run stopped. Returns the rows
    /// of the last snapshot taken.
    fn after_step(
        &mut self,
        book: &mut Ledger<V>,
        stops: &[f64],
        out: Option<&std::path::Path>,
        check: Option<&Check>,
        progress: &mut Progress,
        steps: &mut StepLog,
    ) -> Result<Vec<Row<V>>, RunError> {
        match self.failure() {
            None => self.finish_step(),
            // A clean stop keeps a consistent final state: density, pressure and
            // potential at the final positions, not the midpoint's.
            Some(stop) if stop.limit => {
                self.world.resource_mut::<Health>().0 = None;
                self.finish_step();
                self.world.resource_mut::<Health>().0 = Some(stop);
            }
            Some(_) => {}
        }
        steps.record(&mut self.world);
        let time = self.time().clone();
        let landed = time.t == stops[book.next];
        let failed = self.failure().is_some();
        // With individual time steps the totals are taken where every particle is at one time
        // (a cycle's end), besides the output times: between them the inactive particles'
        // states are predictions, and the totals' pass over every particle would cost more
        // than the step's own work.
        let clock = *self.world.resource::<BlockClock>();
        if !clock.on || clock.synchronised || landed || failed {
            let last = self.totals();
            book.momentum_scale = book.momentum_scale.max(last.momentum_scale);
            book.log.push(last.csv_row());
        }
        progress.update(time.t, time.step);
        if !(landed || failed) {
            return Ok(Vec::new());
        }
        let snap = self.snapshot_part();
        self.write_snapshot(out, &snap, check, &mut book.snapshots)?;
        self.measure(&snap.rows, &mut book.measurements);
        self.world.resource_mut::<Timings>().mark_heap("outputs");
        if let Some(dir) = out {
            write(
                &dir.join("diagnostics.csv"),
                (book.log.join("\n") + "\n").as_bytes(),
            )?;
            if steps.on() {
                write(&dir.join(step_log::FILE), steps.csv().as_bytes())?;
            }
        }
        if landed {
            book.next += 1;
        }
        Ok(self.kept(snap))
    }

    /// Write the checkpoint of the state after a step (before its evaluation), `wall` seconds
    /// into this part of the run, into `dir`: alone one file, on several ranks every rank's
    /// part and then the first rank's top file ([`checkpoint`]).
    fn checkpoint(
        &mut self,
        dir: Option<&std::path::Path>,
        book: &mut Ledger<V>,
        wall: f64,
    ) -> Result<(), RunError> {
        book.checkpoints += 1;
        let ledger = Ledger {
            wall_before: book.wall_before + wall,
            ..book.clone()
        };
        let mut c = Checkpoint::of(&mut self.world, self.scenario.to_ron(), ledger);
        let Some(dir) = dir else { return Ok(()) };
        let ranks = self.ranks();
        if !ranks.shared() {
            return write(&dir.join(checkpoint::FILE), &c.to_bytes());
        }
        let n = book.checkpoints;
        let (bytes, part) = c.part_bytes(ranks.rank());
        let failed = write(&dir.join(checkpoint::part_name(n, ranks.rank())), &bytes).err();
        if let Some((rank, error)) = ranks.first_text(failed.map(|e| e.to_string()).as_deref()) {
            return Err(RunError::Output {
                path: dir.join(checkpoint::part_name(n, rank)),
                error: format!("rank {rank}: {error}"),
            });
        }
        c.parts = ranks.gather_root(&[part]);
        if !ranks.is_root() {
            return Ok(());
        }
        c.gas.clear();
        write(&dir.join(checkpoint::FILE), &c.to_bytes())?;
        // The earlier checkpoints' parts, now replaced (a failure to remove one only leaves it).
        for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
            if checkpoint::stale_part(&entry.file_name().to_string_lossy(), n) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
        Ok(())
    }
}

/// This process's peak resident memory in MB (0 without `/proc`).
fn peak_mb() -> f64 {
    crate::footprint::rss_peak() as f64 / (1024.0 * 1024.0)
}

/// Whether the particles are too few for the ranks, or `Ok`.
fn too_few(s: &Scenario, particles: usize, ranks: usize) -> Result<(), String> {
    if particles < MIN_PER_RANK * ranks {
        let name = &s.name;
        return Err(format!(
            "{name}: {particles} particles on {ranks} ranks: at least {MIN_PER_RANK} a rank"
        ));
    }
    Ok(())
}

/// A rank's share of the rows it starts with ([`Ranks::share_of`], by index).
fn share<'a, T>(ranks: &Ranks, all: &'a [T]) -> &'a [T] {
    let keep = ranks.share_of(all.len() as u64);
    &all[keep.start as usize..keep.end.min(all.len() as u64) as usize]
}

/// The fewest particles a rank may start with.
const MIN_PER_RANK: usize = 64;

/// Why the run must stop after this step, if it must: a signal (to any rank), or
/// `--max-steps`.
fn stop_asked(opts: &RunOptions, step: u64, ranks: &Ranks) -> Option<String> {
    let signal = opts
        .interrupt
        .as_ref()
        .map_or(0, |s| s.load(Ordering::SeqCst));
    let signal = if ranks.shared() {
        ranks.gather_one(signal).into_iter().max().unwrap_or(0)
    } else {
        signal
    };
    if signal != 0 {
        Some(format!(
            "interrupted by {}",
            if signal == SIGTERM as usize {
                "SIGTERM"
            } else {
                "SIGINT"
            }
        ))
    } else if opts.max_steps.is_some_and(|n| step >= n) {
        Some(format!("step limit reached: {step} steps (--max-steps)"))
    } else {
        None
    }
}
