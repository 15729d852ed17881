//! Tree gravity against direct summation, and the cost of one evaluation as N grows.
//!
//! `cargo run --release --example gravity_accuracy` prints, for a uniform disk (2D thin
//! sheet), a uniform sphere and a Plummer sphere of `--n` particles, the median and
//! 99th-percentile relative force error of each opening criterion with and without
//! quadrupoles, and the wall time of the walk; `--scaling 10000,100000,1000000` times one
//! full evaluation (tree, moments, walk) of a uniform sphere at each N instead.

use clap::Parser;
use glam::{DVec2, DVec3};
use nebula::dim::Vector;
use nebula::gravity::{self, Opening, Params, Softening, Sources, multipole};
use nebula::tree::Tree;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

#[derive(Parser)]
struct Args {
    /// Particles per model.
    #[arg(long, default_value_t = 10_000)]
    n: usize,
    /// Time one evaluation of a uniform sphere at each of these N instead.
    #[arg(long, value_delimiter = ',')]
    scaling: Vec<usize>,
    /// Threads (default: all).
    #[arg(long)]
    threads: Option<usize>,
}

fn uniform_sphere(n: usize, rng: &mut ChaCha8Rng) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let p = DVec3::new(rng.random(), rng.random(), rng.random()) * 2.0 - DVec3::ONE;
        if p.length_squared() < 1.0 {
            out.push(p);
        }
    }
    out
}

fn uniform_disk(n: usize, rng: &mut ChaCha8Rng) -> Vec<DVec2> {
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let p = DVec2::new(rng.random(), rng.random()) * 2.0 - DVec2::ONE;
        if p.length_squared() < 1.0 {
            out.push(p);
        }
    }
    out
}

/// A Plummer sphere of scale radius 1, cut at 10 (Aarseth, Henon & Wielen 1974).
fn plummer(n: usize, rng: &mut ChaCha8Rng) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let f: f64 = rng.random::<f64>().max(1e-12);
        let r = 1.0 / (f.powf(-2.0 / 3.0) - 1.0).sqrt();
        if r > 10.0 {
            continue;
        }
        let z: f64 = 2.0 * rng.random::<f64>() - 1.0;
        let phi = 2.0 * std::f64::consts::PI * rng.random::<f64>();
        let s = (1.0 - z * z).sqrt();
        out.push(DVec3::new(s * phi.cos(), s * phi.sin(), z) * r);
    }
    out
}

struct Prepared<V: Vector> {
    x: Vec<V>,
    m: Vec<f64>,
    h: Vec<f64>,
    tree: Tree<V>,
    moments: Vec<multipole::Moments<V>>,
}

fn prepare<V: Vector>(raw: &[V], eps: f64) -> Prepared<V> {
    let (order, keys) = Tree::sort_order(raw, None);
    let x: Vec<V> = order.iter().map(|&i| raw[i as usize]).collect();
    let mut tree = Tree::default();
    tree.build(&x, &keys);
    let h = vec![eps; x.len()];
    tree.update_hmax(&h);
    let m = vec![1.0 / x.len() as f64; x.len()];
    let moments = multipole::moments(&tree, &x, &m);
    Prepared {
        x,
        m,
        h,
        tree,
        moments,
    }
}

fn table<V: Vector>(name: &str, raw: &[V], eps: f64) {
    let p = prepare(raw, eps);
    let src = Sources {
        x: &p.x,
        m: &p.m,
        h: &p.h,
    };
    let base = Params {
        g: 1.0,
        opening: Opening::Geometric { theta: 0.5 },
        quadrupole: true,
        softening: Softening::Fixed(eps),
    };
    let t = Instant::now();
    let (exact, _) = gravity::direct(src, &base);
    let direct_time = t.elapsed().as_secs_f64();
    let a_old: Vec<f64> = exact.iter().map(|a| a.norm2().sqrt()).collect();
    println!(
        "{name}: N = {}, softening {eps}, direct sum {direct_time:.3} s",
        p.x.len()
    );
    println!("  opening             quad  median     p99        max        nodes/p  pairs/p  time");
    let mut cases = Vec::new();
    for theta in [0.3, 0.5, 0.7] {
        for quad in [false, true] {
            cases.push((Opening::Geometric { theta }, quad));
        }
    }
    for alpha in [0.001, 0.0025, 0.005] {
        cases.push((Opening::Relative { alpha }, true));
    }
    for (opening, quadrupole) in cases {
        let params = Params {
            opening,
            quadrupole,
            ..base
        };
        let reps = 3;
        let t = Instant::now();
        let mut result = None;
        for _ in 0..reps {
            result = Some(gravity::accelerations(
                &p.tree, &p.moments, src, &params, &a_old,
            ));
        }
        let time = t.elapsed().as_secs_f64() / reps as f64;
        let (acc, _, stats) = result.expect("ran");
        let e = gravity::relative_errors(&acc, &exact);
        let label = match opening {
            Opening::Geometric { theta } => format!("theta = {theta}"),
            Opening::Relative { alpha } => format!("relative {alpha}"),
        };
        println!(
            "  {label:<19} {:<5} {:.3e}  {:.3e}  {:.3e}  {:>7.0}  {:>7.0}  {time:.4} s",
            if quadrupole { "yes" } else { "no" },
            gravity::quantile(&e, 0.5),
            gravity::quantile(&e, 0.99),
            gravity::quantile(&e, 1.0),
            stats.nodes as f64 / p.x.len() as f64,
            stats.pairs as f64 / p.x.len() as f64,
        );
    }
}

fn scaling(ns: &[usize]) {
    println!(
        "uniform sphere, theta = 0.5 with quadrupoles, one evaluation (tree + moments + walk)"
    );
    println!("  N          tree s    walk s    total s   per particle  / log2 N");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for &n in ns {
        let raw = uniform_sphere(n, &mut rng);
        let eps = 0.5 * (4.0 / 3.0 * std::f64::consts::PI / n as f64).cbrt();
        let params = Params {
            g: 1.0,
            opening: Opening::Geometric { theta: 0.5 },
            quadrupole: true,
            softening: Softening::Fixed(eps),
        };
        let reps = if n <= 100_000 { 5 } else { 2 };
        let (mut t_tree, mut t_walk) = (0.0, 0.0);
        for _ in 0..reps {
            let t = Instant::now();
            let p = prepare(&raw, eps);
            t_tree += t.elapsed().as_secs_f64();
            let src = Sources {
                x: &p.x,
                m: &p.m,
                h: &p.h,
            };
            let t = Instant::now();
            let out = gravity::accelerations(&p.tree, &p.moments, src, &params, &[]);
            t_walk += t.elapsed().as_secs_f64();
            std::hint::black_box(out);
        }
        let (t_tree, t_walk) = (t_tree / reps as f64, t_walk / reps as f64);
        let total = t_tree + t_walk;
        let per = total / n as f64;
        println!(
            "  {n:<10} {t_tree:<9.4} {t_walk:<9.4} {total:<9.4} {per:.3e}     {:.3e}",
            per / (n as f64).log2()
        );
    }
}

fn main() {
    let args = Args::parse();
    if let Some(t) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .expect("the pool is built once");
    }
    if !args.scaling.is_empty() {
        scaling(&args.scaling);
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let n = args.n;
    table("uniform disk (2D sheet)", &uniform_disk(n, &mut rng), 0.01);
    table("uniform sphere", &uniform_sphere(n, &mut rng), 0.01);
    table("Plummer sphere", &plummer(n, &mut rng), 0.01);
}
