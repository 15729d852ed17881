//! Structural measurements of 2D snapshots, for problems without an exact solution: how
//! circular a flow stayed, how strong its azimuthal modes are, how dense its centre is.
//! Each is taken at every snapshot and written to `measurements.csv` and `summary.json`.

use crate::dim::Vector;
use crate::expression::Expression;
use crate::io::snapshot::Row;
use crate::problem::{MAX_BINS, Path, Problem, ordered, positive};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Measure {
    /// Departure from circular symmetry about `centre`: `rings` rings of equal width out to
    /// `radius`, each cut into `sectors` equal angular sectors; in each ring, the mean particle
    /// density of every sector, and the ring's spread `(max - min) / mean` and relative rms
    /// over the sectors. Rings with a sector of fewer than `min_particles` are skipped.
    Isotropy {
        centre: (f64, f64),
        radius: f64,
        rings: usize,
        sectors: usize,
        #[serde(default = "default_min_particles")]
        min_particles: usize,
    },
    /// Azimuthal Fourier amplitudes of the mass in the annulus `r_min <= r < r_max`:
    /// `A_m = |sum_j m_j exp(-i m phi_j)| / sum_j m_j`, `m = 1..=m_max`.
    Modes {
        centre: (f64, f64),
        r_min: f64,
        r_max: f64,
        m_max: u32,
    },
    /// The peak particle density, and the mean particle density within `radius` of `centre`.
    Central { centre: (f64, f64), radius: f64 },
    /// A radial profile against an exact one: `L1 = sum_i |q_i - exact(r_i, t)| / N` over the
    /// `N` particles with `r_i < r_max` about `centre`, `exact` an expression of `r` and `t`
    /// ([`crate::expression`]). With `front`, also the outer edge of the region where
    /// the profile (in bins of `r_max / 200`) reaches `front`: a shock's radius.
    Radial {
        centre: (f64, f64),
        quantity: RadialQuantity,
        exact: String,
        r_max: f64,
        #[serde(default)]
        front: Option<f64>,
    },
}

/// What a [`Measure::Radial`] compares.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq)]
pub enum RadialQuantity {
    Density,
    Pressure,
    InternalEnergy,
    /// `v_phi = (x v_y - y v_x) / r` about the centre.
    AzimuthalVelocity,
    /// `v_r = (x v_x + y v_y) / r` about the centre.
    RadialVelocity,
}

impl RadialQuantity {
    fn name(self) -> &'static str {
        match self {
            RadialQuantity::Density => "density",
            RadialQuantity::Pressure => "pressure",
            RadialQuantity::InternalEnergy => "u",
            RadialQuantity::AzimuthalVelocity => "v_phi",
            RadialQuantity::RadialVelocity => "v_r",
        }
    }

    fn of<V: Vector>(self, r: &Row<V>, c: (f64, f64)) -> (f64, f64) {
        let (dx, dy) = (r.x.get(0) - c.0, r.x.get(1) - c.1);
        let rad = (dx * dx + dy * dy).sqrt();
        let (vx, vy) = (r.v.get(0), r.v.get(1));
        let q = match self {
            RadialQuantity::Density => r.rho,
            RadialQuantity::Pressure => r.p,
            RadialQuantity::InternalEnergy => r.u,
            RadialQuantity::AzimuthalVelocity if rad > 0.0 => (dx * vy - dy * vx) / rad,
            RadialQuantity::RadialVelocity if rad > 0.0 => (dx * vx + dy * vy) / rad,
            _ => 0.0,
        };
        (rad, q)
    }
}

/// The exact profile of a [`Measure::Radial`], an expression of `r` (slot 0) and `t` (1).
pub fn radial_exact(text: &str) -> Result<Expression, String> {
    Expression::parse(text, &|n| match n {
        "r" => Some(0),
        "t" => Some(1),
        _ => None,
    })
    .map_err(|e| {
        let shown = crate::expression::clipped(text);
        format!("cannot read the expression \"{shown}\" (of r and t): {e}")
    })
}

/// The L1 error of a radial profile and, with `front`, the outer edge where it reaches it.
fn radial<V: Vector>(
    rows: &[Row<V>],
    centre: (f64, f64),
    quantity: RadialQuantity,
    exact: &Expression,
    r_max: f64,
    front: Option<f64>,
    t: f64,
) -> Vec<(String, f64)> {
    const BINS: usize = 200;
    let (mut error, mut n) = (0.0, 0usize);
    let mut sum = [0.0; BINS];
    let mut count = [0usize; BINS];
    for r in rows {
        let (rad, q) = quantity.of(r, centre);
        if rad >= r_max {
            continue;
        }
        error += (q - exact.eval(&[rad, t])).abs();
        n += 1;
        let k = ((rad / r_max * BINS as f64) as usize).min(BINS - 1);
        sum[k] += q;
        count[k] += 1;
    }
    let name = quantity.name();
    let mut values = vec![
        (format!("L1_{name}"), error / n.max(1) as f64),
        (format!("L1_{name}_particles"), n as f64),
    ];
    if let Some(level) = front {
        let edge = (0..BINS)
            .rev()
            .find(|&k| count[k] > 0 && sum[k] / count[k] as f64 >= level)
            .map_or(0.0, |k| (k + 1) as f64 * r_max / BINS as f64);
        values.push((format!("{name}_front_radius"), edge));
    }
    values
}

fn default_min_particles() -> usize {
    20
}

/// One ring of an isotropy measurement.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct Ring {
    pub r_in: f64,
    pub r_out: f64,
    pub mean: f64,
    /// `(max - min) / mean` over the sectors.
    pub spread: f64,
    /// rms over the sectors, relative to the mean.
    pub rms: f64,
}

/// A measurement's named values at one time, and the isotropy rings when there are some.
#[derive(Serialize, Clone, Debug, PartialEq)]
pub struct Record {
    pub t: f64,
    pub values: Vec<(String, f64)>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub rings: Vec<Ring>,
}

fn polar<V: Vector>(r: &Row<V>, c: (f64, f64)) -> (f64, f64) {
    let (dx, dy) = (r.x.get(0) - c.0, r.x.get(1) - c.1);
    ((dx * dx + dy * dy).sqrt(), dy.atan2(dx))
}

/// The isotropy rings of `rows`.
pub fn rings<V: Vector>(
    rows: &[Row<V>],
    centre: (f64, f64),
    radius: f64,
    rings: usize,
    sectors: usize,
    min_particles: usize,
) -> Vec<Ring> {
    let mut sum = vec![0.0; rings * sectors];
    let mut count = vec![0usize; rings * sectors];
    for r in rows {
        let (rad, phi) = polar(r, centre);
        if rad >= radius {
            continue;
        }
        let k = ((rad / radius * rings as f64) as usize).min(rings - 1);
        let s = (((phi + PI) / (2.0 * PI) * sectors as f64) as usize).min(sectors - 1);
        sum[k * sectors + s] += r.rho;
        count[k * sectors + s] += 1;
    }
    (0..rings)
        .filter(|k| (0..sectors).all(|s| count[k * sectors + s] >= min_particles.max(1)))
        .map(|k| {
            let means: Vec<f64> = (0..sectors)
                .map(|s| sum[k * sectors + s] / count[k * sectors + s] as f64)
                .collect();
            let mean = means.iter().sum::<f64>() / sectors as f64;
            let (lo, hi) = means
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), &m| (a.min(m), b.max(m)));
            let var = means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / sectors as f64;
            Ring {
                r_in: radius * k as f64 / rings as f64,
                r_out: radius * (k + 1) as f64 / rings as f64,
                mean,
                spread: (hi - lo) / mean,
                rms: var.sqrt() / mean,
            }
        })
        .collect()
}

/// `A_1..A_m_max` of the mass in the annulus.
pub fn modes<V: Vector>(
    rows: &[Row<V>],
    centre: (f64, f64),
    r_min: f64,
    r_max: f64,
    m_max: u32,
) -> Vec<f64> {
    let mut re = vec![0.0; m_max as usize];
    let mut im = vec![0.0; m_max as usize];
    let mut mass = 0.0;
    for r in rows {
        let (rad, phi) = polar(r, centre);
        if !(r_min..r_max).contains(&rad) {
            continue;
        }
        mass += r.m;
        for m in 1..=m_max as usize {
            re[m - 1] += r.m * (m as f64 * phi).cos();
            im[m - 1] -= r.m * (m as f64 * phi).sin();
        }
    }
    re.iter()
        .zip(&im)
        .map(|(a, b)| {
            if mass > 0.0 {
                (a * a + b * b).sqrt() / mass
            } else {
                0.0
            }
        })
        .collect()
}

impl Measure {
    pub fn take<V: Vector>(&self, rows: &[Row<V>], t: f64) -> Record {
        match *self {
            Measure::Radial {
                centre,
                quantity,
                ref exact,
                r_max,
                front,
            } => Record {
                t,
                // Validated when the scenario was read.
                values: radial_exact(exact).map_or_else(
                    |_| Vec::new(),
                    |e| radial(rows, centre, quantity, &e, r_max, front, t),
                ),
                rings: Vec::new(),
            },
            Measure::Isotropy {
                centre,
                radius,
                rings: n,
                sectors,
                min_particles,
            } => {
                let rs = rings(rows, centre, radius, n, sectors, min_particles);
                let worst = rs.iter().fold((0.0f64, 0.0f64, f64::NAN), |w, r| {
                    if r.spread > w.0 {
                        (r.spread, r.rms, 0.5 * (r.r_in + r.r_out))
                    } else {
                        w
                    }
                });
                let worst_rms = rs.iter().map(|r| r.rms).fold(0.0, f64::max);
                Record {
                    t,
                    values: vec![
                        ("worst_spread".into(), worst.0),
                        ("worst_spread_radius".into(), worst.2),
                        ("worst_rms".into(), worst_rms),
                        ("rings_measured".into(), rs.len() as f64),
                    ],
                    rings: rs,
                }
            }
            Measure::Modes {
                centre,
                r_min,
                r_max,
                m_max,
            } => Record {
                t,
                values: modes(rows, centre, r_min, r_max, m_max)
                    .into_iter()
                    .enumerate()
                    .map(|(k, a)| (format!("A{}", k + 1), a))
                    .collect(),
                rings: Vec::new(),
            },
            Measure::Central { centre, radius } => {
                let peak = rows.iter().map(|r| r.rho).fold(0.0, f64::max);
                let inner: Vec<f64> = rows
                    .iter()
                    .filter(|r| polar(r, centre).0 < radius)
                    .map(|r| r.rho)
                    .collect();
                let mean = if inner.is_empty() {
                    0.0
                } else {
                    inner.iter().sum::<f64>() / inner.len() as f64
                };
                Record {
                    t,
                    values: vec![
                        ("peak_density".into(), peak),
                        ("central_density".into(), mean),
                        ("central_particles".into(), inner.len() as f64),
                    ],
                    rings: Vec::new(),
                }
            }
        }
    }
}

/// Most modes a `Modes` measurement may ask for.
const MAX_MODES: u32 = 1000;
impl Measure {
    /// What is wrong with the measurement at `at`: positive radii, ordered ranges, bin and
    /// mode counts in range, an exact profile that parses.
    pub fn problems(&self, at: &Path, out: &mut Vec<Problem>) {
        match *self {
            Measure::Isotropy {
                radius,
                rings,
                sectors,
                ..
            } => {
                positive(out, at.field("radius"), "radius", radius);
                if rings == 0 || sectors == 0 || rings.saturating_mul(sectors) > MAX_BINS {
                    out.push(Problem {
                        path: at.clone(),
                        message: format!(
                            "rings and sectors must be at least 1, rings x sectors at most {MAX_BINS}, got {rings} x {sectors}"
                        ),
                    });
                }
            }
            Measure::Modes {
                r_min,
                r_max,
                m_max,
                ..
            } => {
                ordered(out, at.clone(), "(r_min, r_max)", (r_min, r_max));
                if !(1..=MAX_MODES).contains(&m_max) {
                    out.push(Problem {
                        path: at.field("m_max"),
                        message: format!("m_max must be in 1..={MAX_MODES}, got {m_max}"),
                    });
                }
            }
            Measure::Central { radius, .. } => positive(out, at.field("radius"), "radius", radius),
            Measure::Radial {
                ref exact, r_max, ..
            } => {
                positive(out, at.field("r_max"), "r_max", r_max);
                if let Err(e) = radial_exact(exact) {
                    out.push(Problem {
                        path: at.field("exact"),
                        message: e,
                    });
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    fn row(x: DVec2, rho: f64) -> Row<DVec2> {
        Row {
            id: 0,
            x,
            v: DVec2::ZERO,
            m: 1.0,
            h: 0.01,
            rho,
            p: 0.0,
            u: 0.0,
        }
    }

    /// Particles on circles, density `f(r, phi)`.
    fn polar_rows(f: impl Fn(f64, f64) -> f64) -> Vec<Row<DVec2>> {
        let mut out = Vec::new();
        for i in 0..50 {
            let r = (i as f64 + 0.5) / 50.0;
            for k in 0..640 {
                let phi = -PI + (k as f64 + 0.5) * 2.0 * PI / 640.0;
                out.push(row(DVec2::new(r * phi.cos(), r * phi.sin()), f(r, phi)));
            }
        }
        out
    }

    #[test]
    fn a_circular_profile_has_no_spread_and_a_mode_shows_its_amplitude() {
        let round = polar_rows(|r, _| 1.0 + r * r);
        for ring in rings(&round, (0.0, 0.0), 1.0, 10, 16, 20) {
            assert!(ring.spread < 1e-12 && ring.rms < 1e-12, "{ring:?}");
        }
        // Density 1 + 0.1 cos(2 phi): a sector of width pi/8 averages cos(2 phi) down by
        // sinc(pi/8), and the sector centres reach cos(2 phi) = +-cos(pi/8).
        let m2 = polar_rows(|_, phi| 1.0 + 0.1 * (2.0 * phi).cos());
        let rs = rings(&m2, (0.0, 0.0), 1.0, 10, 16, 20);
        assert_eq!(rs.len(), 10);
        let sinc = (PI / 8.0).sin() / (PI / 8.0);
        for ring in &rs {
            let spread = 0.2 * (PI / 8.0).cos() * sinc;
            assert!((ring.spread - spread).abs() < 1e-3, "{ring:?}");
            assert!(
                (ring.rms - 0.1 / 2f64.sqrt() * sinc).abs() < 1e-3,
                "{ring:?}"
            );
        }
        // Masses 1 + 0.2 cos(2 phi) give A_2 = 0.1 and nothing else.
        let mut weighted = polar_rows(|_, _| 1.0);
        for r in &mut weighted {
            r.m = 1.0 + 0.2 * (2.0 * r.x.y.atan2(r.x.x)).cos();
        }
        let a = modes(&weighted, (0.0, 0.0), 0.2, 0.9, 4);
        assert!((a[1] - 0.1).abs() < 1e-9, "{a:?}");
        assert!(a[0] < 1e-12 && a[2] < 1e-12 && a[3] < 1e-12, "{a:?}");
    }

    #[test]
    fn a_radial_profile_is_measured_against_its_exact_form() {
        // Density 16 inside r = 0.3, 4 outside: the exact Noh profile at t = 0.9 in 2D.
        let rows = polar_rows(|r, _| if r < 0.3 { 16.0 } else { 1.0 + 0.9 / r });
        let exact = radial_exact("if(r < t/3, 16, 1 + t/r)").unwrap();
        let v = radial(
            &rows,
            (0.0, 0.0),
            RadialQuantity::Density,
            &exact,
            0.8,
            Some(10.0),
            0.9,
        );
        assert_eq!(v[0].0, "L1_density");
        assert!(v[0].1 < 1e-12, "{v:?}");
        assert_eq!(v[1].1, 40.0 * 640.0);
        assert_eq!(v[2].0, "density_front_radius");
        // The last ring inside is at 0.29, the first outside at 0.31.
        assert!((0.29..=0.31).contains(&v[2].1), "{v:?}");
        // Off by 1 everywhere: L1 = 1.
        let off = radial_exact("if(r < t/3, 17, 2 + t/r)").unwrap();
        let w = radial(
            &rows,
            (0.0, 0.0),
            RadialQuantity::Density,
            &off,
            0.8,
            None,
            0.9,
        );
        assert!((w[0].1 - 1.0).abs() < 1e-12 && w.len() == 2);
        // A solid-body rotation has v_phi = omega r.
        let mut spin = polar_rows(|_, _| 1.0);
        for r in &mut spin {
            r.v = DVec2::new(-r.x.y, r.x.x) * 2.0;
        }
        let vphi = radial_exact("2*r").unwrap();
        let a = radial(
            &spin,
            (0.0, 0.0),
            RadialQuantity::AzimuthalVelocity,
            &vphi,
            1.0,
            None,
            0.0,
        );
        assert!(a[0].1 < 1e-14, "{a:?}");
        assert!(
            radial_exact("q * r")
                .unwrap_err()
                .contains("unknown name `q`")
        );
    }
}
