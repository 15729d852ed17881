//! Density by summation with the adaptive smoothing length, iterated together:
//!
//! `rho_i = sum_j m_j W(|x_i - x_j|, h_i)` (self term included) and
//! `h_i = eta_K (m_i / rho_i)^(1/D)` (`eta_K` the kernel's, [`Hydro::kernel_eta`]),
//!
//! solved per particle by Newton-Raphson on `F(h) = rho(h) - m_i (eta / h)^D` to the relative
//! tolerance `h_tolerance`, starting from the previous `h`, with the pair terms of
//! [`crate::hydro::density`] (four neighbours at a time in vector lanes, added in list order:
//! [`crate::lanes`]). The density is the sum at the returned `h`, and with it the
//! grad-h factor `Omega_i = 1 + h_i / (D rho_i) sum_j m_j dW_ij/dh_i` (Springel & Hernquist 2002)
//! that the force loop needs. With a viscosity switch on, the same neighbour pass also gives
//! the velocity derivatives at the returned `h` (as SWIFT's density loop does; every Newton
//! pass sums them, so the pass that converges needs no second sweep),
//! `div v_i = -1/rho_i sum_j m_j v_ij . grad_i W(r_ij, h_i)` and
//! `curl v_i = -1/rho_i sum_j m_j v_ij x grad_i W(r_ij, h_i)` (zero in 1D), and for the
//! Cullen-Dehnen switch `d(div v_i)/dt = (div v_i - div v_i,last) / (t - t_last)` following the
//! particle (zero at the first evaluation). `h` may change by at most a factor 2 per
//! evaluation; a particle held at that bound, or not converged after `MAX_ITERATIONS`, is
//! counted in `GuardLog` (and stops the run under `hydro.h_strict`). With `hydro.rho_min` set, a
//! smaller density is raised to it and counted. A particle whose `h` outgrows its neighbour
//! list gathers afresh from the tree, and the lists are then rebuilt for everyone so that the
//! force loop sees every pair (with several ranks, by `exchange_halo` once the ghosts hold
//! the new `h`). With several ranks the ghosts reach [`HaloReach::factor`] times the search's
//! reach: when some particle's `h` grew by more (on any rank), the pass writes nothing but
//! `HaloReach::outgrown`, and the evaluation runs again with the ghosts at [`H_GROWTH`].
//!
//! With individual time steps ([`crate::blocks`]) the rows solved are those the neighbour
//! search listed, from the `h` their drift predicted: the active particles, and with
//! `limiter: 0` their inactive neighbours, so that the active particles' forces see those
//! neighbours' density, `h` and `Omega` at the current positions. The velocity derivatives are
//! always computed (the drift predicts `h` with `div v`).
//!
//! Reads: `ParticleId, Position, Velocity, Mass`, `SmoothingLength` and
//! `VelocityDivergence` (the last evaluation's, the starting guess), `NeighbourList` (its
//! pairs, and the rows it lists), `Tree`,
//! `Domain`, `Hydro` (with the viscosity's `switch`), `SimTime`, `DensityClock`, `BlockClock`,
//! `Halo` (whether there are ranks), `HaloReach` and `Ranks` (several ranks). Writes: `SmoothingLength, Density, GradH, VelocityDivergence, VelocityCurl, DivergenceRate`,
//! `DensityClock`, `GuardLog`, `NeighbourList` and `Tree` (`hmax`) when a list was outgrown,
//! `NeighbourList::outgrown` instead with several ranks, `HaloReach::outgrown`, `Health` on a non-finite or non-positive density (or a flagged `h` under `h_strict`).

use crate::blocks::BlockClock;
use crate::components::*;
use crate::dim::Vector;
use crate::domain::Domain;
use crate::halo::{Halo, HaloReach};
use crate::hydro::density::{H_GROWTH, density_pair, grad_h_factor, velocity_gradient_pair};
use crate::hydro::settings::Hydro;
use crate::hydro::settings::SwitchKind;
use crate::kernel::Kernel;
use crate::lanes::{LANES, with_avx};
use crate::pairs::{PairBlock, PairContext, par_map_with};
use crate::ranks::Ranks;
use crate::resources::{GuardEvent, GuardLog, NeighbourList, Reporting, Unphysical};
use crate::systems::neighbours;
use crate::table::{Gas, one_table, value_slice};
use crate::tree::{Reach, Tree};
use bevy_ecs::prelude::*;
use bevy_ecs::system::SystemParam;
use glam::DVec3;
use std::time::Instant;

pub const NAME: &str = "density";

const MAX_ITERATIONS: usize = 50;

/// Time of the last density evaluation, from which the `h` guess is advanced, and the time
/// between it and the one before (over which the viscosity switches integrate).
#[derive(Resource, Clone, Copy, Debug, Default)]
pub struct DensityClock {
    pub evaluated_at: f64,
    pub interval: f64,
}

/// The outcome of the `h`-`rho` iteration of one particle.
#[derive(Copy, Clone, Debug)]
struct Solved {
    h: f64,
    rho: f64,
    omega: f64,
    div_v: f64,
    curl_v: f64,
    outgrew_list: bool,
    flag: HFlag,
    /// `|ln(h_wanted / h)|`, `h_wanted` the last Newton step's target (0 when converged).
    miss: f64,
}

/// How the iteration of one particle ended.
#[derive(Copy, Clone, Debug, PartialEq)]
enum HFlag {
    Converged,
    /// Held at `0.5 h0` or `2 h0`.
    Limited,
    Unconverged,
}

type Row<'a, V> = (
    &'a ParticleId,
    &'a Position<V>,
    &'a Velocity<V>,
    &'a Mass,
    &'a mut SmoothingLength,
    &'a mut Density,
    &'a mut GradH,
    &'a mut VelocityDivergence,
    &'a mut VelocityCurl,
    &'a mut DivergenceRate,
);

/// What the iteration of one particle reads.
struct Inputs<'a, V: Vector> {
    ctx: PairContext<'a, V>,
    m: &'a [f64],
    h: &'a [f64],
    div_v: &'a [f64],
    tree: &'a Tree<V>,
    hydro: &'a Hydro,
    velocity_derivatives: bool,
    since: f64,
}

/// What the density pass reads besides the particles: the boundaries' images, the scheme
/// (`eta`, the tolerance, the switch) and which particles are active.
#[derive(SystemParam)]
pub struct Settings<'w, V: Vector> {
    domain: Res<'w, Domain<V>>,
    hydro: Res<'w, Hydro>,
    blocks: Res<'w, BlockClock>,
    /// Several ranks: the second search waits for the ghosts' new `h` (`exchange_halo`).
    halo: Option<Res<'w, Halo>>,
    /// Several ranks: how far the ghosts reach.
    reach: Option<ResMut<'w, HaloReach>>,
    ranks: Res<'w, Ranks>,
}

/// Several ranks, with the ghosts at the narrow reach: whether some rank's solve grew an `h`
/// (from `h` to `solved` at `rows`) past it (a collective operation), which marks
/// `HaloReach::outgrown` for the evaluation to run again.
fn outgrew_halo(
    reach: Option<&mut HaloReach>,
    ranks: &Ranks,
    (h, rows, solved): (&[f64], &[usize], &[Solved]),
) -> bool {
    let Some(reach) = reach.filter(|r| !r.again()) else {
        return false;
    };
    let factor = reach.factor;
    let grown = rows.iter().zip(solved).any(|(&i, s)| s.h > factor * h[i]);
    reach.outgrown = ranks.any(grown);
    reach.outgrown
}

pub fn density<V: Vector, K: Kernel>(
    mut gas: Query<Row<V>, Gas>,
    mut list: ResMut<NeighbourList>,
    mut tree: ResMut<Tree<V>>,
    mut settings: Settings<V>,
    mut clock: ResMut<DensityClock>,
    mut guards: ResMut<GuardLog>,
    mut report: Reporting,
) {
    let start = Instant::now();
    let (domain, hydro, blocks) = (&*settings.domain, &*settings.hydro, &*settings.blocks);
    let Some((id, x, v, m, h, rho, omega, div_v, curl_v, div_rate)) =
        one_table(gas.contiguous_iter_mut())
    else {
        return;
    };
    let (x, v, m) = (values(x), values(v), values(m));
    let (h, rho, omega) = (value_slice(h), value_slice(rho), value_slice(omega));
    let (div_v, curl_v, div_rate) = (
        value_slice(div_v),
        value_slice(curl_v),
        value_slice(div_rate),
    );
    let since = report.time.t - clock.evaluated_at;
    // The listed rows only: with individual time steps, a few of the table's.
    let rows: Vec<usize> = match list.listed_rows() {
        Some(listed) => listed.iter().map(|&i| i as usize).collect(),
        None => (0..x.len()).collect(),
    };
    let solved: Vec<Solved> = {
        let inputs = Inputs {
            ctx: PairContext::new(x, v, &list, domain),
            m,
            h,
            div_v,
            tree: &tree,
            hydro,
            velocity_derivatives: hydro.viscosity.switch.needs_velocity_derivatives() || blocks.on,
            since: if blocks.on { 0.0 } else { since },
        };
        par_map_with(rows.len(), Neighbours::default, |pairs, k| {
            with_avx(
                #[inline(always)]
                || solve::<V, K>(rows[k], &inputs, pairs),
            )
        })
    };
    let reach = settings.reach.as_deref_mut();
    if outgrew_halo(reach, &settings.ranks, (h, &rows, &solved)) {
        report.timings.record(NAME, start);
        return;
    }
    *clock = DensityClock {
        evaluated_at: report.time.t,
        interval: since,
    };
    report.timings.count(NAME, rows.len() as u64);
    let rate_wanted = matches!(hydro.viscosity.switch, SwitchKind::CullenDehnen { .. });
    for (&i, s) in rows.iter().zip(&solved) {
        h[i] = s.h;
        rho[i] = match hydro.rho_min {
            Some(floor) if s.rho < floor => {
                guards.rho_floored += 1;
                floor
            }
            _ => s.rho,
        };
        if s.flag != HFlag::Converged {
            flagged(s, id[i].0, hydro.h_strict, &mut guards, &mut report);
        }
        omega[i] = s.omega;
        if rate_wanted {
            div_rate[i] = if since > 0.0 {
                (s.div_v - div_v[i]) / since
            } else {
                0.0
            };
        }
        div_v[i] = s.div_v;
        curl_v[i] = s.curl_v;
        if !(s.rho.is_finite() && s.rho > 0.0 && s.h.is_finite()) {
            report.health.fail(Unphysical {
                system: NAME,
                particle: id[i].0,
                time: report.time.t,
                what: format!("density {} with h = {}", s.rho, s.h),
                limit: false,
            });
        }
    }
    if solved.iter().any(|s| s.outgrew_list) {
        if settings.halo.is_some() {
            list.outgrown = true;
        } else {
            let margin = hydro.neighbour_margin;
            neighbours::search_again::<V, K>((x, h), &mut tree, domain, margin, &mut list);
        }
    }
    report.timings.record(NAME, start);
}

/// Count and log a smoothing length that did not converge or was held at its bound; under
/// `h_strict`, fail the run.
fn flagged(s: &Solved, particle: u64, strict: bool, guards: &mut GuardLog, report: &mut Reporting) {
    let what = match s.flag {
        HFlag::Limited => "held at the 0.5-2x bound of one evaluation",
        _ => "not converged after the iterations",
    };
    let event = GuardEvent {
        particle,
        time: report.time.t,
        what: format!("h = {:e} {what} (wanted {:e})", s.h, s.h * s.miss.exp()),
        miss: s.miss,
    };
    if s.flag == HFlag::Limited {
        guards.h_limited += 1;
    } else {
        guards.h_unconverged += 1;
    }
    if strict {
        report.health.fail(Unphysical {
            system: NAME,
            particle,
            time: report.time.t,
            what: format!("{} (hydro.h_strict)", event.what),
            limit: false,
        });
    }
    guards.note_h(event);
}

/// `(r, m_j)` of every neighbour within the kernel support of `h`.
fn gather<V: Vector, K: Kernel>(
    i: usize,
    inp: &Inputs<V>,
    h: f64,
    margin: f64,
    out: &mut Neighbours,
) {
    out.clear();
    let ctx = &inp.ctx;
    let radius = K::support(V::D) * h * (1.0 + margin);
    let mut points = Vec::new();
    ctx.domain.query_points(ctx.x[i], radius, &mut points);
    for &(q, image) in &points {
        let gather = Reach { radius, scale: 0.0 };
        inp.tree.walk_box((ctx.x, inp.h), (q, q), gather, |j| {
            if j != i || image != 0 {
                let dx = ctx.domain.separation(ctx.x[i], ctx.x[j], image);
                let dv = ctx.v[i] - ctx.domain.image_velocity(ctx.v[j], image);
                out.push(&Neighbour {
                    r: dx.norm2().sqrt(),
                    m: inp.m[j],
                    dx,
                    dv,
                });
            }
        });
    }
}

/// A neighbour as the iteration needs it.
#[derive(Copy, Clone, Debug)]
pub struct Neighbour<V: Vector> {
    r: f64,
    m: f64,
    dx: V,
    dv: V,
}

/// The sums of one pass over the neighbours at one `h`.
struct Sums {
    rho: f64,
    drho_dh: f64,
    /// `rho div v` and `rho curl v` (zero unless asked for).
    div: f64,
    curl: DVec3,
}

/// `rho` and `d rho / d h` at `h`, and with `velocity` the velocity derivatives' sums in the
/// same pass over the neighbours (so the pass that converges needs no second one).
#[inline(always)]
fn sums<V: Vector, K: Kernel>(m_i: f64, pairs: &Neighbours, h: f64, velocity: bool) -> Sums {
    let inv_h = 1.0 / h;
    let (mut rho, mut drho_dh) = density_pair::<K, V>(0.0, m_i, inv_h);
    let (mut div, mut curl) = (0.0, DVec3::ZERO);
    for lanes in &pairs.blocks {
        let mut out = SumLanes::default();
        for l in 0..LANES {
            (out.w[l], out.dh[l]) = density_pair::<K, V>(lanes.r[l], lanes.m[l], inv_h);
        }
        if velocity {
            for l in 0..LANES {
                let near = lanes.near::<V>(l);
                let (d, c) =
                    velocity_gradient_pair::<K, V>(near.dx, near.r, near.dv, near.m, inv_h);
                out.div[l] = d;
                for a in 0..3 {
                    out.curl[a][l] = c[a];
                }
            }
        }
        for l in 0..lanes.n.min(LANES) {
            rho += out.w[l];
            drho_dh += out.dh[l];
            if velocity {
                div += out.div[l];
                curl += DVec3::new(out.curl[0][l], out.curl[1][l], out.curl[2][l]);
            }
        }
    }
    Sums {
        rho,
        drho_dh,
        div,
        curl,
    }
}

/// One particle's neighbours in blocks of [`LANES`], in list order (the form in which
/// [`sums`] compiles to vector instructions; it adds the real lanes in list order, so the sums
/// are those of a pair-by-pair loop, bit for bit).
#[derive(Default)]
struct Neighbours {
    blocks: Vec<NeighbourLanes>,
}

impl Neighbours {
    fn clear(&mut self) {
        self.blocks.clear();
    }

    /// Append a block of pairs with the neighbours' masses.
    #[inline(always)]
    fn push_block(&mut self, b: &PairBlock, m: &[f64]) {
        self.blocks.push(NeighbourLanes {
            r: b.r,
            m: b.j.map(|j| m[j]),
            dx: b.dx,
            dv: b.dv,
            n: b.n,
        });
    }

    /// Append one neighbour; the spare lanes of the last block repeat it.
    fn push<V: Vector>(&mut self, near: &Neighbour<V>) {
        let start = match self.blocks.last() {
            Some(b) if b.n < LANES => b.n,
            _ => {
                self.blocks.push(NeighbourLanes::default());
                0
            }
        };
        let block = self.blocks.last_mut().expect("a block was just ensured");
        for l in start..LANES {
            block.r[l] = near.r;
            block.m[l] = near.m;
            for a in 0..V::D {
                block.dx[a][l] = near.dx.get(a);
                block.dv[a][l] = near.dv.get(a);
            }
        }
        block.n = start + 1;
    }
}

/// Up to [`LANES`] neighbours side by side, one array per quantity, `n` of them real and the
/// spare lanes repeating the last.
#[derive(Default)]
struct NeighbourLanes {
    r: [f64; LANES],
    m: [f64; LANES],
    dx: [[f64; LANES]; 3],
    dv: [[f64; LANES]; 3],
    n: usize,
}

impl NeighbourLanes {
    #[inline(always)]
    fn near<V: Vector>(&self, l: usize) -> Neighbour<V> {
        Neighbour {
            r: self.r[l],
            m: self.m[l],
            dx: V::from_fn(|a| self.dx[a][l]),
            dv: V::from_fn(|a| self.dv[a][l]),
        }
    }
}

/// One block's pair terms of [`sums`], lane by lane.
#[derive(Default)]
struct SumLanes {
    w: [f64; LANES],
    dh: [f64; LANES],
    div: [f64; LANES],
    curl: [[f64; LANES]; 3],
}

#[inline(always)]
fn solve<V: Vector, K: Kernel>(i: usize, inp: &Inputs<V>, pairs: &mut Neighbours) -> Solved {
    let d = V::D as i32;
    let m = inp.m[i];
    let hydro = inp.hydro;
    let eta = hydro.kernel_eta();
    let eta_d = eta.powi(d);
    let h0 = inp.h[i];
    let margin = hydro.neighbour_margin;
    // Start from h advanced by the continuity equation, dh/dt = h div v / D, with the
    // divergence of the last evaluation: most particles then converge in one pass.
    let guess = h0 * (1.0 + inp.since * inp.div_v[i] / d as f64).clamp(0.8, 1.25);

    pairs.clear();
    inp.ctx.for_each_block(
        i,
        #[inline(always)]
        |block| pairs.push_block(block, inp.m),
    );
    let mut reach = inp.ctx.neighbours.reach_h[i];
    let mut outgrew_list = false;

    let mut h = guess;
    for iteration in 1.. {
        if h > reach {
            gather::<V, K>(i, inp, h, margin, pairs);
            reach = h * (1.0 + margin);
            outgrew_list = true;
        }
        let Sums {
            rho,
            drho_dh: drho,
            div,
            curl,
        } = sums::<V, K>(m, pairs, h, inp.velocity_derivatives);
        let f = rho - m * eta_d / h.powi(d);
        let fp = drho + d as f64 * m * eta_d / h.powi(d + 1);
        let mut wanted = h - f / fp;
        if !(fp > 0.0 && wanted.is_finite()) {
            wanted = eta * (m / rho).powf(1.0 / d as f64);
        }
        // Bounded without `clamp`, which panics on the NaN bounds of a broken state: a NaN
        // h runs out the iterations and is reported below.
        let damped = wanted.max(0.7 * h).min(1.3 * h);
        let next = damped.max(h0 / H_GROWTH).min(H_GROWTH * h0);
        // Converged: keep this h, at which rho is the exact sum, rather than the next
        // (closer by less than the tolerance) at the price of another pass.
        let converged = (next - h).abs() <= hydro.h_tolerance * h || next == h;
        if converged || iteration == MAX_ITERATIONS {
            let flag = if next != damped {
                HFlag::Limited
            } else if converged {
                HFlag::Converged
            } else {
                HFlag::Unconverged
            };
            let (div_v, curl_v) = if inp.velocity_derivatives {
                (div / rho, curl.length() / rho)
            } else {
                (0.0, 0.0)
            };
            return Solved {
                h,
                rho,
                omega: grad_h_factor(V::D, h, rho, drho),
                div_v,
                curl_v,
                outgrew_list,
                flag,
                miss: if flag == HFlag::Converged {
                    0.0
                } else {
                    (wanted / h).ln().abs()
                },
            };
        }
        h = next;
    }
    unreachable!("the loop returns by MAX_ITERATIONS")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dim::DVec1;
    use crate::domain::AxisBoundary;
    use crate::kernel::CubicSpline;
    use crate::resources::{Health, Timings};
    use crate::systems::tree_rebuild::tree_rebuild;
    use crate::testing::{Table, block_mid_cycle, lattice_1d, lattice_2d, world_with};
    use glam::DVec2;

    fn run<V: Vector>(world: &mut World) {
        let mut schedule = Schedule::default();
        schedule.add_systems(
            (
                tree_rebuild::<V>,
                neighbours::neighbours::<V, CubicSpline>,
                density::<V, CubicSpline>,
            )
                .chain(),
        );
        schedule.run(world);
    }

    /// A 1D lattice with a density bump, evaluated with particles 20-22 active (block steps
    /// with `limiter`), against one full evaluation: `(id, rho, full rho)` of every row.
    fn solved_under_block_steps(limiter: u32) -> Vec<(u64, f64, f64)> {
        let n = 60;
        let dx = 1.0 / n as f64;
        let mut init = lattice_1d(n, dx, 1.0, 1.0);
        for p in &mut init {
            p.x.0 += 0.3 * dx * (2.0 * std::f64::consts::PI * p.x.0).sin();
        }
        let periodic = AxisBoundary::Periodic { min: 0.0, max: 1.0 };
        let domain = Domain::new([periodic, AxisBoundary::Open, AxisBoundary::Open]);
        let mut full = world_with(&init, domain.clone());
        run::<DVec1>(&mut full);
        let full = Table::<DVec1>::of(&mut full);
        let mut world = world_with(&init, domain);
        block_mid_cycle(&mut world, limiter, |id| (20..=22).contains(&id));
        run::<DVec1>(&mut world);
        let p = Table::<DVec1>::of(&mut world);
        (0..n)
            .map(|k| {
                let f = full.id.iter().position(|&id| id == p.id[k]).unwrap();
                (p.id[k], p.rho[k], full.rho[f])
            })
            .collect()
    }

    #[test]
    fn neighbours_pushed_one_at_a_time_fill_blocks_in_order() {
        let mut list = Neighbours::default();
        for k in 0..6 {
            list.push(&Neighbour {
                r: k as f64,
                m: 10.0 + k as f64,
                dx: DVec2::new(k as f64, -(k as f64)),
                dv: DVec2::splat(0.5 * k as f64),
            });
        }
        let n: Vec<usize> = list.blocks.iter().map(|b| b.n).collect();
        assert_eq!(n, [4, 2]);
        // The second block holds neighbours 4 and 5, its spare lanes repeating 5.
        let second: Vec<(f64, f64, DVec2, DVec2)> = (0..LANES)
            .map(|l| {
                let near = list.blocks[1].near::<DVec2>(l);
                (near.r, near.m, near.dx, near.dv)
            })
            .collect();
        let five = (5.0, 15.0, DVec2::new(5.0, -5.0), DVec2::splat(2.5));
        assert_eq!(
            second,
            [
                (4.0, 14.0, DVec2::new(4.0, -4.0), DVec2::splat(2.0)),
                five,
                five,
                five
            ]
        );
    }

    #[test]
    fn the_lanes_sum_what_a_pair_by_pair_loop_sums_to_the_bit() {
        // A jittered 2D lattice with a shearing, converging flow: rho and div v at the solved
        // h are the list-order sums over the neighbours, exactly.
        let n = 16;
        let mut init = lattice_2d(n, 1.0 / n as f64, 1.0, 1.0, |x| {
            DVec2::new(x.y - 0.5, 0.3 * (0.5 - x.x))
        });
        for (k, p) in init.iter_mut().enumerate() {
            p.x += 0.012 * DVec2::new((k as f64 * 0.91).sin(), (k as f64 * 0.37).cos());
        }
        let mut world = world_with(&init, Domain::<DVec2>::open());
        run::<DVec2>(&mut world);
        let p = Table::<DVec2>::of(&mut world);
        let (list, domain) = (
            world.resource::<NeighbourList>(),
            world.resource::<Domain<DVec2>>(),
        );
        let ctx = PairContext::new(&p.x, &p.v, list, domain);
        for i in 0..p.len() {
            let inv_h = 1.0 / p.h[i];
            let mut rho = density_pair::<CubicSpline, DVec2>(0.0, p.m[i], inv_h).0;
            let mut div = 0.0;
            ctx.for_each_pair(i, |pair| {
                rho += density_pair::<CubicSpline, DVec2>(pair.r, p.m[pair.j], inv_h).0;
                div += velocity_gradient_pair::<CubicSpline, DVec2>(
                    pair.dx,
                    pair.r,
                    pair.dv,
                    p.m[pair.j],
                    inv_h,
                )
                .0;
            });
            assert_eq!((p.rho[i], p.div_v[i]), (rho, div / rho), "particle {i}");
        }
    }

    #[test]
    fn with_individual_steps_the_listed_rows_are_solved_and_the_rest_kept() {
        // The lists reach 2 (1 + margin) h = 2.64 spacings: with limiter 0 the inactive
        // particles 18, 19, 23 and 24 are listed and solved too.
        for (limiter, solved) in [(2, 20..=22), (0, 18..=24)] {
            for (id, rho, full) in solved_under_block_steps(limiter) {
                if solved.contains(&id) {
                    assert_eq!(rho, full, "limiter {limiter}, particle {id}");
                } else {
                    assert_eq!(rho, 0.0, "limiter {limiter}, particle {id}");
                }
            }
        }
    }

    #[test]
    fn a_smoothing_length_held_at_its_bound_is_counted_and_stops_a_strict_run() {
        let n = 40;
        let dx = 1.0 / n as f64;
        let mut init = lattice_1d(n, dx, 1.0, 1.0);
        // Particle 7 starts with a tenth of its h: one evaluation may only double it.
        init[7].h *= 0.1;
        let h0 = init[7].h;
        let periodic = AxisBoundary::Periodic { min: 0.0, max: 1.0 };
        let domain = Domain::new([periodic, AxisBoundary::Open, AxisBoundary::Open]);
        let mut world = world_with(&init, domain.clone());
        run::<DVec1>(&mut world);
        let g = world.resource::<GuardLog>().clone();
        assert_eq!((g.h_limited, g.h_unconverged), (1, 0));
        let worst = g.worst_h.expect("the held particle is named");
        assert_eq!(worst.particle, 7);
        assert!(worst.what.contains("0.5-2x"), "{}", worst.what);
        let p = Table::<DVec1>::of(&mut world);
        let k = p.id.iter().position(|&id| id == 7).unwrap();
        assert!((p.h[k] / (2.0 * h0) - 1.0).abs() < 1e-12);
        assert!(world.resource::<Health>().is_ok());
        // Two more doublings (0.48, 0.96 of its h), then it converges and nothing new is flagged.
        run::<DVec1>(&mut world);
        run::<DVec1>(&mut world);
        assert_eq!(world.resource::<GuardLog>().h_limited, 3);
        run::<DVec1>(&mut world);
        assert_eq!(world.resource::<GuardLog>().h_limited, 3);

        let mut world = world_with(&init, domain);
        world.resource_mut::<Hydro>().h_strict = true;
        run::<DVec1>(&mut world);
        let failure = world
            .resource::<Health>()
            .0
            .clone()
            .expect("strict run stops");
        assert_eq!((failure.system, failure.particle), (NAME, 7));
        assert!(failure.what.contains("h_strict"));
    }

    #[test]
    fn the_density_floor_is_applied_and_counted() {
        let n = 20;
        let init = lattice_1d(n, 1.0 / n as f64, 1.0, 1.0);
        let mut world = world_with(&init, Domain::<DVec1>::open());
        world.resource_mut::<Hydro>().rho_min = Some(0.9);
        run::<DVec1>(&mut world);
        let p = Table::<DVec1>::of(&mut world);
        // The two ends of an open row see half a kernel of neighbours: rho ~ 0.5-0.7 there.
        let floored = p.rho.iter().filter(|&&r| r == 0.9).count();
        assert!(floored >= 2, "{:?}", p.rho);
        assert_eq!(world.resource::<GuardLog>().rho_floored, floored as u64);
        assert!(p.rho.iter().all(|&r| r >= 0.9));
    }

    #[test]
    fn uniform_periodic_lattice_has_its_density() {
        let n = 40;
        let dx = 1.0 / n as f64;
        let init = lattice_2d(n, dx, 2.5, 1.0, |_| DVec2::ZERO);
        let periodic = AxisBoundary::Periodic { min: 0.0, max: 1.0 };
        let mut world = world_with(&init, Domain::new([periodic, periodic, AxisBoundary::Open]));
        run::<DVec2>(&mut world);
        let p = Table::<DVec2>::of(&mut world);
        let eta = world.resource::<Hydro>().eta;
        for i in 0..p.len() {
            assert!((p.rho[i] / 2.5 - 1.0).abs() < 1e-3, "rho = {}", p.rho[i]);
            let h_expect = eta * (p.m[i] / p.rho[i]).sqrt();
            // The iteration stops on a Newton step below the tolerance: h is within about that
            // step of eta (m/rho)^(1/D).
            assert!(
                (p.h[i] / h_expect - 1.0).abs() < 2.0 * Hydro::default().h_tolerance,
                "{i}: {} vs {h_expect}",
                p.h[i]
            );
        }
        assert_eq!(world.resource::<Timings>().calls(NAME), 1);
    }

    #[test]
    fn every_kernel_finds_the_lattice_density_at_its_own_eta() {
        fn one<K: Kernel>(kind: crate::kernel::KernelKind) -> (f64, f64) {
            let n = 30;
            let dx = 1.0 / n as f64;
            let init = lattice_2d(n, dx, 1.0, 1.0, |_| DVec2::ZERO);
            let periodic = AxisBoundary::Periodic { min: 0.0, max: 1.0 };
            let mut world =
                world_with(&init, Domain::new([periodic, periodic, AxisBoundary::Open]));
            world.resource_mut::<Hydro>().kernel = kind;
            let mut schedule = Schedule::default();
            schedule.add_systems(
                (
                    tree_rebuild::<DVec2>,
                    neighbours::neighbours::<DVec2, K>,
                    density::<DVec2, K>,
                )
                    .chain(),
            );
            schedule.run(&mut world);
            let p = Table::<DVec2>::of(&mut world);
            let eta = world.resource::<Hydro>().kernel_eta();
            let worst = (0..p.len())
                .map(|i| (p.rho[i] - 1.0).abs())
                .fold(0.0, f64::max);
            for i in 0..p.len() {
                let h = eta * (p.m[i] / p.rho[i]).sqrt();
                assert!((p.h[i] / h - 1.0).abs() < 2e-4, "{}", K::NAME);
            }
            (worst, world.resource::<NeighbourList>().mean_count())
        }
        let mut counts = Vec::new();
        for kind in crate::kernel::KernelKind::ALL {
            let (err, count) = crate::with_kernel!(kind, K => one::<K>(kind));
            assert!(err < 1e-2, "{kind:?}: density error {err}");
            counts.push(count);
        }
        // The neighbour number grows with the kernel's order.
        assert!(counts[0] < counts[1] && counts[2] < counts[3] && counts[3] < counts[4]);
    }

    #[test]
    fn density_equals_brute_force_sum_at_the_solved_h() {
        let mut init = lattice_1d(200, 0.005, 1.0, 1.0);
        for (k, p) in init.iter_mut().enumerate() {
            p.x.0 += 0.002 * (k as f64 * 0.37).sin();
        }
        let mut world = world_with(&init, Domain::<DVec1>::open());
        run::<DVec1>(&mut world);
        let p = Table::<DVec1>::of(&mut world);
        for i in 0..p.len() {
            let inv_h = 1.0 / p.h[i];
            let brute: f64 = (0..p.len())
                .map(|j| p.m[j] * CubicSpline::value::<DVec1>((p.x[i].0 - p.x[j].0).abs(), inv_h))
                .sum();
            assert!((p.rho[i] - brute).abs() < 1e-12 * brute);
            let h_expect = 1.2 * p.m[i] / p.rho[i];
            // The iteration stops on a Newton step below the tolerance: h is within about that
            // step of eta (m/rho)^(1/D).
            assert!(
                (p.h[i] / h_expect - 1.0).abs() < 2.0 * Hydro::default().h_tolerance,
                "{i}: {} vs {h_expect}",
                p.h[i]
            );
        }
    }

    #[test]
    fn a_particle_outgrowing_its_list_still_gets_its_neighbours() {
        // The end particles of a free line need twice the lattice h.
        let init = lattice_1d(50, 0.02, 1.0, 1.0);
        let mut world = world_with(&init, Domain::<DVec1>::open());
        world.resource_mut::<Hydro>().neighbour_margin = 0.0;
        run::<DVec1>(&mut world);
        let p = Table::<DVec1>::of(&mut world);
        let list = world.resource::<NeighbourList>();
        for i in 0..p.len() {
            let expect = (0..p.len())
                .filter(|&j| j != i && (p.x[i].0 - p.x[j].0).abs() < 2.0 * p.h[i].max(p.h[j]))
                .count();
            assert_eq!(list.of(i).len(), expect);
        }
        assert!(p.h[0] > 1.3 * 1.2 * 0.02);
    }
}
