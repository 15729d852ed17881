//! The numerical-stability stress cases, run by `tests/stress.rs` at CI sizes and at full
//! size (its ignored `full_size` test, behind `benches/stress.sh`).
//!
//! Every case runs to its end (or to a clean, named stop where the physics ends), and returns
//! what it measured with the bound each figure must meet. Energy is measured by the run's own
//! drift (`|E - E0|` over the size of the energy terms); momentum by `|P - P0| / sum m |v|`.

use glam::{DVec2, DVec3};
use nebula::components::ParticleInit;
use nebula::dim::{DVec1, Vector};
use nebula::exact::Riemann;
use nebula::io::snapshot::Row;
use nebula::run::{ProgressMode, Report, RunError, RunOptions, Simulation};
use nebula::scenario::{self, Primitive, Scenario, init};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

/// How big a case is run.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Size {
    /// Seconds each, for the test suite.
    Ci,
    /// The resolution a paper would show.
    Full,
}

impl Size {
    fn pick<T>(self, ci: T, full: T) -> T {
        match self {
            Size::Ci => ci,
            Size::Full => full,
        }
    }
}

/// One figure of a case and the bound it must stay within.
#[derive(Clone, Debug)]
pub struct Figure {
    pub what: &'static str,
    pub value: f64,
    pub bound: f64,
}

impl Figure {
    pub fn holds(&self) -> bool {
        self.value <= self.bound
    }
}

/// What a case measured.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub name: &'static str,
    pub particles: usize,
    pub steps: u64,
    pub wall_seconds: f64,
    /// `completed`, or the named stop.
    pub status: String,
    /// Whether the run ended as the case expects (completion, or its named clean stop).
    pub ended_as_expected: bool,
    pub min_rho: f64,
    pub min_u: f64,
    pub all_finite: bool,
    /// The guards that acted, as the report counts them.
    pub guards: String,
    /// Whether the case ran individual time steps (the default integrator).
    pub block_steps: bool,
    pub figures: Vec<Figure>,
}

impl Outcome {
    /// Every way the case can fail, as messages (empty: it passed).
    pub fn failures(&self) -> Vec<String> {
        let mut out = Vec::new();
        if !self.ended_as_expected {
            out.push(format!("ended as `{}`", self.status));
        }
        if !self.all_finite {
            out.push("a non-finite value in the final state".into());
        }
        if !(self.min_rho > 0.0 && self.min_u >= 0.0) {
            out.push(format!(
                "min rho {:e}, min u {:e}",
                self.min_rho, self.min_u
            ));
        }
        for f in &self.figures {
            if !f.holds() {
                out.push(format!(
                    "{} = {:.3e} above its bound {:.1e}",
                    f.what, f.value, f.bound
                ));
            }
        }
        out
    }

    /// A row of the stress table.
    pub fn row(&self) -> String {
        let figures: Vec<String> = self
            .figures
            .iter()
            .map(|f| format!("{} {:.2e} (<= {:.1e})", f.what, f.value, f.bound))
            .collect();
        format!(
            "| {} | {} | {} | {:.2} | {} | {:.2e} | {:.2e} | {} | {} |",
            self.name,
            self.particles,
            self.steps,
            self.wall_seconds,
            self.status,
            self.min_rho,
            self.min_u,
            figures.join("; "),
            self.guards
        )
    }
}

pub const TABLE_HEADER: &str = "| case | N | steps | wall s | end | min rho | min u | figures (bound) | guards |\n|---|---|---|---|---|---|---|---|---|";

/// A case: runs at a size and says what it measured.
pub type Case = fn(Size) -> Outcome;

/// Every case, by name.
pub const CASES: &[(&str, Case)] = &[
    ("toro1", toro::<0>),
    ("toro2", toro::<1>),
    ("toro3", toro::<2>),
    ("toro4", toro::<3>),
    ("toro5", toro::<4>),
    ("mach_shock", mach_shock),
    ("vacuum_123", vacuum_123),
    ("colliding_slabs", colliding_slabs),
    ("sedov_2d", sedov_2d),
    ("sedov_2d_e1000", sedov_2d_e1000),
    ("sedov_3d", sedov_3d),
    ("noh_2d", noh_2d),
    ("random_velocities", random_velocities),
    ("wall_flow", wall_flow),
    ("cold_collapse", cold_collapse),
    ("plummer", plummer),
];

fn parse(text: &str, sets: &[String]) -> Scenario {
    scenario::parse(Path::new("stress.ron"), text, sets).unwrap_or_else(|e| panic!("{e}"))
}

fn shipped(name: &str, sets: &[String]) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    scenario::load(&path, sets).unwrap_or_else(|e| panic!("{e}"))
}

/// The momentum drift of individual time steps: the two ends of a pair in different bins
/// kick over different steps (as in Gadget-2, SWIFT and Phantom). At most 1.5e-3 measured on
/// these cases (Toro 3 and 4 at CI size), where a global step keeps it to round-off.
const BLOCK_MOMENTUM: f64 = 5e-3;

/// The energy and momentum drifts within `energy` and `momentum`, the latter a global step's
/// bound, [`BLOCK_MOMENTUM`] under block steps.
fn drift_figures(report: &Report, block_steps: bool, energy: f64, momentum: f64) -> Vec<Figure> {
    let (what, momentum) = if block_steps {
        ("momentum drift (block steps)", momentum.max(BLOCK_MOMENTUM))
    } else {
        ("momentum drift", momentum)
    };
    vec![
        Figure {
            what: "energy drift",
            value: report.drift.energy,
            bound: energy,
        },
        Figure {
            what,
            value: report.drift.momentum,
            bound: momentum,
        },
    ]
}

/// [`drift_figures`] of a tree-gravity run: its multipoles are not pairwise symmetric, so
/// momentum is kept to the force-error level, 1e-3.
fn tree_drift_figures(report: &Report, block_steps: bool, energy: f64) -> Vec<Figure> {
    let mut figures = drift_figures(report, block_steps, energy, 1e-3);
    figures[1].what = "momentum drift (tree)";
    figures
}

/// Run a world to its end; `stop` names the clean stop the case expects, if any.
fn finish<V: Vector>(
    name: &'static str,
    mut sim: Simulation<V>,
    stop: Option<&str>,
) -> (Outcome, Report, Vec<Row<V>>) {
    let opts = RunOptions {
        out: None,
        progress: ProgressMode::Quiet,
        max_steps: None,
        interrupt: None,
    };
    let block_steps = sim.scenario.integrator.is_block();
    let report = match sim.run(&opts) {
        Ok(r) => r,
        Err(RunError::Unphysical(r)) => *r,
        Err(e) => panic!("{name}: {e}"),
    };
    let rows = sim.rows();
    let status = match &report.failure {
        None => "completed".to_string(),
        Some(f) => format!("stopped: {f}"),
    };
    let ended_as_expected = match (stop, &report.failure) {
        (None, None) => true,
        (Some(what), Some(f)) => f.limit && f.what.contains(what),
        _ => false,
    };
    let g = &report.guards;
    let guards = if g.acted() {
        format!(
            "h unconverged {}, h held {}, u floor {}, rho floor {}",
            g.h_unconverged, g.h_limited, g.u_floored, g.rho_floored
        )
    } else {
        "none".into()
    };
    let outcome = Outcome {
        name,
        particles: rows.len(),
        steps: report.steps,
        wall_seconds: report.wall_seconds,
        status,
        ended_as_expected,
        min_rho: rows.iter().map(|r| r.rho).fold(f64::INFINITY, f64::min),
        min_u: rows.iter().map(|r| r.u).fold(f64::INFINITY, f64::min),
        all_finite: rows.iter().all(|r| {
            (0..V::D).all(|a| r.x.get(a).is_finite() && r.v.get(a).is_finite())
                && r.rho.is_finite()
                && r.u.is_finite()
                && r.h.is_finite()
        }),
        guards,
        block_steps,
        figures: Vec::new(),
    };
    (outcome, report, rows)
}

// ----- 1D Riemann problems -----

struct Tube {
    name: &'static str,
    gamma: f64,
    left: Primitive,
    right: Primitive,
    x0: f64,
    domain: (f64, f64),
    interval: (f64, f64),
    end_time: f64,
    /// Left particles per unit length.
    n: usize,
    /// Right spacing over left spacing; `None`: equal masses.
    spacing_ratio: Option<f64>,
}

fn prim(density: f64, velocity: f64, pressure: f64) -> Primitive {
    Primitive {
        density,
        velocity,
        pressure,
    }
}

impl Tube {
    fn scenario(&self) -> Scenario {
        let dl = 1.0 / self.n as f64;
        let dr = dl
            * self
                .spacing_ratio
                .unwrap_or(self.left.density / self.right.density);
        let state = |s: &Primitive| {
            format!(
                "(density: {:e}, velocity: [{:e}], pressure: {:e})",
                s.density, s.velocity, s.pressure
            )
        };
        let exact = |s: &Primitive| {
            format!(
                "(density: {:e}, velocity: {:e}, pressure: {:e})",
                s.density, s.velocity, s.pressure
            )
        };
        parse(
            &format!(
                "Scenario(name: \"{}\", dimension: 1, gamma: {}, end_time: {},
                 regions: [
                   (shape: Box(min: [{}], max: [{}]), spacing: {dl:e}, state: {}),
                   (shape: Box(min: [{}], max: [{}]), spacing: {dr:e}, state: {}),
                 ],
                 outputs: (snapshots: false),
                 verify: Some(Riemann(left: {}, right: {}, x0: {}, interval: ({}, {}))))",
                self.name,
                self.gamma,
                self.end_time,
                self.domain.0,
                self.x0,
                state(&self.left),
                self.x0,
                self.domain.1,
                state(&self.right),
                exact(&self.left),
                exact(&self.right),
                self.x0,
                self.interval.0,
                self.interval.1
            ),
            &[],
        )
    }

    /// Run, with the L1 density error relative to `rho_scale` bounded by `l1`, and the
    /// positions where the density first rises above `front` from the right (a right-moving
    /// shock) and from the left (a left-moving one) within `position` of the distance the
    /// exact fronts travelled.
    fn run(&self, l1: f64, fronts: &[(f64, Side)], position: f64) -> Outcome {
        self.run_keeping(l1, fronts, position).0
    }

    /// [`Tube::run`], with the final particles.
    fn run_keeping(
        &self,
        l1: f64,
        fronts: &[(f64, Side)],
        position: f64,
    ) -> (Outcome, Vec<Row<DVec1>>) {
        let s = self.scenario();
        let sim = Simulation::<DVec1>::new(s, Vec::new()).unwrap();
        let (mut out, report, rows) = finish(self.name, sim, None);
        let exact = Riemann::new(self.left, self.right, self.gamma);
        let scale = self.left.density.max(self.right.density);
        let verify = report.verify.as_ref().expect("a Riemann check");
        out.figures.push(Figure {
            what: "L1 rho / rho_max",
            value: verify.l1.rho / scale,
            bound: l1,
        });
        for &(threshold, side) in fronts {
            let measured = front(
                rows.iter().map(|r| (r.x.0, r.rho)),
                threshold,
                side,
                self.interval,
            );
            let t = self.end_time;
            let exact_front = front(
                (0..=100_000).map(|k| {
                    let x = self.interval.0
                        + (self.interval.1 - self.interval.0) * k as f64 / 100_000.0;
                    (x, exact.at(x, self.x0, t).density)
                }),
                threshold,
                side,
                self.interval,
            );
            out.figures.push(Figure {
                what: "front position error / distance",
                value: (measured - exact_front).abs() / (exact_front - self.x0).abs(),
                bound: position,
            });
        }
        out.figures
            .extend(drift_figures(&report, out.block_steps, 2e-3, 1e-12));
        (out, rows)
    }
}

#[derive(Copy, Clone, Debug)]
enum Side {
    /// The rightmost point above the threshold.
    Right,
    /// The leftmost point above the threshold.
    Left,
}

fn front(
    points: impl Iterator<Item = (f64, f64)>,
    threshold: f64,
    side: Side,
    within: (f64, f64),
) -> f64 {
    let above = points.filter(|&(x, rho)| rho > threshold && x >= within.0 && x <= within.1);
    match side {
        Side::Right => above.map(|(x, _)| x).fold(f64::NEG_INFINITY, f64::max),
        Side::Left => above.map(|(x, _)| x).fold(f64::INFINITY, f64::min),
    }
}

/// Toro's (1999) Table 4.1 tests: the states, the end time, the bound on the L1 density error,
/// the fronts measured (threshold density, side) with their bound, and the domain.
struct ToroTest {
    name: &'static str,
    left: (f64, f64, f64),
    right: (f64, f64, f64),
    end_time: f64,
    l1: f64,
    fronts: &'static [(f64, Side)],
    position: f64,
    domain: (f64, f64),
}

const TORO: [ToroTest; 5] = [
    // Sod's problem; the shock where the density steps from 0.125 up to 0.2656.
    ToroTest {
        name: "toro1",
        left: (1.0, 0.0, 1.0),
        right: (0.125, 0.0, 0.1),
        end_time: 0.25,
        l1: 0.012,
        fronts: &[(0.2, Side::Right)],
        position: 0.02,
        domain: (-1.0, 2.0),
    },
    // The 123 problem: two rarefactions and a near-vacuum (p* = 0.0019) between them.
    ToroTest {
        name: "toro2",
        left: (1.0, -2.0, 0.4),
        right: (1.0, 2.0, 0.4),
        end_time: 0.15,
        l1: 0.05,
        fronts: &[],
        position: 0.0,
        domain: (-1.0, 2.0),
    },
    // The left half of Woodward and Colella's blast: the shock into the right gas, 1 to 5.999.
    ToroTest {
        name: "toro3",
        left: (1.0, 0.0, 1000.0),
        right: (1.0, 0.0, 0.01),
        end_time: 0.012,
        l1: 0.08,
        fronts: &[(3.0, Side::Right)],
        position: 0.03,
        domain: (-1.0, 2.0),
    },
    // Its mirror, the right half.
    ToroTest {
        name: "toro4",
        left: (1.0, 0.0, 0.01),
        right: (1.0, 0.0, 100.0),
        end_time: 0.035,
        l1: 0.08,
        fronts: &[(3.0, Side::Left)],
        position: 0.03,
        domain: (-1.0, 2.0),
    },
    // Two strong shocks colliding (the paper's Fig. 1): both shocks of the result, into the
    // right gas (5.99 up to 31.0) and the left-moving one (5.99 up to 14.3).
    ToroTest {
        name: "toro5",
        left: (5.99924, 19.5975, 460.894),
        right: (5.99242, -6.19633, 46.0950),
        end_time: 0.035,
        l1: 0.06,
        fronts: &[(18.0, Side::Right), (10.0, Side::Left)],
        position: 0.05,
        domain: (-1.4, 1.5),
    },
];

fn toro<const K: usize>(size: Size) -> Outcome {
    let t = &TORO[K];
    let p = |(rho, v, p)| prim(rho, v, p);
    Tube {
        name: t.name,
        gamma: 1.4,
        left: p(t.left),
        right: p(t.right),
        x0: 0.5,
        domain: t.domain,
        interval: (0.0, 1.0),
        end_time: t.end_time,
        n: size.pick(400, 1600),
        spacing_ratio: None,
    }
    .run(t.l1, t.fronts, t.position)
}

fn mach_shock(size: Size) -> Outcome {
    // Pressure ratio 1e6 and density ratio 1000, the dense gas pushed at u = 1: the shock runs
    // into the cold gas above Mach 100. Masses differ by 100 (spacings by 10), so that the
    // thin gas still has particles to resolve the shock.
    let tube = Tube {
        name: "mach_shock",
        gamma: 1.4,
        left: prim(1.0, 1.0, 1.0),
        right: prim(1e-3, 0.0, 1e-6),
        x0: 0.5,
        domain: (-1.0, 2.0),
        interval: (0.0, 1.0),
        end_time: 0.1,
        n: size.pick(2000, 8000),
        spacing_ratio: Some(10.0),
    };
    let exact = Riemann::new(tube.left, tube.right, tube.gamma);
    let mut out = tube.run(0.05, &[(3e-3, Side::Right)], 0.05);
    let c_right = (tube.gamma * tube.right.pressure / tube.right.density).sqrt();
    let g = tube.gamma;
    let shock = c_right
        * ((g + 1.0) / (2.0 * g) * exact.star.p / tube.right.pressure + (g - 1.0) / (2.0 * g))
            .sqrt();
    out.figures.push(Figure {
        what: "100 / Mach",
        value: 100.0 * c_right / shock,
        bound: 1.0,
    });
    out
}

fn vacuum_123(size: Size) -> Outcome {
    // u = -+5 pull apart faster than 2 (c_L + c_R) / (gamma - 1) = 3.74: a true vacuum opens.
    let tube = Tube {
        name: "vacuum_123",
        gamma: 1.4,
        left: prim(1.0, -5.0, 0.4),
        right: prim(1.0, 5.0, 0.4),
        x0: 0.5,
        domain: (-1.0, 2.0),
        interval: (0.0, 1.0),
        end_time: 0.05,
        n: size.pick(400, 1600),
        spacing_ratio: None,
    };
    tube.run(0.05, &[], 0.0)
}

fn colliding_slabs(size: Size) -> Outcome {
    // Cold slabs (c = 1e-3) meeting at -+1: Mach 1000, two shocks moving out at 1/3 with
    // the strong-shock density 4 between them (gamma 5/3).
    let g = 5.0 / 3.0;
    let p = 1e-6 / g;
    let tube = Tube {
        name: "colliding_slabs",
        gamma: g,
        left: prim(1.0, 1.0, p),
        right: prim(1.0, -1.0, p),
        x0: 0.5,
        domain: (-0.5, 1.5),
        interval: (0.2, 0.8),
        end_time: 0.3,
        n: size.pick(400, 1600),
        spacing_ratio: None,
    };
    let (mut out, rows) = tube.run_keeping(0.06, &[(2.5, Side::Right), (2.5, Side::Left)], 0.05);
    // Away from the wall-heating dip at the meeting point.
    let plateau: Vec<f64> = rows
        .iter()
        .filter(|r| (0.03..0.07).contains(&(r.x.0 - 0.5).abs()))
        .map(|r| r.rho)
        .collect();
    let mean = plateau.iter().sum::<f64>() / plateau.len().max(1) as f64;
    out.figures.push(Figure {
        what: "plateau rho vs 4 (rel.)",
        value: (mean / 4.0 - 1.0).abs(),
        bound: 0.05,
    });
    out
}

// ----- Multi-dimensional problems with initial conditions made here -----

/// Cell centres of a lattice of spacing `dx` over the box `[lo, hi]^D`.
fn lattice<V: Vector>(lo: f64, hi: f64, dx: f64) -> Vec<V> {
    let n = ((hi - lo) / dx).round() as usize;
    let total = n.pow(V::D as u32);
    (0..total)
        .map(|k| {
            let mut rest = k;
            V::from_fn(|_| {
                let i = rest % n;
                rest /= n;
                lo + (i as f64 + 0.5) * dx
            })
        })
        .collect()
}

fn particles<V: Vector>(
    xs: &[V],
    dx: f64,
    rho: f64,
    u: f64,
    v: impl Fn(V) -> V,
) -> Vec<ParticleInit<V>> {
    let m = rho * dx.powi(V::D as i32);
    xs.iter()
        .enumerate()
        .map(|(k, &x)| ParticleInit {
            id: k as u64,
            x,
            v: v(x),
            m,
            u,
            h: 1.2 * dx,
        })
        .collect()
}

/// Mean density in radial bins of width `dr` about the origin: `(r_mid, rho)`.
fn radial_profile<V: Vector>(rows: &[Row<V>], dr: f64, r_max: f64) -> Vec<(f64, f64)> {
    let bins = (r_max / dr).ceil() as usize;
    let mut sum = vec![(0.0, 0usize); bins];
    for r in rows {
        let k = (r.x.norm2().sqrt() / dr) as usize;
        if k < bins {
            sum[k].0 += r.rho;
            sum[k].1 += 1;
        }
    }
    sum.iter()
        .enumerate()
        .filter(|(_, s)| s.1 > 0)
        .map(|(k, s)| ((k as f64 + 0.5) * dr, s.0 / s.1 as f64))
        .collect()
}

/// A point explosion of energy `e` in cold uniform gas (rho = 1, gamma 1.4), measured against
/// the Sedov-Taylor solution (`verify: Sedov`): the shock radius (the peak of the density
/// averaged in shells one particle spacing wide) within `bound` of the exact
/// `R = (E / (alpha rho))^(1/(D+2)) t^(2/(D+2))` (alpha = 0.9840 cylindrical, 0.8510 spherical,
/// Kamm & Timmes 2007), and the L1 of the density inside r = 0.45 within `l1`.
fn sedov<V: Vector>(name: &'static str, e: f64, size: Size, (bound, l1): (f64, f64)) -> Outcome {
    let d = V::D as f64;
    let dx = if V::D == 2 {
        size.pick(1.0 / 50.0, 1.0 / 200.0)
    } else {
        size.pick(1.0 / 16.0, 1.0 / 48.0)
    };
    let r_end: f64 = 0.3;
    let alpha = if V::D == 2 { 0.9840 } else { 0.8510 };
    let t_end = (r_end.powf(d + 2.0) * alpha / e).sqrt();
    let s = parse(
        &format!(
            "Scenario(name: \"{name}\", dimension: {}, gamma: 1.4, end_time: {t_end:e},
             regions: [(shape: Box(min: [{lo}], max: [{hi}]), spacing: {dx}, state: (density: 1.0,
                        velocity: [{zero}], pressure: 1e-6))],
             outputs: (snapshots: false),
             verify: Some(Sedov(energy: {e:e}, density: 1.0, centre: [{zero}],
                                interval: (0.0, 0.45), bins: {shells})))",
            V::D,
            shells = (0.45_f64 / dx).round(),
            lo = vec!["-0.5"; V::D].join(", "),
            hi = vec!["0.5"; V::D].join(", "),
            zero = vec!["0.0"; V::D].join(", "),
        ),
        &[],
    );
    let mut ps = init::particles::<V>(&s).expect("the case builds");
    // The 2^D particles nearest the centre share the energy.
    let near: Vec<usize> = (0..ps.len())
        .filter(|&k| (0..V::D).all(|a| ps[k].x.get(a).abs() < dx))
        .collect();
    for &k in &near {
        ps[k].u += e / (near.len() as f64 * ps[k].m);
    }
    let sim = Simulation::<V>::with_particles(s, &ps, Vec::new()).unwrap();
    let (mut out, report, _) = finish(name, sim, None);
    let verify = report.verify.as_ref().expect("a Sedov check");
    let shock = verify.shock.expect("a shock radius");
    assert!(
        (shock.exact / r_end - 1.0).abs() < 1e-3,
        "{name}: {shock:?}"
    );
    out.figures.push(Figure {
        what: "R_peak vs Sedov (rel.)",
        value: (shock.measured / shock.exact - 1.0).abs(),
        bound,
    });
    out.figures.push(Figure {
        what: "L1 rho (r < 0.45)",
        value: verify.l1.rho,
        bound: l1,
    });
    out.figures
        .extend(drift_figures(&report, out.block_steps, 1e-2, 1e-10));
    out
}

fn sedov_2d(size: Size) -> Outcome {
    sedov::<DVec2>("sedov_2d", 1.0, size, (0.1, 0.8))
}

fn sedov_2d_e1000(size: Size) -> Outcome {
    // Same radius at the end, 1000 times the energy: the similarity scaling t ~ E^(-1/2).
    sedov::<DVec2>("sedov_2d_e1000", 1e3, size, (0.1, 0.8))
}

fn sedov_3d(size: Size) -> Outcome {
    sedov::<DVec3>("sedov_3d", 1.0, size, (0.15, 0.6))
}

fn noh_2d(size: Size) -> Outcome {
    // Cold gas (u = 1e-6, gamma 5/3) falling in at unit speed; the accretion shock moves out
    // at 1/3 leaving rho = 16 behind it (Noh 1987), with the pre-shock rho = 1 + t / r.
    let dx = size.pick(0.025, 0.01);
    let t = 0.6;
    let s = parse(
        &format!(
            "Scenario(name: \"noh_2d\", dimension: 2, gamma: {g}, end_time: {t},
             regions: [(shape: Box(min: [-1.0, -1.0], max: [1.0, 1.0]), spacing: {dx},
                        state: (density: 1.0, velocity: [0.0, 0.0], pressure: {p:e}))],
             outputs: (snapshots: false))",
            g = 5.0 / 3.0,
            p = 2.0 / 3.0 * 1e-6,
        ),
        &[],
    );
    let xs: Vec<DVec2> = lattice(-1.0, 1.0, dx);
    let ps = particles(&xs, dx, 1.0, 1e-6, |x: DVec2| -x.normalize_or_zero());
    let sim = Simulation::<DVec2>::with_particles(s, &ps, Vec::new()).unwrap();
    let (mut out, report, rows) = finish("noh_2d", sim, None);
    let profile = radial_profile(&rows, dx, 0.4);
    let plateau: Vec<f64> = profile
        .iter()
        .filter(|(r, _)| (0.08..0.16).contains(r))
        .map(|p| p.1)
        .collect();
    let mean = plateau.iter().sum::<f64>() / plateau.len().max(1) as f64;
    let shock = profile
        .iter()
        .filter(|p| p.1 > 10.0)
        .map(|p| p.0)
        .fold(0.0, f64::max);
    out.figures.push(Figure {
        what: "plateau rho vs 16 (rel.)",
        value: (mean / 16.0 - 1.0).abs(),
        bound: 0.15,
    });
    out.figures.push(Figure {
        what: "R_shock vs t/3 (rel.)",
        value: (shock / (t / 3.0) - 1.0).abs(),
        bound: 0.15,
    });
    out.figures
        .extend(drift_figures(&report, out.block_steps, 2e-2, 1e-10));
    out
}

fn random_velocities(size: Size) -> Outcome {
    // A periodic box of cold gas (c = 0.04) stirred with random velocities of order 1: all the
    // energy starts kinetic and shocks turn it into heat.
    let dx = size.pick(1.0 / 32.0, 1.0 / 100.0);
    let s = parse(
        &format!(
            "Scenario(name: \"random_velocities\", dimension: 2, gamma: {g}, end_time: 0.5,
             regions: [(shape: Box(min: [0.0, 0.0], max: [1.0, 1.0]), spacing: {dx},
                        state: (density: 1.0, velocity: [0.0, 0.0], pressure: 1e-3))],
             boundaries: (x: Periodic(min: 0.0, max: 1.0), y: Periodic(min: 0.0, max: 1.0)),
             outputs: (snapshots: false))",
            g = 5.0 / 3.0
        ),
        &[],
    );
    let mut ps = init::particles::<DVec2>(&s).expect("the case builds");
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for p in &mut ps {
        p.v = DVec2::new(
            rng.random::<f64>() * 2.0 - 1.0,
            rng.random::<f64>() * 2.0 - 1.0,
        );
    }
    let mean = ps.iter().map(|p| p.v).sum::<DVec2>() / ps.len() as f64;
    for p in &mut ps {
        p.v -= mean;
    }
    let sim = Simulation::<DVec2>::with_particles(s, &ps, Vec::new()).unwrap();
    let (mut out, report, _) = finish("random_velocities", sim, None);
    // Measured 2.5e-3: the RK2 error of strong shocks heating cold gas.
    out.figures
        .extend(drift_figures(&report, out.block_steps, 5e-3, 1e-12));
    out
}

fn wall_flow(size: Size) -> Outcome {
    // Gas streaming away from the x = 0 wall at Mach 85: the wall side empties at once.
    let sets: Vec<String> = [
        format!("regions.0.spacing={}", size.pick(0.02, 0.005)),
        "regions.0.state.velocity=[100,0]".into(),
        "end_time=0.02".into(),
        "outputs.every=null".into(),
        "outputs.maps=[]".into(),
        "outputs.snapshots=false".into(),
        "verify=null".into(),
    ]
    .into();
    let sim = Simulation::<DVec2>::new(shipped("vacuum_rows.ron", &sets), Vec::new()).unwrap();
    let (mut out, report, _) = finish("wall_flow", sim, None);
    // The wall takes momentum: only energy is conserved.
    out.figures.push(Figure {
        what: "energy drift",
        value: report.drift.energy,
        bound: 1e-3,
    });
    out
}

fn cold_collapse(size: Size) -> Outcome {
    // A cold uniform sphere (rho = 1, R = 1, G = 1) falls in: rho(t) stays uniform and reaches
    // 30 at t = (beta + sin beta cos beta) 2 t_ff / pi with cos^2 beta = 30^(-1/3), 0.9137 t_ff,
    // t_ff = sqrt(3 pi / 32). The collapse guard stops it there.
    let dx = size.pick(0.1, 0.04);
    let s = parse(
        &format!(
            "Scenario(name: \"cold_collapse\", dimension: 3, gamma: 1.6666666666666667, end_time: 1.0,
             regions: [(shape: Ball(centre: [0.0, 0.0, 0.0], radius: 1.0), spacing: {dx},
                        lattice: StaggeredRandom(fraction: 0.25, seed: 5),
                        state: (density: 1.0, velocity: [0.0, 0.0, 0.0], pressure: 1e-6))],
             gravity: Some((constant: 1.0)),
             collapse: (max_density: Some(30.0)),
             outputs: (snapshots: false))"
        ),
        &[],
    );
    let sim = Simulation::<DVec3>::new(s, Vec::new()).unwrap();
    let (mut out, report, _) = finish("cold_collapse", sim, Some("density"));
    let t_ff = (3.0 * std::f64::consts::PI / 32.0).sqrt();
    let beta = (30f64.powf(-1.0 / 3.0)).sqrt().acos();
    let t_exact = (beta + beta.sin() * beta.cos()) * 2.0 / std::f64::consts::PI * t_ff;
    let t_stop = report.failure.as_ref().map_or(f64::NAN, |f| f.time);
    out.figures.push(Figure {
        what: "t_stop vs t(rho = 30) (rel.)",
        value: (t_stop / t_exact - 1.0).abs(),
        bound: 0.05,
    });
    out.figures
        .extend(tree_drift_figures(&report, out.block_steps, 1e-2));
    out
}

fn plummer(size: Size) -> Outcome {
    // A gas Plummer sphere (M = a = G = 1) in hydrostatic equilibrium: the n = 5 polytrope,
    // p = K rho^(6/5) with 6 K rho0^(1/5) = G M / a, here with gamma = 5/3 (stable) and
    // t_dyn = sqrt(a^3 / G M) = 1. Radii from the inverted mass profile, truncated at 95% of
    // the mass (r = 6.0), directions at random.
    let n = size.pick(1000, 20000);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let rho0 = 3.0 / (4.0 * std::f64::consts::PI);
    let k = 1.0 / (6.0 * rho0.powf(0.2));
    let (g, keep) = (5.0 / 3.0, 0.95);
    let ps: Vec<ParticleInit<DVec3>> = (0..n)
        .map(|id| {
            let q: f64 = keep * rng.random::<f64>();
            let r = 1.0 / (q.powf(-2.0 / 3.0) - 1.0).sqrt();
            let z: f64 = 2.0 * rng.random::<f64>() - 1.0;
            let phi: f64 = 2.0 * std::f64::consts::PI * rng.random::<f64>();
            let s = (1.0 - z * z).sqrt();
            let rho = rho0 * (1.0 + r * r).powf(-2.5);
            ParticleInit {
                id: id as u64,
                x: r * DVec3::new(s * phi.cos(), s * phi.sin(), z),
                v: DVec3::ZERO,
                m: keep / n as f64,
                u: k * rho.powf(0.2) / (g - 1.0),
                h: 1.2 * (keep / n as f64 / rho).cbrt(),
            }
        })
        .collect();
    let s = parse(
        &format!(
            "Scenario(name: \"plummer\", dimension: 3, gamma: {g}, end_time: 10.0,
             regions: [(shape: Ball(centre: [0.0, 0.0, 0.0], radius: 1.0), spacing: 0.1,
                        state: (density: 1.0, velocity: [0.0, 0.0, 0.0], pressure: 1.0))],
             gravity: Some((constant: 1.0)),
             outputs: (snapshots: false))"
        ),
        &[],
    );
    let half_mass = |rows: &mut Vec<f64>| {
        rows.sort_by(f64::total_cmp);
        rows[rows.len() / 2]
    };
    let mut r0: Vec<f64> = ps.iter().map(|p| p.x.length()).collect();
    let r_half_0 = half_mass(&mut r0);
    let sim = Simulation::<DVec3>::with_particles(s, &ps, Vec::new()).unwrap();
    let (mut out, report, rows) = finish("plummer", sim, None);
    let mut r1: Vec<f64> = rows.iter().map(|r| r.x.length()).collect();
    let r_half_1 = half_mass(&mut r1);
    out.figures.push(Figure {
        what: "r_half(10 t_dyn) vs r_half(0) (rel.)",
        value: (r_half_1 / r_half_0 - 1.0).abs(),
        bound: 0.1,
    });
    out.figures
        .extend(tree_drift_figures(&report, out.block_steps, 2e-2));
    out
}
