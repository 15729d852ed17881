//! What a run's particles take in memory, and whether the machines hold it: a scenario too
//! large is refused from its estimated particle count, before any particle is made.
//!
//! One process holds every particle at [`bytes_per_particle`]. On several ranks a rank holds
//! its share and its ghosts at that rate, the initial conditions of its share (a lattice
//! region's sites are made one at a time and the others' dropped) and of every particle read
//! from a file (each rank reads the file whole), its own particles' checkpoint rows while it
//! writes its part (more than its snapshot rows, which stream into the snapshot's file), and
//! rank 0, when the outputs read every particle at once ([`crate::run::gathers`]), every
//! particle's snapshot row; the ranks on one machine share its memory.

use crate::components::ParticleInit;
use crate::io::snapshot::Row;
use crate::run::checkpoint::GasState;
use glam::DVec3;

/// Memory a particle takes while a run in `d` dimensions steps: its columns, the tree, the
/// neighbour lists and the outputs' buffers. Measured as peak RSS over particle count: 1.10 KB
/// on the 2D vacuum problem (160 000 particles), 1.36 KB on the self-gravitating disk
/// (125 666), 2.8 KB on a self-gravitating 3D sphere (268 087, 73 neighbours); each with a
/// margin.
pub const fn bytes_per_particle(d: usize) -> u64 {
    if d >= 3 { 3072 } else { 1536 }
}

/// [`bytes_per_particle`] in KB, for messages.
pub fn kb_per_particle(d: usize) -> f64 {
    bytes_per_particle(d) as f64 / 1024.0
}

/// The memory available now (`MemAvailable` of `/proc/meminfo`), in bytes.
pub fn available() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kb = text
        .lines()
        .find_map(|l| l.strip_prefix("MemAvailable:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse::<u64>()
        .ok()?;
    Some(kb.saturating_mul(1024))
}

/// The largest particle count in `d` dimensions the memory available now holds at
/// [`bytes_per_particle`] (without `/proc/meminfo`, the index limit), never above the index
/// limit.
pub fn default_max_particles(d: usize) -> usize {
    let limit = crate::domain::MAX_PARTICLES;
    available().map_or(limit, |bytes| {
        usize::try_from(bytes / bytes_per_particle(d))
            .unwrap_or(limit)
            .min(limit)
    })
}

/// Ghosts per own particle of a rank that holds `own` of `total` particles in `d`
/// dimensions, importing them `reach` particle spacings deep: the shell of that thickness
/// around a cube of its particles, and no more than the other ranks hold. An upper estimate
/// where domains are slabs or meet an open side.
pub fn ghost_fraction(own: f64, total: f64, d: usize, reach: f64) -> f64 {
    if own <= 0.0 || own >= total {
        return 0.0;
    }
    let side = own.powf(1.0 / d as f64);
    let shell = (side + 2.0 * reach).powi(d as i32) - own;
    (shell / own).min((total - own) / own)
}

/// Bytes of the initial conditions of one particle.
const INIT_BYTES: f64 = std::mem::size_of::<ParticleInit<DVec3>>() as f64;

/// Bytes rank 0 holds per particle when it gathers a snapshot: the rows, and as they arrive.
const GATHERED_BYTES: f64 = 2.0 * std::mem::size_of::<Row<DVec3>>() as f64;

/// Bytes a rank holds per own particle while it writes its checkpoint part: the rows and their
/// encoding.
const PART_BYTES: f64 = 2.0 * std::mem::size_of::<GasState<DVec3>>() as f64;

/// The rows, own and ghosts, of each of `ranks` ranks sharing `total` particles in `d`
/// dimensions, imported as ghosts `reach` particle spacings deep.
pub fn rank_rows(total: f64, ranks: usize, d: usize, reach: f64) -> f64 {
    let own = total / ranks as f64;
    own * (1.0 + ghost_fraction(own, total, d, reach))
}

/// The bytes rank `rank` of `ranks` needs for `total` particles (as [`rank_rows`]), of which
/// `from_files` are read from files, when the outputs gather every particle on rank 0 or not.
pub fn rank_bytes(
    (total, from_files): (f64, f64),
    (rank, ranks): (usize, usize),
    d: usize,
    (reach, gathered): (f64, bool),
) -> f64 {
    let rows = rank_rows(total, ranks, d, reach);
    let root = if rank == 0 && gathered {
        total * GATHERED_BYTES
    } else {
        0.0
    };
    let own = total / ranks as f64;
    let made = (total - from_files) / ranks as f64 + from_files;
    rows * bytes_per_particle(d) as f64 + made * INIT_BYTES + own * PART_BYTES + root
}

/// One machine's ranks and what they need: the first and the count of its ranks, the bytes
/// they need together and the bytes it has.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Machine {
    pub first: usize,
    pub ranks: usize,
    pub need: f64,
    pub available: u64,
}

/// The machines that do not hold their ranks' needs, from every rank's `(machine, bytes
/// available, bytes needed)`, in rank order.
pub fn short(all: &[(u64, u64, f64)]) -> Vec<Machine> {
    let mut machines: Vec<(u64, Machine)> = Vec::new();
    for (r, &(host, available, need)) in all.iter().enumerate() {
        match machines.iter_mut().find(|(h, _)| *h == host) {
            Some((_, m)) => {
                m.ranks += 1;
                m.need += need;
                m.available = m.available.min(available);
            }
            None => machines.push((
                host,
                Machine {
                    first: r,
                    ranks: 1,
                    need,
                    available,
                },
            )),
        }
    }
    machines
        .into_iter()
        .map(|(_, m)| m)
        .filter(|m| m.need > m.available as f64)
        .collect()
}

/// This machine, as a number the ranks on it share: a hash of its host name.
pub fn machine() -> u64 {
    let name = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap_or_default();
    crate::io::binary::fnv1a(name.trim().as_bytes())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_rank_has_no_ghosts_and_a_rank_no_more_than_the_others_hold() {
        assert_eq!(ghost_fraction(1e6, 1e6, 3, 5.0), 0.0);
        assert_eq!(ghost_fraction(10.0, 40.0, 3, 5.0), 3.0);
    }

    #[test]
    fn the_ghost_estimate_bounds_the_measured_fractions_within_three_times() {
        // Reach 2 s_K (1 + margin) eta = 2 * 2 * 1.1 * 1.2 spacings (the cubic spline's
        // defaults); the fractions the runs reported: the vacuum fan at 200 x 200 and the
        // Sedov blast at 32^3 (benches/sedov_3d_32.ron), on 2 and 4 ranks.
        let reach = 5.28;
        for (own, total, d, measured) in [
            (20_000.0, 40_000.0, 2, 0.054),
            (10_000.0, 40_000.0, 2, 0.16),
            (16_384.0, 32_768.0, 3, 0.883),
            (8_192.0, 32_768.0, 3, 2.22),
        ] {
            let g = ghost_fraction(own, total, d, reach);
            assert!(
                g >= measured && g <= 3.0 * measured,
                "{own} of {total}: {g}"
            );
        }
    }

    #[test]
    fn the_first_rank_needs_the_gathered_rows_if_any_and_a_rank_its_share_of_the_initial_conditions()
     {
        let (n, d, reach) = (1e6, 3, 5.0);
        let root = rank_bytes((n, 0.0), (0, 4), d, (reach, true));
        let other = rank_bytes((n, 0.0), (1, 4), d, (reach, true));
        assert_eq!(root - other, n * GATHERED_BYTES);
        // Streamed snapshots leave rank 0 like the others.
        assert_eq!(rank_bytes((n, 0.0), (0, 4), d, (reach, false)), other);
        let own = n / 4.0 * (1.0 + ghost_fraction(n / 4.0, n, d, reach));
        assert_eq!(
            other,
            own * bytes_per_particle(d) as f64 + n / 4.0 * (INIT_BYTES + PART_BYTES)
        );
        // A file's particles are read whole by every rank.
        let read = rank_bytes((n, 0.2 * n), (1, 4), d, (reach, true));
        assert_eq!(read - other, (0.2 * n - 0.2 * n / 4.0) * INIT_BYTES);
    }

    #[test]
    fn ranks_on_one_machine_add_up_and_another_machine_counts_apart() {
        let all = [
            (7, 100, 40.0),
            (7, 100, 40.0),
            (9, 100, 90.0),
            (7, 90, 20.0),
        ];
        assert_eq!(
            short(&all),
            vec![Machine {
                first: 0,
                ranks: 3,
                need: 100.0,
                available: 90
            }]
        );
        assert!(short(&all[2..3]).is_empty());
    }
}
