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
//!
//! **On several ranks** no rank gathers the gas: each writes its own particles, in its table
//! order, to a part file `checkpoint.<n>.<rank>` (`NEBULA-CHECKPOINT-PART\n`, the same header,
//! the checkpoint's number `n`, the rank, the gas, the checksum), and then the first rank writes
//! `checkpoint` with every part's row count and checksum in place of the gas, and removes the
//! parts of earlier checkpoints. The parts in rank order are the global order one process
//! holds, so a run resumes at any rank count: each rank reads only the parts that overlap its
//! share. The parts of checkpoint `n` are written beside those of `n - 1`, which stays whole
//! until the new `checkpoint` replaces it; a part that is missing, or written by another
//! checkpoint, is refused by name.

use super::diagnostics::Totals;
use crate::blocks::{BlockClock, BlockStep};
use crate::components::{
    InternalEnergy, Mass, OpeningRates, ParticleId, ParticleInit, PointMass, Position,
    SmoothingLength, Velocity, VelocityDivergence, ViscosityAlpha,
};
use crate::dim::Vector;
use crate::halo::Halo;
use crate::io::binary::{Reader, Writer, fnv1a};
use crate::measure::{Record, Ring};
use crate::plugins::persist::{Kept, Section};
use crate::ranks::Ranks;
use crate::resources::{GuardEvent, GuardLog, SimTime};
use crate::systems::density::DensityClock;
use bevy_ecs::prelude::World;
use std::path::{Path, PathBuf};

const MAGIC: &[u8] = b"NEBULA-CHECKPOINT\n";
const PART_MAGIC: &[u8] = b"NEBULA-CHECKPOINT-PART\n";
const FORMAT: u32 = 6;
/// The checkpoint's name in a run's output folder.
pub const FILE: &str = "checkpoint";

/// The name of rank `rank`'s part of checkpoint number `n`.
pub fn part_name(n: u64, rank: usize) -> String {
    format!("{FILE}.{n}.{rank}")
}

/// The number of the checkpoint that `name` is a part of ([`part_name`]), if it is one.
pub fn part_of(name: &str) -> Option<u64> {
    let mut fields = name.split('.');
    match (
        fields.next(),
        fields.next().map(str::parse::<u64>),
        fields.next().map(str::parse::<u64>),
        fields.next(),
    ) {
        (Some(FILE), Some(Ok(n)), Some(Ok(_)), None) => Some(n),
        _ => None,
    }
}

/// Whether `name` is a part of a checkpoint other than number `n`.
pub fn stale_part(name: &str, n: u64) -> bool {
    part_of(name).is_some_and(|k| k != n)
}

/// One rank's part of a checkpoint taken on several ranks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Part {
    pub rows: u64,
    /// The checksum its file ends with.
    pub sum: u64,
}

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
    /// Checkpoints written, this one included (their number names the parts).
    pub checkpoints: u64,
}

/// A checkpoint, read or to be written.
#[derive(Clone, Debug)]
pub struct Checkpoint<V: Vector> {
    /// The resolved scenario, as RON.
    pub scenario: String,
    /// This rank's share of the `total` particles, in the global order (all of them alone).
    pub gas: Vec<GasState<V>>,
    pub total: u64,
    /// Taken on several ranks: each rank's part, in rank order (the gas is in their files).
    pub parts: Vec<Part>,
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
    /// The state of `world` and the driver's `ledger`, with this rank's own particles (a
    /// collective operation, for their total).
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
        let halo = world.get_resource::<Halo>();
        let gas: Vec<GasState<V>> = q
            .iter(world)
            .enumerate()
            .filter(|(i, _)| halo.is_none_or(|h| h.owns(*i)))
            .map(|(_, row)| row)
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
        let total = world.resource::<Ranks>().sum(gas.len() as u64);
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
            total,
            parts: Vec::new(),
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
        w.u64(l.checkpoints);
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
        write_gas(&mut w, &self.gas);
        w.list(&self.sections, |w, s| {
            w.str(&s.name);
            w.u32(s.version);
            w.bytes(&s.bytes);
        });
        w.list(&self.parts, |w, p| {
            w.u64(p.rows);
            w.u64(p.sum);
        });
        let sum = fnv1a(&w.0);
        w.u64(sum);
        w.0
    }

    /// The part file of rank `rank`, which holds this checkpoint's gas (its own particles), and
    /// the entry the top file lists for it.
    pub fn part_bytes(&self, rank: usize) -> (Vec<u8>, Part) {
        let mut w = Writer(PART_MAGIC.to_vec());
        w.u32(FORMAT);
        w.str(env!("CARGO_PKG_VERSION"));
        w.u64(V::D as u64);
        w.u64(self.ledger.checkpoints);
        w.u64(rank as u64);
        write_gas(&mut w, &self.gas);
        let sum = fnv1a(&w.0);
        w.u64(sum);
        let rows = self.gas.len() as u64;
        (w.0, Part { rows, sum })
    }

    /// This rank's share of the checkpoint `bytes` read from `file`: the top file of one taken
    /// on several ranks and the parts beside it that overlap the share, or one file holding
    /// everything.
    pub fn load(file: &Path, bytes: &[u8], ranks: &Ranks) -> Result<Self, String> {
        let mut c = Self::from_bytes(bytes)?;
        let keep = ranks.share_of(c.total);
        let keep = keep.start..keep.end.min(c.total);
        if c.parts.is_empty() {
            c.gas = c.gas[keep.start as usize..keep.end as usize].to_vec();
            return Ok(c);
        }
        let n = c.ledger.checkpoints;
        let mut gas = Vec::with_capacity((keep.end - keep.start) as usize);
        let mut start = 0;
        for (k, part) in c.parts.iter().enumerate() {
            let end = start + part.rows;
            if start.max(keep.start) < end.min(keep.end) {
                let path = file.with_file_name(part_name(n, k));
                let rows = read_part::<V>(&path, n, k, part)
                    .map_err(|e| format!("{}: {e}", path.display()))?;
                let lo = (keep.start.max(start) - start) as usize;
                let hi = (keep.end.min(end) - start) as usize;
                gas.extend_from_slice(&rows[lo..hi]);
            }
            start = end;
        }
        c.gas = gas;
        Ok(c)
    }

    /// Read a checkpoint's file, or say why it cannot be used. One taken on several ranks
    /// holds no gas: [`Self::load`] reads its parts.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let (pos, dim) = open(bytes, MAGIC)?;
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
        let parts = r.list(|r| {
            Ok(Part {
                rows: r.u64()?,
                sum: r.u64()?,
            })
        })?;
        if r.pos != r.bytes.len() {
            return Err("damaged: bytes left after the last section".into());
        }
        let total = if parts.is_empty() {
            gas.len() as u64
        } else {
            parts.iter().map(|p| p.rows).sum()
        };
        Ok(Checkpoint {
            scenario,
            gas,
            total,
            parts,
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

/// The gas of a checkpoint or of its part.
fn write_gas<V: Vector>(w: &mut Writer, gas: &[GasState<V>]) {
    w.list(gas, |w, g| {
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
}

/// The gas in the part file `path` of rank `rank`, which checkpoint `n` lists as `part`.
fn read_part<V: Vector>(
    path: &Path,
    n: u64,
    rank: usize,
    part: &Part,
) -> Result<Vec<GasState<V>>, String> {
    let bytes =
        std::fs::read(path).map_err(|e| format!("cannot read the checkpoint's part: {e}"))?;
    let (pos, dim) = open(&bytes, PART_MAGIC)?;
    let sum = stored_sum(&bytes);
    let r = &mut Reader {
        bytes: &bytes[..bytes.len() - 8],
        pos,
    };
    let (number, index) = (r.u64()?, r.u64()?);
    if dim != V::D || number != n || index != rank as u64 || sum != part.sum {
        return Err(format!(
            "not the part of rank {rank} of this checkpoint (number {n}): it is rank \
             {index}'s of checkpoint {number}"
        ));
    }
    let gas = r.list(gas)?;
    if r.pos != r.bytes.len() || gas.len() as u64 != part.rows {
        return Err("damaged: not the rows the checkpoint lists".into());
    }
    Ok(gas)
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
        checkpoints: r.u64()?,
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
    open(bytes, MAGIC).map(|(_, d)| d)
}

/// Check the header (`magic`, format, version) and the checksum; the position after the
/// dimension, and the dimension.
fn open(bytes: &[u8], magic: &[u8]) -> Result<(usize, usize), String> {
    if !bytes.starts_with(magic) {
        let name = String::from_utf8_lossy(&magic[..magic.len() - 1]);
        return Err(format!("not a nebula checkpoint (no {name} header)"));
    }
    if bytes.len() < magic.len() + 12 {
        return Err("damaged: cut short".into());
    }
    let mut r = Reader {
        bytes,
        pos: magic.len(),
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
    if fnv1a(&bytes[..body]) != stored_sum(bytes) {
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

/// The checksum a file ends with (its length checked by [`open`]).
fn stored_sum(bytes: &[u8]) -> u64 {
    u64::from_le_bytes(bytes[bytes.len() - 8..].try_into().expect("8 bytes"))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::testing::on_ranks;

    fn particle(id: u64) -> GasState<DVec1> {
        let x = DVec1(id as f64 * 0.01);
        GasState {
            init: ParticleInit {
                id,
                x,
                v: -x,
                m: 0.5,
                u: 1.0 + x.0,
                h: 0.02,
            },
            alpha: 0.1,
            div_v: -x.0,
            opening: OpeningRates::default(),
            step: BlockStep {
                start: id,
                end: id + 8,
                bin: (id % 3) as u32,
            },
        }
    }

    fn checkpoint(gas: Vec<GasState<DVec1>>, number: u64) -> Checkpoint<DVec1> {
        let first = Totals {
            t: 0.0,
            dt: 0.0,
            step: 0,
            mass: 1.0,
            e_kin: 0.0,
            e_int: 1.0,
            e_pot: 0.0,
            e_acc: 0.0,
            e_rad: 0.0,
            momentum: DVec1::ZERO,
            momentum_scale: 1.0,
            lz: 0.0,
            lz_scale: 0.0,
            rho_min: 1.0,
            rho_max: 1.0,
        };
        Checkpoint {
            scenario: "()".into(),
            total: gas.len() as u64,
            gas,
            parts: Vec::new(),
            bodies: Vec::new(),
            time: SimTime::default(),
            density_clock: 0.0,
            block_clock: BlockClock {
                on: true,
                cycle_start: 0.0,
                cycle_end: 0.5,
                tick: 3,
                next: 4,
                synchronised: false,
            },
            guards: GuardLog::default(),
            ledger: Ledger {
                next: 1,
                snapshots: Vec::new(),
                log: vec!["t".into()],
                measurements: Vec::new(),
                first,
                momentum_scale: 1.0,
                wall_before: 0.0,
                checkpoints: number,
            },
            sections: Vec::new(),
        }
    }

    /// Checkpoint `number` of `gas` as three ranks write it into `dir`: its top file's path.
    fn written_by_three(dir: &Path, gas: &[GasState<DVec1>], number: u64) -> PathBuf {
        std::fs::create_dir_all(dir).unwrap();
        let cuts = [0, 7, 7, gas.len()];
        let mut parts = Vec::new();
        for rank in 0..3 {
            let mine = checkpoint(gas[cuts[rank]..cuts[rank + 1]].to_vec(), number);
            let (bytes, part) = mine.part_bytes(rank);
            std::fs::write(dir.join(part_name(number, rank)), &bytes).unwrap();
            parts.push(part);
        }
        let mut top = checkpoint(Vec::new(), number);
        top.parts = parts;
        let file = dir.join(FILE);
        std::fs::write(&file, top.to_bytes()).unwrap();
        file
    }

    fn load(file: &Path, ranks: &Ranks) -> Result<Checkpoint<DVec1>, String> {
        Checkpoint::load(file, &std::fs::read(file).unwrap(), ranks)
    }

    fn ids(gas: &[GasState<DVec1>]) -> Vec<u64> {
        gas.iter().map(|g| g.init.id).collect()
    }

    #[test]
    fn the_parts_of_three_ranks_resume_alone_and_on_two_and_four_ranks_in_the_global_order() {
        let dir = std::env::temp_dir().join(format!("nebula-parts-{}", std::process::id()));
        let gas: Vec<_> = (0..20).map(particle).collect();
        let file = written_by_three(&dir, &gas, 4);
        let alone = load(&file, &Ranks::default()).unwrap();
        assert_eq!(alone.total, 20);
        assert_eq!(ids(&alone.gas), ids(&gas));
        let state = |g: &GasState<DVec1>| (g.init.u, g.div_v, g.step.end, g.step.bin);
        let states: Vec<_> = alone.gas.iter().map(state).collect();
        assert_eq!(states, gas.iter().map(state).collect::<Vec<_>>());
        for size in [2, 4] {
            let shares = on_ranks(size, |_, ranks| {
                let c = load(&file, &ranks).unwrap();
                assert_eq!(c.total, 20);
                ids(&c.gas)
            });
            assert_eq!(shares.concat(), ids(&gas), "on {size} ranks");
            assert!(shares.iter().all(|s| s.len() == 20 / size));
        }
        // One file holding every particle shares the same way.
        std::fs::write(&file, checkpoint(gas.clone(), 4).to_bytes()).unwrap();
        let shares = on_ranks(2, |_, ranks| ids(&load(&file, &ranks).unwrap().gas));
        assert_eq!(shares, [ids(&gas[..10]), ids(&gas[10..])]);
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn a_missing_part_or_one_of_another_checkpoint_is_refused_by_name() {
        let dir = std::env::temp_dir().join(format!("nebula-stale-{}", std::process::id()));
        let gas: Vec<_> = (0..20).map(particle).collect();
        written_by_three(&dir, &gas, 2);
        let file = written_by_three(&dir, &gas, 3);
        std::fs::rename(dir.join(part_name(2, 2)), dir.join(part_name(3, 2))).unwrap();
        let e = load(&file, &Ranks::default()).unwrap_err();
        assert!(e.contains("checkpoint.3.2: not the part of rank 2"), "{e}");
        assert!(e.contains("checkpoint 2"), "{e}");
        // The first rank's share lies in the first part alone, which is whole.
        let first = on_ranks(3, |r, ranks| (r, load(&file, &ranks).map(|c| c.gas.len())));
        assert!(matches!(first[0], (0, Ok(6))), "{first:?}");
        std::fs::remove_file(dir.join(part_name(3, 0))).unwrap();
        let e = load(&file, &Ranks::default()).unwrap_err();
        assert!(e.contains("checkpoint.3.0: cannot read"), "{e}");
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn only_the_parts_of_other_checkpoints_are_stale() {
        assert!(stale_part("checkpoint.3.1", 4));
        assert!(!stale_part("checkpoint.4.1", 4));
        for name in [
            "checkpoint",
            "checkpoint.x.1",
            "checkpoint.3",
            "checkpoint.3.1.tmp",
        ] {
            assert!(!stale_part(name, 4), "{name}");
        }
        assert!(!stale_part(".checkpoint.3.1.tmp", 4));
    }
}
