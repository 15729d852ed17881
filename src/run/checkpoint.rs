//! Checkpoints: everything a run needs to go on exactly as if it had not stopped.
//!
//! A checkpoint is taken between a step and the evaluation of the derivatives that follows it
//! (with individual time steps, one that ends every particle's step, a cycle's end, so that the
//! evaluation is of all of them), and holds what that evaluation starts from and what the driver has written: the gas in
//! table order (id, position, velocity, mass, `u`, `h`, the viscosity switch's `alpha_i`,
//! `div v` and the gravitational acceleration, which warm-start the `h` iteration, the
//! switch's `d(div v)/dt`, and the derivatives a leapfrog step opened with, which its closing
//! kick needs, and the individual step it is on), the point masses, the clocks (`SimTime`,
//! `DensityClock`, `BlockClock`), the guards' `GuardLog`, the driver's record of its outputs
//! (the next output time, the snapshots, the diagnostics lines, the measurements, the first
//! totals), and one section for each resource or column a plug-in keeps
//! ([`crate::plugins::persist`]: the sinks' log, the energy ledger, self-gravity's last `|g|`,
//! ...). No random numbers are drawn after set-up, so there is no generator state to keep. The run goes on from it
//! with the same operations in the same order, so its outputs are those of the run that was
//! never stopped, to the bit, at any thread count (every parallel loop writes per particle in
//! table order).
//!
//! Format: `NEBULA-CHECKPOINT\n`, the format number, then little-endian fields
//! ([`crate::io::binary`]), the nebula version and the resolved scenario first, the plug-ins'
//! sections (name, version, bytes) after the core state, and an FNV-1a checksum of everything
//! before it at the end. A checkpoint of
//! another version or format, cut short, or changed, is refused with what is wrong.

use super::diagnostics::Totals;
use crate::blocks::{BlockClock, BlockStep};
use crate::components::{
    InternalEnergy, Mass, OpeningRates, ParticleId, ParticleInit, PointMass, Position,
    SmoothingLength, Velocity, VelocityDivergence, ViscosityAlpha,
};
use crate::dim::Vector;
use crate::halo::gather_own;
use crate::io::binary::{Reader, Writer, fnv1a};
use crate::measure::{Record, Ring};
use crate::plugins::persist::{Kept, Section};
use crate::resources::{GuardEvent, GuardLog, SimTime};
use crate::systems::density::DensityClock;
use bevy_ecs::prelude::World;
use std::path::PathBuf;

const MAGIC: &[u8] = b"NEBULA-CHECKPOINT\n";
const FORMAT: u32 = 5;
/// The checkpoint's name in a run's output folder.
pub const FILE: &str = "checkpoint";

/// One gas particle as the next evaluation needs it: its state of record, and what warm-starts
/// the `h` iteration.
#[derive(Clone, Copy, Debug)]
pub struct GasState<V: Vector> {
    pub init: ParticleInit<V>,
    /// `alpha_i` of a time-dependent viscosity switch.
    pub alpha: f64,
    pub div_v: f64,
    pub opening: OpeningRates<V>,
    /// The step it is on (individual time steps).
    pub step: BlockStep,
}

/// One point mass.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyState<V: Vector> {
    pub body: PointMass,
    pub x: V,
    pub v: V,
    pub m: f64,
    pub opening: OpeningRates<V>,
}

/// What the driver has written so far.
#[derive(Clone, Debug, PartialEq)]
pub struct Ledger<V: Vector> {
    /// Index of the next output time.
    pub next: usize,
    pub snapshots: Vec<PathBuf>,
    /// `diagnostics.csv`, line by line.
    pub log: Vec<String>,
    pub measurements: Vec<Record>,
    pub first: Totals<V>,
    pub momentum_scale: f64,
    /// Wall time of the run's earlier parts.
    pub wall_before: f64,
}

/// A checkpoint, read or to be written.
#[derive(Clone, Debug)]
pub struct Checkpoint<V: Vector> {
    /// The resolved scenario, as RON.
    pub scenario: String,
    pub gas: Vec<GasState<V>>,
    pub bodies: Vec<BodyState<V>>,
    pub time: SimTime,
    pub density_clock: f64,
    pub block_clock: BlockClock,
    pub guards: GuardLog,
    pub ledger: Ledger<V>,
    /// The plug-ins' kept state.
    pub sections: Vec<Section>,
}

impl<V: Vector> Checkpoint<V> {
    /// The state of `world` and the driver's `ledger`. With several ranks, every rank's own
    /// particles in the global order, one process's table order (a collective operation): the
    /// checkpoint is the one one process writes, and resumes at any rank count.
    pub fn of(world: &mut World, scenario: String, ledger: Ledger<V>) -> Self {
        let mut q = world.query::<(
            &ParticleId,
            &Position<V>,
            &Velocity<V>,
            &Mass,
            &InternalEnergy,
            &SmoothingLength,
            &ViscosityAlpha,
            &VelocityDivergence,
            &OpeningRates<V>,
            &BlockStep,
        )>();
        let gas: Vec<GasState<V>> = q
            .iter(world)
            .map(|(id, x, v, m, u, h, a, d, o, s)| GasState {
                init: ParticleInit {
                    id: id.0,
                    x: x.0,
                    v: v.0,
                    m: m.0,
                    u: u.0,
                    h: h.0,
                },
                alpha: a.0,
                div_v: d.0,
                opening: *o,
                step: *s,
            })
            .collect();
        let gas = gather_own(world, gas.into_iter());
        let mut b = world.query::<(
            &PointMass,
            &Position<V>,
            &Velocity<V>,
            &Mass,
            &OpeningRates<V>,
        )>();
        let bodies = b
            .iter(world)
            .map(|(body, x, v, m, o)| BodyState {
                body: *body,
                x: x.0,
                v: v.0,
                m: m.0,
                opening: *o,
            })
            .collect();
        Checkpoint {
            scenario,
            gas,
            bodies,
            time: world.resource::<SimTime>().clone(),
            density_clock: world.resource::<DensityClock>().evaluated_at,
            block_clock: *world.resource::<BlockClock>(),
            guards: world.resource::<GuardLog>().clone(),
            ledger,
            sections: world.resource::<Kept>().clone().sections(world),
        }
    }

    /// Put the clocks, the guards' log and the plug-ins' kept state back into `world` (whose
    /// particles came from `gas`), or say which section does not fit its plug-ins.
    pub fn restore_resources(&self, world: &mut World) -> Result<(), String> {
        *world.resource_mut::<SimTime>() = self.time.clone();
        world.resource_mut::<DensityClock>().evaluated_at = self.density_clock;
        *world.resource_mut::<BlockClock>() = self.block_clock;
        *world.resource_mut::<GuardLog>() = self.guards.clone();
        world
            .resource::<Kept>()
            .clone()
            .restore(world, &self.sections)
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer(MAGIC.to_vec());
        w.u32(FORMAT);
        w.str(env!("CARGO_PKG_VERSION"));
        w.u64(V::D as u64);
        w.str(&self.scenario);
        let t = &self.time;
        for x in [t.t, t.dt, t.next_stop, t.step_start, t.stable_dt] {
            w.f64(x);
        }
        w.u64(t.step);
        w.u64(t.limiting);
        w.u64(u64::from(t.lands));
        w.f64(self.density_clock);
        let c = &self.block_clock;
        w.u64(u64::from(c.on));
        w.f64(c.cycle_start);
        w.f64(c.cycle_end);
        w.u64(c.tick);
        w.u64(c.next);
        w.u64(u64::from(c.synchronised));
        let g = &self.guards;
        for n in [g.h_unconverged, g.h_limited, g.u_floored, g.rho_floored] {
            w.u64(n);
        }
        w.f64(g.u_floor_energy);
        w.opt(&g.worst_h, |w, e| {
            w.u64(e.particle);
            w.f64(e.time);
            w.str(&e.what);
            w.f64(e.miss);
        });
        let l = &self.ledger;
        w.u64(l.next as u64);
        w.list(&l.snapshots, |w, p| w.str(&p.to_string_lossy()));
        w.list(&l.log, |w, s| w.str(s));
        w.list(&l.measurements, |w, r| {
            w.f64(r.t);
            w.list(&r.values, |w, (k, v)| {
                w.str(k);
                w.f64(*v);
            });
            w.list(&r.rings, |w, g| {
                for x in [g.r_in, g.r_out, g.mean, g.spread, g.rms] {
                    w.f64(x);
                }
            });
        });
        w.totals(&l.first);
        w.f64(l.momentum_scale);
        w.f64(l.wall_before);
        w.list(&self.bodies, |w, b| {
            w.u64(b.body.id);
            w.f64(b.body.softening);
            w.u64(u64::from(b.body.live));
            w.opt(&b.body.accretion_radius, |w, r| w.f64(*r));
            for a in b.body.spin.to_array() {
                w.f64(a);
            }
            w.vector(b.x);
            w.vector(b.v);
            w.f64(b.m);
            w.vector(b.opening.a);
            w.f64(b.opening.du);
        });
        w.list(&self.gas, |w, g| {
            let p = &g.init;
            w.u64(p.id);
            w.vector(p.x);
            w.vector(p.v);
            for x in [p.m, p.u, p.h, g.alpha, g.div_v] {
                w.f64(x);
            }
            w.vector(g.opening.a);
            w.f64(g.opening.du);
            w.u64(g.step.start);
            w.u64(g.step.end);
            w.u64(u64::from(g.step.bin));
        });
        w.list(&self.sections, |w, s| {
            w.str(&s.name);
            w.u32(s.version);
            w.bytes(&s.bytes);
        });
        let sum = fnv1a(&w.0);
        w.u64(sum);
        w.0
    }

    /// Read a checkpoint, or say why it cannot be used.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let (pos, dim) = open(bytes)?;
        if dim != V::D {
            return Err(format!("a {dim}D checkpoint read as {}D", V::D));
        }
        let r = &mut Reader {
            bytes: &bytes[..bytes.len() - 8],
            pos,
        };
        let scenario = r.str()?;
        let (time, density_clock, block_clock) = clocks(r)?;
        let guards = guards(r)?;
        let ledger = ledger(r)?;
        let bodies = r.list(body)?;
        let gas = r.list(gas)?;
        let sections = r.list(|r| {
            Ok(Section {
                name: r.str()?,
                version: r.u32()?,
                bytes: r.bytes()?,
            })
        })?;
        if r.pos != r.bytes.len() {
            return Err("damaged: bytes left after the last section".into());
        }
        Ok(Checkpoint {
            scenario,
            gas,
            bodies,
            time,
            density_clock,
            block_clock,
            guards,
            ledger,
            sections,
        })
    }
}

/// The run's clocks: the time and step, the density's last solve, the block steps' cycle.
fn clocks(r: &mut Reader) -> Result<(SimTime, f64, BlockClock), String> {
    let mut time = SimTime {
        t: r.f64()?,
        dt: r.f64()?,
        next_stop: r.f64()?,
        step_start: r.f64()?,
        stable_dt: r.f64()?,
        ..SimTime::default()
    };
    time.step = r.u64()?;
    time.limiting = r.u64()?;
    time.lands = r.u64()? != 0;
    let density_clock = r.f64()?;
    let block_clock = BlockClock {
        on: r.u64()? != 0,
        cycle_start: r.f64()?,
        cycle_end: r.f64()?,
        tick: r.u64()?,
        next: r.u64()?,
        synchronised: r.u64()? != 0,
    };
    Ok((time, density_clock, block_clock))
}

/// What the numerical guards did so far.
fn guards(r: &mut Reader) -> Result<GuardLog, String> {
    let mut guards = GuardLog {
        h_unconverged: r.u64()?,
        h_limited: r.u64()?,
        u_floored: r.u64()?,
        rho_floored: r.u64()?,
        ..GuardLog::default()
    };
    guards.u_floor_energy = r.f64()?;
    guards.worst_h = r.opt(|r| {
        Ok(GuardEvent {
            particle: r.u64()?,
            time: r.f64()?,
            what: r.str()?,
            miss: r.f64()?,
        })
    })?;
    Ok(guards)
}

/// What the run has written and measured so far, and the totals the drifts are taken from.
fn ledger<V: Vector>(r: &mut Reader) -> Result<Ledger<V>, String> {
    let next = r.u64()? as usize;
    let snapshots = r.list(|r| r.str().map(PathBuf::from))?;
    let log = r.list(|r| r.str())?;
    let measurements = r.list(|r| {
        Ok(Record {
            t: r.f64()?,
            values: r.list(|r| Ok((r.str()?, r.f64()?)))?,
            rings: r.list(|r| {
                Ok(Ring {
                    r_in: r.f64()?,
                    r_out: r.f64()?,
                    mean: r.f64()?,
                    spread: r.f64()?,
                    rms: r.f64()?,
                })
            })?,
        })
    })?;
    let first = r.totals()?;
    Ok(Ledger {
        next,
        snapshots,
        log,
        measurements,
        first,
        momentum_scale: r.f64()?,
        wall_before: r.f64()?,
    })
}

/// One point mass.
fn body<V: Vector>(r: &mut Reader) -> Result<BodyState<V>, String> {
    let body = PointMass {
        id: r.u64()?,
        softening: r.f64()?,
        live: r.u64()? != 0,
        accretion_radius: r.opt(|r| r.f64())?,
        spin: glam::DVec3::new(r.f64()?, r.f64()?, r.f64()?),
    };
    Ok(BodyState {
        body,
        x: r.vector()?,
        v: r.vector()?,
        m: r.f64()?,
        opening: opening(r)?,
    })
}

/// One gas particle.
fn gas<V: Vector>(r: &mut Reader) -> Result<GasState<V>, String> {
    Ok(GasState {
        init: ParticleInit {
            id: r.u64()?,
            x: r.vector()?,
            v: r.vector()?,
            m: r.f64()?,
            u: r.f64()?,
            h: r.f64()?,
        },
        alpha: r.f64()?,
        div_v: r.f64()?,
        opening: opening(r)?,
        step: BlockStep {
            start: r.u64()?,
            end: r.u64()?,
            bin: r.u64()? as u32,
        },
    })
}

fn opening<V: Vector>(r: &mut Reader) -> Result<OpeningRates<V>, String> {
    Ok(OpeningRates {
        a: r.vector()?,
        du: r.f64()?,
    })
}

/// The dimension of a checkpoint (its header checked: format, version, checksum).
pub fn dimension(bytes: &[u8]) -> Result<usize, String> {
    open(bytes).map(|(_, d)| d)
}

/// Check the header and the checksum; the position after the dimension, and the dimension.
fn open(bytes: &[u8]) -> Result<(usize, usize), String> {
    if !bytes.starts_with(MAGIC) {
        return Err("not a nebula checkpoint (no NEBULA-CHECKPOINT header)".into());
    }
    if bytes.len() < MAGIC.len() + 12 {
        return Err("damaged: cut short".into());
    }
    let mut r = Reader {
        bytes,
        pos: MAGIC.len(),
    };
    let format = r.u32()?;
    if format != FORMAT {
        return Err(format!(
            "checkpoint format {format}, this nebula reads format {FORMAT}"
        ));
    }
    let version = r.str()?;
    if version != env!("CARGO_PKG_VERSION") {
        return Err(format!(
            "written by nebula {version}, this is nebula {}: a checkpoint resumes only with \
             the version that wrote it",
            env!("CARGO_PKG_VERSION")
        ));
    }
    let body = bytes.len() - 8;
    let stored = u64::from_le_bytes(bytes[body..].try_into().expect("8 bytes"));
    if fnv1a(&bytes[..body]) != stored {
        return Err("damaged: the checksum does not match (changed or cut short)".into());
    }
    let mut r = Reader {
        bytes: &bytes[..body],
        pos: r.pos,
    };
    let dim = r.u64()?;
    if !(1..=3).contains(&dim) {
        return Err(format!("damaged: dimension {dim}"));
    }
    Ok((r.pos, dim as usize))
}

impl Writer {
    fn totals<V: Vector>(&mut self, t: &Totals<V>) {
        for x in [
            t.t,
            t.dt,
            t.mass,
            t.e_kin,
            t.e_int,
            t.e_pot,
            t.e_acc,
            t.e_rad,
            t.momentum_scale,
            t.lz,
            t.lz_scale,
            t.rho_min,
            t.rho_max,
        ] {
            self.f64(x);
        }
        self.u64(t.step);
        self.vector(t.momentum);
    }
}

impl Reader<'_> {
    fn totals<V: Vector>(&mut self) -> Result<Totals<V>, String> {
        let mut t = Totals {
            t: self.f64()?,
            dt: self.f64()?,
            step: 0,
            mass: self.f64()?,
            e_kin: self.f64()?,
            e_int: self.f64()?,
            e_pot: self.f64()?,
            e_acc: self.f64()?,
            e_rad: self.f64()?,
            momentum: V::ZERO,
            momentum_scale: self.f64()?,
            lz: self.f64()?,
            lz_scale: self.f64()?,
            rho_min: self.f64()?,
            rho_max: self.f64()?,
        };
        t.step = self.u64()?;
        t.momentum = self.vector()?;
        Ok(t)
    }
}
