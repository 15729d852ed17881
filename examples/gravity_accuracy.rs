//! Tree gravity against direct summation, and the cost of one evaluation as N grows.
//!
//! `cargo run --release --example gravity_accuracy` prints, for a uniform disk (2D thin
//! sheet), a uniform sphere and a Plummer sphere of `--n` particles, the median and
//! 99th-percentile relative force error of each opening criterion with and without
//! quadrupoles, and the wall time of the walk; `--scenario FILE [--set K=V]...` does the same
//! for a scenario's initial particles with its own softening (the Fig. 4 disk:
//! `--scenario scenarios/disk_collapse.ron --set regions.0.spacing=0.01`);
//! `--scaling 10000,100000,1000000 [--opening 'Geometric(theta: 0.5)']` times one full
//! evaluation (tree, moments, walk; default opening unless given) of a uniform sphere (with
//! `--model plummer` a Plummer sphere) at each N instead, with the median and 99th-percentile
//! error on a sample of about 2000 particles. `--opening` given in the table mode (repeatable)
//! replaces the table's rows.

use clap::Parser;
use glam::{DVec2, DVec3};
use nebula::dim::Vector;
use nebula::gravity::{self, Opening, Softening, Solver, Sources, multipole};
use nebula::tree::Tree;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::time::Instant;

#[derive(Parser)]
struct Args {
    /// Particles per model.
    #[arg(long, default_value_t = 10_000)]
    n: usize,
    /// Time one evaluation of `--model` at each of these N instead.
    #[arg(long, value_delimiter = ',')]
    scaling: Vec<usize>,
    /// An opening criterion, as in a scenario (`Relative(alpha: 0.005)`), repeatable: the
    /// rows of the tables, or the criteria `--scaling` times (default: the scenario default).
    #[arg(long)]
    opening: Vec<String>,
    /// The model `--scaling` times: `ball` (a uniform sphere) or `plummer` (softening as the
    /// ball's at the same N).
    #[arg(long, default_value = "ball")]
    model: String,
    /// Measure a scenario's initial particles instead of the three models.
    #[arg(long)]
    scenario: Option<std::path::PathBuf>,
    /// Overrides of the scenario's settings, as `nebula run --set`.
    #[arg(long = "set")]
    sets: Vec<String>,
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

/// Equal masses summing to 1, every `h = eps`.
fn prepare<V: Vector>(raw: &[V], eps: f64) -> Prepared<V> {
    let n = raw.len();
    prepare_with(raw, &vec![1.0 / n as f64; n], &vec![eps; n])
}

fn prepare_with<V: Vector>(raw: &[V], m: &[f64], h: &[f64]) -> Prepared<V> {
    let (order, keys) = Tree::sort_order(raw, None);
    let x: Vec<V> = order.iter().map(|&i| raw[i as usize]).collect();
    let m: Vec<f64> = order.iter().map(|&i| m[i as usize]).collect();
    let h: Vec<f64> = order.iter().map(|&i| h[i as usize]).collect();
    let mut tree = Tree::default();
    tree.build(&x, &keys);
    tree.update_hmax(&h);
    let moments = multipole::moments(&tree, &x, &m);
    Prepared {
        x,
        m,
        h,
        tree,
        moments,
    }
}

fn table<V: Vector>(name: &str, p: &Prepared<V>, softening: Softening, openings: &[Opening]) {
    let src = Sources {
        x: &p.x,
        m: &p.m,
        h: &p.h,
    };
    let base = Solver {
        g: 1.0,
        opening: Opening::Geometric { theta: 0.5 },
        quadrupole: true,
        softening,
    };
    let t = Instant::now();
    let (exact, _) = gravity::direct(src, &base);
    let direct_time = t.elapsed().as_secs_f64();
    let a_old: Vec<f64> = exact.iter().map(|a| a.norm2().sqrt()).collect();
    println!(
        "{name}: N = {}, softening {softening:?}, direct sum {direct_time:.3} s",
        p.x.len()
    );
    println!("  opening             quad  median     p99        max        nodes/p  pairs/p  time");
    let mut cases: Vec<(Opening, bool)> = openings.iter().map(|&o| (o, true)).collect();
    if cases.is_empty() {
        cases.push((Opening::Auto, true));
        for theta in [0.3, 0.5, 0.7] {
            for quad in [false, true] {
                cases.push((Opening::Geometric { theta }, quad));
            }
        }
        for alpha in [0.001, 0.0025, 0.005, 0.01, 0.02] {
            cases.push((Opening::Relative { alpha }, true));
        }
        for alpha in [0.01, 0.05, 0.1] {
            cases.push((Opening::Fmm { alpha, theta: 0.7 }, true));
        }
    }
    for (given, quadrupole) in cases {
        let opening = given.for_dimension(V::D);
        let params = Solver {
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
            Opening::Fmm { alpha, theta } => format!("FMM {alpha}, {theta}"),
            Opening::Auto => unreachable!("resolved by for_dimension"),
        };
        let label = if given == Opening::Auto {
            format!("default: {label}")
        } else {
            label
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

fn scaling(ns: &[usize], opening: Opening, model: &str) -> Result<(), String> {
    let opening = opening.for_dimension(3);
    let generate = match model {
        "ball" => uniform_sphere,
        "plummer" => plummer,
        other => return Err(format!("--model {other}: expected ball or plummer")),
    };
    println!("{model}, {opening:?} with quadrupoles, one evaluation (tree + moments + walk)");
    println!(
        "  N          tree s    walk s    total s   per particle  / log2 N    p50 (sample)  p99 (sample)  nodes/p  pairs/p"
    );
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for &n in ns {
        let raw = generate(n, &mut rng);
        let eps = 0.5 * (4.0 / 3.0 * std::f64::consts::PI / n as f64).cbrt();
        let params = Solver {
            g: 1.0,
            opening,
            quadrupole: true,
            softening: Softening::Fixed(eps),
        };
        let reps = if n <= 100_000 { 5 } else { 2 };
        let (mut t_tree, mut t_walk) = (0.0, 0.0);
        let mut last = None;
        let mut stats = Default::default();
        for _ in 0..reps {
            let t = Instant::now();
            let p = prepare(&raw, eps);
            t_tree += t.elapsed().as_secs_f64();
            let src = Sources {
                x: &p.x,
                m: &p.m,
                h: &p.h,
            };
            // A run's walk has the previous step's accelerations: the relative criterion
            // is timed with them, from an untimed first walk.
            let (a_first, _, _) = gravity::accelerations(&p.tree, &p.moments, src, &params, &[]);
            let a_old: Vec<f64> = a_first.iter().map(|a| a.length()).collect();
            let t = Instant::now();
            let out = gravity::accelerations(&p.tree, &p.moments, src, &params, &a_old);
            t_walk += t.elapsed().as_secs_f64();
            stats = out.2;
            last = Some((out.0, p));
        }
        let (acc, p) = last.expect("ran");
        // Errors on every k-th particle against its direct sum.
        let src = Sources {
            x: &p.x,
            m: &p.m,
            h: &p.h,
        };
        let step = (n / 2000).max(1);
        let sample: Vec<usize> = (0..n).step_by(step).collect();
        let (exact, tree): (Vec<DVec3>, Vec<DVec3>) = sample
            .par_iter()
            .map(|&i| (gravity::direct_on(src, &params, i).0, acc[i]))
            .unzip();
        let e = gravity::relative_errors(&tree, &exact);
        let (t_tree, t_walk) = (t_tree / reps as f64, t_walk / reps as f64);
        let total = t_tree + t_walk;
        let per = total / n as f64;
        println!(
            "  {n:<10} {t_tree:<9.4} {t_walk:<9.4} {total:<9.4} {per:.3e}     {:.3e}   {:.3e}     {:.3e}     {:<8.0} {:.0}",
            per / (n as f64).log2(),
            gravity::quantile(&e, 0.5),
            gravity::quantile(&e, 0.99),
            stats.nodes as f64 / n as f64,
            stats.pairs as f64 / n as f64,
        );
    }
    Ok(())
}

fn main() {
    let args = Args::parse();
    if let Some(t) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(t)
            .build_global()
            .expect("the pool is built once");
    }
    let mut openings = Vec::new();
    for text in &args.opening {
        match ron::from_str(text) {
            Ok(o) => openings.push(o),
            Err(e) => {
                eprintln!("error: --opening {text}: {e}");
                std::process::exit(2);
            }
        }
    }
    if !args.scaling.is_empty() {
        if openings.is_empty() {
            openings.push(Opening::Auto);
        }
        for &opening in &openings {
            if let Err(e) = scaling(&args.scaling, opening, &args.model) {
                eprintln!("error: {e}");
                std::process::exit(2);
            }
        }
        return;
    }
    if let Some(file) = &args.scenario {
        if let Err(e) = scenario_table(file, &args.sets, &openings) {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
        return;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let n = args.n;
    let eps = Softening::Fixed(0.01);
    let disk = prepare(&uniform_disk(n, &mut rng), 0.01);
    let sphere = prepare(&uniform_sphere(n, &mut rng), 0.01);
    let plummer = prepare(&plummer(n, &mut rng), 0.01);
    table("uniform disk (2D sheet)", &disk, eps, &openings);
    table("uniform sphere", &sphere, eps, &openings);
    table("Plummer sphere", &plummer, eps, &openings);
}

/// The table for a scenario's initial particles, with its gravity softening.
fn scenario_table(
    file: &std::path::Path,
    sets: &[String],
    openings: &[Opening],
) -> Result<(), String> {
    let s = nebula::scenario::load(file, sets).map_err(|e| e.to_string())?;
    let gravity = s.gravity.clone().unwrap_or_default();
    let name = format!("{} (initial particles)", s.name);
    fn run<V: Vector>(
        s: &nebula::scenario::Scenario,
        name: &str,
        soft: Softening,
        openings: &[Opening],
    ) -> Result<(), String> {
        let ps = nebula::scenario::init::particles::<V>(s).map_err(|e| e.to_string())?;
        let x: Vec<V> = ps.iter().map(|p| p.x).collect();
        let m: Vec<f64> = ps.iter().map(|p| p.m).collect();
        let h: Vec<f64> = ps.iter().map(|p| p.h).collect();
        table(name, &prepare_with(&x, &m, &h), soft, openings);
        Ok(())
    }
    match s.dimension {
        2 => run::<DVec2>(&s, &name, gravity.softening, openings),
        3 => run::<DVec3>(&s, &name, gravity.softening, openings),
        d => Err(format!("gravity is measured in 2D and 3D, not {d}D")),
    }
}
