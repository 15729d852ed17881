//! Density by summation with the adaptive smoothing length, iterated together:
//!
//! `rho_i = sum_j m_j W(|x_i - x_j|, h_i)` (self term included) and
//! `h_i = eta (m_i / rho_i)^(1/D)`,
//!
//! solved per particle by Newton-Raphson on `F(h) = rho(h) - m_i (eta / h)^D` to the relative
//! tolerance `h_tolerance`, starting from the previous `h`. The density is the sum at the
//! returned `h`, and with it the grad-h factor `Omega_i = 1 + h_i / (D rho_i) sum_j m_j dW_ij/dh_i`
//! (Springel & Hernquist 2002) that the force loop needs. With the Balsara switch on, the same
//! neighbour pass also gives the velocity derivatives at the returned `h` (as SWIFT's density
//! loop does), `div v_i = -1/rho_i sum_j m_j v_ij . grad_i W(r_ij, h_i)` and
//! `curl v_i = -1/rho_i sum_j m_j v_ij x grad_i W(r_ij, h_i)` (zero in 1D). `h` may change by at most a factor 2 per evaluation. A particle whose `h`
//! outgrows its neighbour list gathers afresh from the tree, and the lists are then rebuilt for
//! everyone so that the force loop sees every pair.
//!
//! Reads: `Particles` (`x, m, h`), `NeighbourList`, `Tree`, `Domain`, `Settings`, `SimTime`.
//! Writes: `Particles` (`h, rho, omega, div_v, curl_v`), `Density`, `SmoothingLength`, `NeighbourList` and `Tree`
//! (`hmax`) when a list was outgrown, `Health` on a non-finite or non-positive density.

use crate::components::{Density, SmoothingLength};
use crate::dim::Vector;
use crate::domain::Domain;
use crate::kernel::{SUPPORT, grad, kernel_value_dh};
use crate::pairs::{PairContext, par_map_with};
use crate::particles::Particles;
use crate::resources::{Health, NeighbourList, Settings, SimTime, Timings, Unphysical};
use crate::systems::neighbours;
use crate::tree::Tree;
use bevy_ecs::prelude::*;
use glam::DVec3;
use std::time::Instant;

pub const NAME: &str = "density";

const MAX_ITERATIONS: usize = 50;

/// The outcome of the `h`-`rho` iteration of one particle.
#[derive(Copy, Clone, Debug)]
struct Solved {
    h: f64,
    rho: f64,
    omega: f64,
    div_v: f64,
    curl_v: f64,
    outgrew_list: bool,
}

#[allow(clippy::too_many_arguments)]
pub fn density<V: Vector>(
    mut query: Query<(Entity, &mut Density, &mut SmoothingLength)>,
    mut particles: ResMut<Particles<V>>,
    mut list: ResMut<NeighbourList>,
    mut tree: ResMut<Tree<V>>,
    domain: Res<Domain<V>>,
    settings: Res<Settings>,
    time: Res<SimTime>,
    mut health: ResMut<Health>,
    mut timings: ResMut<Timings>,
) {
    let start = Instant::now();
    let solved: Vec<Solved> = {
        let ctx = PairContext {
            particles: &particles,
            neighbours: &list,
            domain: &domain,
        };
        let since = time.t - particles.evaluated_at;
        par_map_with(particles.len(), Vec::new, |pairs, i| {
            solve(i, &ctx, &tree, &settings, since, pairs)
        })
    };

    let p = &mut *particles;
    p.evaluated_at = time.t;
    for (i, s) in solved.iter().enumerate() {
        p.h[i] = s.h;
        p.rho[i] = s.rho;
        p.omega[i] = s.omega;
        p.div_v[i] = s.div_v;
        p.curl_v[i] = s.curl_v;
        if !(s.rho.is_finite() && s.rho > 0.0 && s.h.is_finite()) {
            health.fail(Unphysical {
                system: NAME,
                particle: p.id[i],
                time: time.t,
                what: format!("density {} with h = {}", s.rho, s.h),
                limit: false,
            });
        }
    }
    if solved.iter().any(|s| s.outgrew_list) {
        tree.update_hmax(&p.h);
        neighbours::build(p, &tree, &domain, settings.neighbour_margin, &mut list);
    }
    p.for_each_row(
        query.iter_mut().map(|(e, d, h)| (e, (d, h))),
        |slot, (mut d, mut h)| {
            d.0 = p.rho[slot];
            h.0 = p.h[slot];
        },
    );
    timings.record(NAME, start);
}

/// `(r, m_j)` of every neighbour within the kernel support of `h`.
fn gather<V: Vector>(
    i: usize,
    ctx: &PairContext<V>,
    tree: &Tree<V>,
    h: f64,
    margin: f64,
    out: &mut Vec<Near<V>>,
) {
    out.clear();
    let p = ctx.particles;
    let radius = SUPPORT * h * (1.0 + margin);
    let mut points = Vec::new();
    ctx.domain.query_points(p.x[i], radius, &mut points);
    for &(q, image) in &points {
        tree.walk_box(&p.x, &p.h, q, q, radius, 0.0, |j| {
            if j != i || image != 0 {
                let dx = ctx.domain.separation(p.x[i], p.x[j], image);
                let dv = p.v[i] - ctx.domain.image_velocity(p.v[j], image);
                out.push(Near {
                    r: dx.norm2().sqrt(),
                    m: p.m[j],
                    dx,
                    dv,
                });
            }
        });
    }
}

/// A neighbour as the iteration needs it.
#[derive(Copy, Clone, Debug)]
pub struct Near<V: Vector> {
    r: f64,
    m: f64,
    dx: V,
    dv: V,
}

fn sums<V: Vector>(m_i: f64, pairs: &[Near<V>], h: f64) -> (f64, f64) {
    let inv_h = 1.0 / h;
    let (w0, dh0) = kernel_value_dh::<V>(0.0, inv_h);
    let (mut rho, mut drho) = (m_i * w0, m_i * dh0);
    for n in pairs {
        let (w, dh) = kernel_value_dh::<V>(n.r, inv_h);
        rho += n.m * w;
        drho += n.m * dh;
    }
    (rho, drho)
}

/// `(div v, |curl v|)` at `h`: `-1/rho sum_j m_j v_ij . grad W(r_ij, h)` and the same with `x`.
fn velocity_derivatives<V: Vector>(pairs: &[Near<V>], h: f64, rho: f64) -> (f64, f64) {
    let inv_h = 1.0 / h;
    let mut div = 0.0;
    let mut curl = DVec3::ZERO;
    for n in pairs {
        let g = grad(n.dx, n.r, inv_h);
        div -= n.m * n.dv.dot(g);
        curl -= V::cross3(n.dv, g) * n.m;
    }
    (div / rho, curl.length() / rho)
}

fn solve<V: Vector>(
    i: usize,
    ctx: &PairContext<V>,
    tree: &Tree<V>,
    settings: &Settings,
    since: f64,
    pairs: &mut Vec<Near<V>>,
) -> Solved {
    let p = ctx.particles;
    let d = V::D as i32;
    let m = p.m[i];
    let eta_d = settings.eta.powi(d);
    let h0 = p.h[i];
    let margin = settings.neighbour_margin;
    // Start from h advanced by the continuity equation, dh/dt = h div v / D, with the
    // divergence of the last evaluation: most particles then converge in one pass.
    let guess = h0 * (1.0 + since * p.div_v[i] / d as f64).clamp(0.8, 1.25);

    pairs.clear();
    ctx.for_each_pair(i, |pair| {
        pairs.push(Near {
            r: pair.r,
            m: p.m[pair.j],
            dx: pair.dx,
            dv: pair.dv,
        })
    });
    let mut reach = ctx.neighbours.reach_h[i];
    let mut outgrew_list = false;

    let mut h = guess;
    for iteration in 1.. {
        if h > reach {
            gather(i, ctx, tree, h, margin, pairs);
            reach = h * (1.0 + margin);
            outgrew_list = true;
        }
        let (rho, drho) = sums::<V>(m, pairs, h);
        let f = rho - m * eta_d / h.powi(d);
        let fp = drho + d as f64 * m * eta_d / h.powi(d + 1);
        let mut next = h - f / fp;
        if !(fp > 0.0 && next.is_finite()) {
            next = settings.eta * (m / rho).powf(1.0 / d as f64);
        }
        let next = next.clamp(0.7 * h, 1.3 * h).clamp(0.5 * h0, 2.0 * h0);
        // Converged: keep this h, at which rho is the exact sum, rather than the next
        // (closer by less than the tolerance) at the price of another pass.
        if (next - h).abs() <= settings.h_tolerance * h || next == h || iteration == MAX_ITERATIONS
        {
            let (div_v, curl_v) = if settings.balsara {
                velocity_derivatives(pairs, h, rho)
            } else {
                (0.0, 0.0)
            };
            return Solved {
                h,
                rho,
                omega: 1.0 + h / (d as f64 * rho) * drho,
                div_v,
                curl_v,
                outgrew_list,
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
    use crate::kernel::kernel_value;
    use crate::systems::testing::{lattice_1d, lattice_2d, world_with};
    use crate::systems::tree_rebuild::tree_rebuild;
    use glam::DVec2;

    fn run<V: Vector>(world: &mut World) {
        let mut schedule = Schedule::default();
        schedule
            .add_systems((tree_rebuild::<V>, neighbours::neighbours::<V>, density::<V>).chain());
        schedule.run(world);
    }

    #[test]
    fn uniform_periodic_lattice_has_its_density() {
        let n = 40;
        let dx = 1.0 / n as f64;
        let init = lattice_2d(n, dx, 2.5, 1.0, |_| DVec2::ZERO);
        let periodic = AxisBoundary::Periodic { min: 0.0, max: 1.0 };
        let mut world = world_with(&init, Domain::new([periodic, periodic, AxisBoundary::Open]));
        run::<DVec2>(&mut world);
        let p = world.resource::<Particles<DVec2>>();
        let eta = world.resource::<Settings>().eta;
        for i in 0..p.len() {
            assert!((p.rho[i] / 2.5 - 1.0).abs() < 1e-3, "rho = {}", p.rho[i]);
            let h_expect = eta * (p.m[i] / p.rho[i]).sqrt();
            // The iteration stops on a Newton step below the tolerance: h is within about that
            // step of eta (m/rho)^(1/D).
            assert!(
                (p.h[i] / h_expect - 1.0).abs() < 2.0 * Settings::default().h_tolerance,
                "{i}: {} vs {h_expect}",
                p.h[i]
            );
        }
        assert_eq!(world.resource::<Timings>().calls(NAME), 1);
    }

    #[test]
    fn density_equals_brute_force_sum_at_the_solved_h() {
        let mut init = lattice_1d(200, 0.005, 1.0, 1.0);
        for (k, p) in init.iter_mut().enumerate() {
            p.x.0 += 0.002 * (k as f64 * 0.37).sin();
        }
        let mut world = world_with(&init, Domain::<DVec1>::open());
        run::<DVec1>(&mut world);
        let p = world.resource::<Particles<DVec1>>();
        for i in 0..p.len() {
            let inv_h = 1.0 / p.h[i];
            let brute: f64 = (0..p.len())
                .map(|j| p.m[j] * kernel_value::<DVec1>((p.x[i].0 - p.x[j].0).abs(), inv_h))
                .sum();
            assert!((p.rho[i] - brute).abs() < 1e-12 * brute);
            let h_expect = 1.2 * p.m[i] / p.rho[i];
            // The iteration stops on a Newton step below the tolerance: h is within about that
            // step of eta (m/rho)^(1/D).
            assert!(
                (p.h[i] / h_expect - 1.0).abs() < 2.0 * Settings::default().h_tolerance,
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
        world.resource_mut::<Settings>().neighbour_margin = 0.0;
        run::<DVec1>(&mut world);
        let p = world.resource::<Particles<DVec1>>();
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
