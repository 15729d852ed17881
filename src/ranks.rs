//! The processes that share a run (MPI ranks) and what they do together.
//!
//! A run is one process ([`Alone`]) unless it was started under `mpirun` by a build with the
//! `mpi` feature ([`crate::mpi`]). Every collective operation is built on three primitives of
//! [`Collective`]: an all-gather and an all-to-all of bytes, and an integer all-reduce that
//! carries the exact sums ([`crate::sum`]). The other reductions gather every rank's value
//! and fold them in rank order, so every rank gets the same bits.
//!
//! Particle columns travel as their values' bytes ([`Bytes`]): a registered column is plain
//! data (`Copy`, no pointers), and its padding, if any, is carried as uninitialised bytes
//! that nothing reads.

use crate::sum::{ExactSum, WORDS};
use bevy_ecs::prelude::Resource;
use std::mem::MaybeUninit;
use std::sync::{Arc, OnceLock};

/// A buffer of values' bytes, padding included.
pub type Bytes = Vec<MaybeUninit<u8>>;

/// The operations the ranks of a run take together. Every rank must call each one, in the
/// same order.
pub trait Collective: Send + Sync {
    /// This process's rank, `0..size`.
    fn rank(&self) -> usize;
    /// How many processes share the run.
    fn size(&self) -> usize;
    /// Every rank's `mine`, by rank.
    fn all_gather(&self, mine: &[MaybeUninit<u8>]) -> Vec<Bytes>;
    /// Send `to[r]` to rank `r`; what every rank sent this one, by rank.
    fn all_to_all(&self, to: Vec<Bytes>) -> Vec<Bytes>;
    /// End every rank's process at once with `code` (a failure nothing can recover from).
    fn abort(&self, code: i32) -> !;
    /// Every rank's `values` added element by element, into `values` on every rank: integer
    /// sums, which come out the same in any order of the ranks.
    fn all_sum(&self, values: &mut [i64]) {
        let mut bytes = Bytes::new();
        push_values(&mut bytes, values);
        let all = self.all_gather(&bytes);
        values.fill(0);
        for theirs in all {
            for (v, x) in values.iter_mut().zip(read_values::<i64>(&theirs)) {
                *v += x;
            }
        }
    }
    /// Seconds this rank has spent in the collective operations: moving the bytes and waiting
    /// for the other ranks to reach them.
    fn seconds(&self) -> f64 {
        0.0
    }
}

/// One process alone.
pub struct Alone;

impl Collective for Alone {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn all_gather(&self, mine: &[MaybeUninit<u8>]) -> Vec<Bytes> {
        vec![mine.to_vec()]
    }
    fn all_to_all(&self, to: Vec<Bytes>) -> Vec<Bytes> {
        to
    }
    fn abort(&self, code: i32) -> ! {
        std::process::exit(code)
    }
}

static PROCESSES: OnceLock<Arc<dyn Collective>> = OnceLock::new();

/// Make `ranks` the processes of every run this process makes (once, before the first run).
pub fn set_processes(ranks: Arc<dyn Collective>) {
    // A second call would mix two communicators in one process: the first one stays.
    let _ = PROCESSES.set(ranks);
}

/// The ranks of a run: the process's communicator, or this process alone.
#[derive(Resource, Clone)]
pub struct Ranks(pub Arc<dyn Collective>);

impl Default for Ranks {
    fn default() -> Self {
        Ranks(PROCESSES.get().cloned().unwrap_or_else(|| Arc::new(Alone)))
    }
}

impl Ranks {
    pub fn rank(&self) -> usize {
        self.0.rank()
    }

    pub fn size(&self) -> usize {
        self.0.size()
    }

    /// More than one process shares the run.
    pub fn shared(&self) -> bool {
        self.size() > 1
    }

    /// The rank that writes the outputs and prints.
    pub fn is_root(&self) -> bool {
        self.rank() == 0
    }

    /// Every rank's values, by rank.
    pub fn gather<T: Copy>(&self, mine: &[T]) -> Vec<Vec<T>> {
        let mut bytes = Bytes::new();
        push_values(&mut bytes, mine);
        self.0
            .all_gather(&bytes)
            .iter()
            .map(|b| read_values(b))
            .collect()
    }

    /// Every rank's value, by rank.
    pub fn gather_one<T: Copy>(&self, mine: T) -> Vec<T> {
        self.gather(&[mine]).into_iter().map(|v| v[0]).collect()
    }

    /// Every rank's values, concatenated in rank order.
    pub fn gather_all<T: Copy>(&self, mine: &[T]) -> Vec<T> {
        if !self.shared() {
            return mine.to_vec();
        }
        self.gather(mine).concat()
    }

    /// Every rank's values, concatenated in rank order, on the first rank; nothing on the
    /// others (what only the first rank writes need not fill every rank's memory).
    pub fn gather_root<T: Copy>(&self, mine: &[T]) -> Vec<T> {
        if !self.shared() {
            return mine.to_vec();
        }
        let mut to = vec![Bytes::new(); self.size()];
        push_values(&mut to[0], mine);
        let got = self.0.all_to_all(to);
        if self.is_root() {
            got.iter().flat_map(|b| read_values::<T>(b)).collect()
        } else {
            Vec::new()
        }
    }

    /// Whether any rank says so.
    pub fn any(&self, mine: bool) -> bool {
        if self.shared() {
            self.gather_one(mine as u8).contains(&1)
        } else {
            mine
        }
    }

    /// The first rank's text among those that have one, with that rank, on every rank.
    pub fn first_text(&self, mine: Option<&str>) -> Option<(usize, String)> {
        if !self.shared() {
            return mine.map(|t| (0, t.to_string()));
        }
        let mut bytes = Bytes::new();
        if let Some(t) = mine {
            push_values(&mut bytes, &[1u8]);
            push_values(&mut bytes, t.as_bytes());
        }
        let all = self.0.all_gather(&bytes);
        let (rank, b) = all.iter().enumerate().find(|(_, b)| !b.is_empty())?;
        let text = read_values::<u8>(&b[1..]);
        Some((rank, String::from_utf8_lossy(&text).into_owned()))
    }

    /// The rows this rank holds of `total` numbered from 0, in a split into equal parts (all
    /// of them alone, whatever `total`).
    pub fn share_of(&self, total: u64) -> std::ops::Range<u64> {
        if !self.shared() {
            return 0..u64::MAX;
        }
        let (r, n) = (self.rank() as u128, self.size() as u128);
        let part = |k: u128| (k * total as u128 / n) as u64;
        part(r)..part(r + 1)
    }

    /// The sum over the ranks.
    pub fn sum(&self, mine: u64) -> u64 {
        if self.shared() {
            self.gather_one(mine).iter().sum()
        } else {
            mine
        }
    }

    /// Every rank's sums joined, on every rank: the same bits whatever the ranks hold.
    pub fn exact_sums(&self, sums: &mut [ExactSum]) {
        if !self.shared() {
            return;
        }
        let mut words: Vec<i64> = sums.iter().flat_map(|s| s.words()).collect();
        self.0.all_sum(&mut words);
        for (s, w) in sums.iter_mut().zip(words.chunks_exact(WORDS)) {
            *s = ExactSum::from_words(w.try_into().expect("a sum's words"));
        }
    }

    /// The smallest and the largest of every rank's `(smallest, largest)`.
    pub fn min_max(&self, (lo, hi): (f64, f64)) -> (f64, f64) {
        if !self.shared() {
            return (lo, hi);
        }
        self.gather_one((lo, hi))
            .into_iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |a, b| {
                (a.0.min(b.0), a.1.max(b.1))
            })
    }

    /// The smallest over the ranks.
    pub fn min(&self, mine: u64) -> u64 {
        if self.shared() {
            self.gather_one(mine).into_iter().min().unwrap_or(mine)
        } else {
            mine
        }
    }

    /// The smallest `(value, tag)` of any rank; ties go to the lower rank, the first in the
    /// global order, as one process keeps the first of its rows.
    pub fn min_tagged(&self, mine: (f64, u64)) -> (f64, u64) {
        if !self.shared() {
            return mine;
        }
        self.gather_one(mine)
            .into_iter()
            .fold(
                (f64::INFINITY, u64::MAX),
                |a, b| if b.0 < a.0 { b } else { a },
            )
    }
}

/// Append the bytes of `values`.
pub fn push_values<T: Copy>(out: &mut Bytes, values: &[T]) {
    // SAFETY: any memory may be viewed as `MaybeUninit<u8>`; the length is the slice's size.
    let bytes = unsafe {
        std::slice::from_raw_parts(
            values.as_ptr().cast::<MaybeUninit<u8>>(),
            std::mem::size_of_val(values),
        )
    };
    out.extend_from_slice(bytes);
}

/// The values whose bytes [`push_values`] wrote.
pub fn read_values<T: Copy>(bytes: &[MaybeUninit<u8>]) -> Vec<T> {
    let size = std::mem::size_of::<T>();
    assert_eq!(bytes.len() % size.max(1), 0, "a partial value");
    (0..bytes.len() / size.max(1))
        .map(|k| value_at(bytes, k))
        .collect()
}

/// The `k`-th value of a buffer [`push_values`] wrote.
pub fn value_at<T: Copy>(bytes: &[MaybeUninit<u8>], k: usize) -> T {
    let size = std::mem::size_of::<T>();
    assert!((k + 1) * size <= bytes.len(), "beyond the buffer");
    // SAFETY: the bytes are those of a valid `T` (written by `push_values` from one), padding
    // aside, which a `T` may hold anything in; the read is unaligned.
    unsafe { std::ptr::read_unaligned(bytes.as_ptr().add(k * size).cast::<T>()) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_rank_gathers_every_ranks_values_in_rank_order_and_the_others_none() {
        let got = crate::testing::on_ranks(3, |r, ranks| {
            let mine: Vec<u64> = (0..=r as u64).map(|k| 10 * r as u64 + k).collect();
            ranks.gather_root(&mine)
        });
        assert_eq!(got[0], vec![0, 10, 11, 20, 21, 22]);
        assert!(got[1].is_empty() && got[2].is_empty());
    }

    #[test]
    fn every_rank_learns_the_first_text_and_its_rank_even_an_empty_one() {
        let got = crate::testing::on_ranks(4, |r, ranks| {
            let mine = match r {
                2 => Some(""),
                3 => Some("disk full"),
                _ => None,
            };
            (ranks.first_text(mine), ranks.first_text(None))
        });
        for (first, none) in got {
            assert_eq!(first, Some((2, String::new())));
            assert_eq!(none, None);
        }
    }

    #[test]
    fn the_shares_cover_every_row_once_in_rank_order() {
        let shares = crate::testing::on_ranks(3, |_, ranks| ranks.share_of(10));
        assert_eq!(shares, [0..3, 3..6, 6..10]);
        assert_eq!(Ranks::default().share_of(10), 0..u64::MAX);
    }

    #[test]
    fn values_keep_their_bits_through_bytes() {
        #[derive(Copy, Clone, Debug, PartialEq)]
        struct Padded {
            a: u64,
            b: u32,
        }
        let v = [Padded { a: 1, b: 2 }, Padded { a: u64::MAX, b: 7 }];
        let mut bytes = Bytes::new();
        push_values(&mut bytes, &v);
        push_values(&mut bytes, &[f64::MIN_POSITIVE, -0.0]);
        let size = std::mem::size_of_val(&v);
        assert_eq!(read_values::<Padded>(&bytes[..size]), v);
        let f: Vec<f64> = read_values(&bytes[size..]);
        assert_eq!(f[0], f64::MIN_POSITIVE);
        assert!(f[1] == 0.0 && f[1].is_sign_negative());
    }

    #[test]
    fn alone_the_collectives_are_the_values_themselves() {
        let ranks = Ranks(Arc::new(Alone));
        assert_eq!(ranks.gather_all(&[1.5, 2.5]), vec![1.5, 2.5]);
        assert_eq!(ranks.sum(7), 7);
        assert!(ranks.any(true) && !ranks.any(false));
        assert_eq!(ranks.min_tagged((0.5, 3)), (0.5, 3));
        let mut to = vec![Bytes::new()];
        push_values(&mut to[0], &[9u32]);
        assert_eq!(read_values::<u32>(&ranks.0.all_to_all(to)[0]), vec![9]);
    }

    #[test]
    fn a_tie_goes_to_the_lower_rank_as_one_process_keeps_its_first_row() {
        let got = crate::testing::on_ranks(3, |r, ranks| {
            let mine = [(2.0, 30), (1.0, 20), (1.0, 10)][r];
            (ranks.min_tagged(mine), ranks.min(5 - r as u64))
        });
        assert_eq!(got, vec![((1.0, 20), 3); 3]);
    }
}
