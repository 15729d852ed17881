//! The ranks of a run under `mpirun` (the `mpi` feature, on OpenMPI through rsmpi).
//!
//! The driver makes every MPI call, from one thread at a time (the thread of rayon's pool the
//! run loop is on), so MPI is initialised at `MPI_THREAD_SERIALIZED`.

use crate::ranks::{Bytes, Collective};
use mpi::collective::SystemOperation;
use mpi::datatype::{DatatypeRef, Partition, PartitionMut, SystemDatatype};
use mpi::topology::{Communicator, SimpleCommunicator};
use mpi::traits::{CommunicatorCollectives, Equivalence};
use mpi::{Count, Threading};
use std::mem::MaybeUninit;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// One byte of a value, padding included: sent as `MPI_UINT8_T`, which MPI only copies.
#[derive(Copy, Clone)]
#[repr(transparent)]
struct Byte(MaybeUninit<u8>);

// SAFETY: `Byte` has the layout of `u8`, and MPI moves its bytes without reading them.
unsafe impl Equivalence for Byte {
    type Out = SystemDatatype;
    fn equivalent_datatype() -> Self::Out {
        let u8_type: DatatypeRef<'static> = u8::equivalent_datatype();
        u8_type
    }
}

/// A buffer of at least one byte: an empty `Vec`'s pointer is 1, which OpenMPI takes for
/// `MPI_IN_PLACE`.
fn at_least_one(b: &mut Bytes) -> usize {
    let len = b.len();
    if len == 0 {
        b.push(MaybeUninit::new(0));
    }
    len
}

fn as_bytes(b: &[MaybeUninit<u8>]) -> &[Byte] {
    // SAFETY: `Byte` is a transparent `MaybeUninit<u8>`.
    unsafe { std::slice::from_raw_parts(b.as_ptr().cast(), b.len()) }
}

fn as_bytes_mut(b: &mut [MaybeUninit<u8>]) -> &mut [Byte] {
    // SAFETY: as in `as_bytes`.
    unsafe { std::slice::from_raw_parts_mut(b.as_mut_ptr().cast(), b.len()) }
}

/// The world communicator of an MPI run.
pub struct Mpi {
    world: SimpleCommunicator,
    /// Nanoseconds spent in collective operations.
    spent: AtomicU64,
}

impl Mpi {
    fn timed<T>(&self, f: impl FnOnce() -> T) -> T {
        let start = Instant::now();
        let out = f();
        let ns = start.elapsed().as_nanos() as u64;
        self.spent.fetch_add(ns, Ordering::Relaxed);
        out
    }
}

// SAFETY: MPI runs at `MPI_THREAD_SERIALIZED`; the driver calls it from one thread at a time.
unsafe impl Send for Mpi {}
// SAFETY: as above; no two threads call MPI at once.
unsafe impl Sync for Mpi {}

/// Whether `mpirun` (OpenMPI's, or a PMI launcher's) started this process.
fn launched() -> bool {
    ["OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"]
        .iter()
        .any(|v| std::env::var_os(v).is_some())
}

/// When `mpirun` started this process: MPI initialised, its world made the ranks of every
/// run ([`crate::ranks::set_processes`]), and a panic on any rank made to end all of them.
/// The universe finalises MPI when dropped. Alone, nothing (the run is one process).
pub fn start() -> Result<Option<mpi::environment::Universe>, String> {
    if !launched() {
        return Ok(None);
    }
    let (universe, level) = mpi::initialize_with_threading(Threading::Serialized)
        .ok_or("MPI was initialised already")?;
    if level < Threading::Serialized {
        return Err(format!(
            "MPI offers threads at level {level:?}, below MPI_THREAD_SERIALIZED"
        ));
    }
    let ranks = std::sync::Arc::new(Mpi {
        world: universe.world(),
        spent: AtomicU64::new(0),
    });
    crate::ranks::set_processes(ranks.clone());
    let rank = ranks.rank();
    let shown = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        eprintln!("rank {rank} failed:");
        shown(info);
        ranks.abort(PANIC_CODE);
    }));
    Ok(Some(universe))
}

/// The exit status every rank ends with when one panics.
pub const PANIC_CODE: i32 = 101;

fn offsets(counts: &[Count]) -> Vec<Count> {
    counts
        .iter()
        .scan(0, |at, &c| {
            let here = *at;
            *at += c;
            Some(here)
        })
        .collect()
}

fn split(buf: Bytes, counts: &[Count]) -> Vec<Bytes> {
    let mut out = Vec::with_capacity(counts.len());
    let mut at = 0;
    for &c in counts {
        out.push(buf[at..at + c as usize].to_vec());
        at += c as usize;
    }
    out
}

fn count(n: usize) -> Count {
    Count::try_from(n).expect("a message below 2 GiB")
}

impl Collective for Mpi {
    fn rank(&self) -> usize {
        self.world.rank() as usize
    }

    fn size(&self) -> usize {
        self.world.size() as usize
    }

    fn all_gather(&self, mine: &[MaybeUninit<u8>]) -> Vec<Bytes> {
        self.timed(|| self.gather_bytes(mine))
    }

    fn all_to_all(&self, to: Vec<Bytes>) -> Vec<Bytes> {
        self.timed(|| self.exchange_bytes(to))
    }

    fn all_sum(&self, values: &mut [i64]) {
        let mine = values.to_vec();
        self.timed(|| {
            self.world
                .all_reduce_into(&mine[..], values, SystemOperation::sum())
        });
    }

    fn abort(&self, code: i32) -> ! {
        self.world.abort(code)
    }

    fn seconds(&self) -> f64 {
        self.spent.load(Ordering::Relaxed) as f64 * 1e-9
    }
}

impl Mpi {
    fn gather_bytes(&self, mine: &[MaybeUninit<u8>]) -> Vec<Bytes> {
        let n = self.size();
        let mut counts = vec![0 as Count; n];
        self.world
            .all_gather_into(&count(mine.len()), &mut counts[..]);
        let displs = offsets(&counts);
        let total: usize = counts.iter().map(|&c| c as usize).sum();
        let mut buf: Bytes = vec![MaybeUninit::uninit(); total];
        let mut send = mine.to_vec();
        let sent = at_least_one(&mut send);
        let got = at_least_one(&mut buf);
        {
            let into = &mut as_bytes_mut(&mut buf)[..got];
            let mut part = PartitionMut::new(into, &counts[..], &displs[..]);
            self.world
                .all_gather_varcount_into(&as_bytes(&send)[..sent], &mut part);
        }
        buf.truncate(got);
        split(buf, &counts)
    }

    fn exchange_bytes(&self, to: Vec<Bytes>) -> Vec<Bytes> {
        let send_counts: Vec<Count> = to.iter().map(|b| count(b.len())).collect();
        let mut recv_counts = vec![0 as Count; self.size()];
        self.world
            .all_to_all_into(&send_counts[..], &mut recv_counts[..]);
        let mut send: Bytes = to.concat();
        let total: usize = recv_counts.iter().map(|&c| c as usize).sum();
        let mut buf: Bytes = vec![MaybeUninit::uninit(); total];
        let sent = at_least_one(&mut send);
        let got = at_least_one(&mut buf);
        {
            let send_displs = offsets(&send_counts);
            let recv_displs = offsets(&recv_counts);
            let from = &as_bytes(&send)[..sent];
            let part = Partition::new(from, &send_counts[..], &send_displs[..]);
            let into = &mut as_bytes_mut(&mut buf)[..got];
            let mut into = PartitionMut::new(into, &recv_counts[..], &recv_displs[..]);
            self.world.all_to_all_varcount_into(&part, &mut into);
        }
        buf.truncate(got);
        split(buf, &recv_counts)
    }
}
