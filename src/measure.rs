//! Structural measurements of 2D snapshots, for problems without an exact solution: how
//! circular a flow stayed, how strong its azimuthal modes are, how dense its centre is.
//! Each is taken at every snapshot and written to `measurements.csv` and `summary.json`.

use crate::dim::Vector;
use crate::io::snapshot::Row;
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
}
