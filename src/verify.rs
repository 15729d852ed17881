//! Measuring a run against the exact solution its scenario names.

use crate::dim::Vector;
use crate::exact::{Riemann, VacuumFan};
use crate::io::snapshot::Row;
use crate::scenario::{Primitive, Scenario, Verify};

/// L1 errors, `mean |numerical - exact|`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct L1 {
    pub rho: f64,
    pub v: f64,
    pub p: f64,
    pub u: f64,
}

/// Where the rarefaction head is: the first place, from the left, where the y-averaged
/// density has fallen by `drop` below the undisturbed gas.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Head {
    pub drop: f64,
    pub measured: f64,
    /// Where the exact solution has fallen by `drop`.
    pub exact: f64,
    /// The exact head (the fan's kink), `x0 - c0 t`.
    pub exact_kink: f64,
}

#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct VerifyReport {
    pub solution: &'static str,
    pub interval: (f64, f64),
    /// Particles in the interval.
    pub particles: usize,
    #[serde(rename = "L1")]
    pub l1: L1,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub head: Option<Head>,
    /// RMS relative departure of the particles' densities from the y-averaged profile in the
    /// flatness band: how one-dimensional the flow stayed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub y_spread: Option<f64>,
}

/// An exact solution in `x` and `t`.
#[derive(Copy, Clone, Debug)]
pub enum Exact {
    Riemann { solution: Riemann, x0: f64 },
    VacuumFan(VacuumFan),
}

impl Exact {
    pub fn at(&self, x: f64, t: f64) -> Primitive {
        match self {
            Exact::Riemann { solution, x0 } => solution.at(x, *x0, t),
            Exact::VacuumFan(f) => f.at(x, t),
        }
    }
}

/// What to measure and how.
#[derive(Copy, Clone, Debug)]
pub struct Check {
    pub exact: Exact,
    pub interval: (f64, f64),
    pub gamma: f64,
    /// Bins of the y-averaged profile (`None`: compare particle by particle).
    pub bins: Option<usize>,
    pub flat: Option<(f64, f64)>,
}

impl Check {
    /// The check a scenario asks for, or why it cannot be made.
    pub fn of(s: &Scenario) -> Result<Option<Check>, String> {
        let Some(v) = &s.verify else { return Ok(None) };
        Ok(Some(match v {
            Verify::Riemann {
                left,
                right,
                x0,
                interval,
            } => Check {
                exact: Exact::Riemann {
                    solution: Riemann::new(*left, *right, s.gamma),
                    x0: *x0,
                },
                interval: *interval,
                gamma: s.gamma,
                bins: None,
                flat: None,
            },
            Verify::VacuumFan {
                density,
                pressure,
                edge,
                interval,
                bins,
                flat,
            } => Check {
                exact: Exact::VacuumFan(VacuumFan {
                    rho0: *density,
                    p0: *pressure,
                    x0: *edge,
                    gamma: s.gamma,
                }),
                interval: *interval,
                gamma: s.gamma,
                bins: Some(*bins),
                flat: *flat,
            },
        }))
    }

    pub fn name(&self) -> &'static str {
        match self.exact {
            Exact::Riemann { .. } => "exact Riemann solution",
            Exact::VacuumFan(_) => "exact vacuum fan (y-averaged)",
        }
    }

    fn specific_energy(&self, e: &Primitive) -> f64 {
        if e.density > 0.0 {
            e.pressure / ((self.gamma - 1.0) * e.density)
        } else {
            0.0
        }
    }

    /// Measure snapshot rows at time `t`.
    pub fn measure<V: Vector>(&self, rows: &[Row<V>], t: f64) -> VerifyReport {
        let inside: Vec<&Row<V>> = rows
            .iter()
            .filter(|r| (self.interval.0..=self.interval.1).contains(&r.x.get(0)))
            .collect();
        let samples: Vec<(f64, [f64; 4])> = match self.bins {
            None => inside
                .iter()
                .map(|r| (r.x.get(0), [r.rho, r.v.get(0), r.p, r.u]))
                .collect(),
            Some(n) => self.profile(&inside, n),
        };
        let mut sum = [0.0; 4];
        for (x, q) in &samples {
            let e = self.exact.at(*x, t);
            let exact = [e.density, e.velocity, e.pressure, self.specific_energy(&e)];
            for k in 0..4 {
                sum[k] += (q[k] - exact[k]).abs();
            }
        }
        let n = samples.len().max(1) as f64;
        let (head, y_spread) = match self.exact {
            Exact::VacuumFan(fan) => (
                head(&fan, &samples, t),
                self.flat
                    .filter(|_| V::D > 1)
                    .map(|band| spread(&inside, &samples, band)),
            ),
            Exact::Riemann { .. } => (None, None),
        };
        VerifyReport {
            solution: self.name(),
            interval: self.interval,
            particles: inside.len(),
            l1: L1 {
                rho: sum[0] / n,
                v: sum[1] / n,
                p: sum[2] / n,
                u: sum[3] / n,
            },
            head,
            y_spread,
        }
    }

    /// Means of `(rho, v_x, p, u)` over the particles in each of `n` bins in x (empty bins
    /// left out), at the bins' centres.
    fn profile<V: Vector>(&self, rows: &[&Row<V>], n: usize) -> Vec<(f64, [f64; 4])> {
        let (lo, hi) = self.interval;
        let width = (hi - lo) / n as f64;
        let mut acc = vec![([0.0; 4], 0usize); n];
        for r in rows {
            let b = (((r.x.get(0) - lo) / width) as usize).min(n - 1);
            let q = [r.rho, r.v.get(0), r.p, r.u];
            for (sum, value) in acc[b].0.iter_mut().zip(q) {
                *sum += value;
            }
            acc[b].1 += 1;
        }
        acc.into_iter()
            .enumerate()
            .filter(|(_, (_, c))| *c > 0)
            .map(|(b, (s, c))| {
                let x = lo + (b as f64 + 0.5) * width;
                (x, s.map(|v| v / c as f64))
            })
            .collect()
    }
}

/// Density of the y-averaged profile at `x`, linear between bin centres.
fn profile_density(samples: &[(f64, [f64; 4])], x: f64) -> f64 {
    let k = samples.partition_point(|s| s.0 < x);
    if k == 0 {
        return samples[0].1[0];
    }
    if k == samples.len() {
        return samples[k - 1].1[0];
    }
    let (a, b) = (&samples[k - 1], &samples[k]);
    a.1[0] + (b.1[0] - a.1[0]) * (x - a.0) / (b.0 - a.0)
}

const HEAD_DROP: f64 = 0.01;

fn head(fan: &VacuumFan, samples: &[(f64, [f64; 4])], t: f64) -> Option<Head> {
    let kink = fan.head(t);
    // The undisturbed level as the particles see it (the summed density of a lattice is off
    // the nominal one by the kernel's discretisation error).
    let rest: Vec<f64> = samples
        .iter()
        .filter(|s| s.0 < kink - 0.05)
        .map(|s| s.1[0])
        .collect();
    if rest.is_empty() {
        return None;
    }
    let level = rest.iter().sum::<f64>() / rest.len() as f64 * (1.0 - HEAD_DROP);
    let k = samples
        .iter()
        .position(|s| s.0 > kink - 0.05 && s.1[0] < level)?;
    let measured = if k == 0 {
        samples[0].0
    } else {
        let (a, b) = (&samples[k - 1], &samples[k]);
        a.0 + (a.1[0] - level) / (a.1[0] - b.1[0]) * (b.0 - a.0)
    };
    Some(Head {
        drop: HEAD_DROP,
        measured,
        exact: fan.position_of_density(1.0 - HEAD_DROP, t),
        exact_kink: kink,
    })
}

fn spread<V: Vector>(rows: &[&Row<V>], samples: &[(f64, [f64; 4])], band: (f64, f64)) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for r in rows
        .iter()
        .filter(|r| (band.0..=band.1).contains(&r.x.get(0)))
    {
        let mean = profile_density(samples, r.x.get(0));
        sum += ((r.rho - mean) / mean).powi(2);
        n += 1;
    }
    (sum / n.max(1) as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    fn fan_check() -> Check {
        Check {
            exact: Exact::VacuumFan(VacuumFan {
                rho0: 1.0,
                p0: 1.0,
                x0: 1.0,
                gamma: 1.4,
            }),
            interval: (0.2, 1.5),
            gamma: 1.4,
            bins: Some(130),
            flat: Some((0.6, 0.8)),
        }
    }

    /// Particles carrying the exact solution (times `1 + wobble(y)`) on a fine lattice.
    fn exact_rows(wobble: impl Fn(f64) -> f64) -> Vec<Row<DVec2>> {
        let check = fan_check();
        let mut rows = Vec::new();
        for i in 0..1300 {
            for j in 0..20 {
                let x = 0.2 + (i as f64 + 0.5) * 0.001;
                let y = (j as f64 + 0.5) * 0.05;
                let e = check.exact.at(x, 0.5);
                let rho = e.density * (1.0 + wobble(y));
                rows.push(Row {
                    id: rows.len() as u64,
                    x: DVec2::new(x, y),
                    v: DVec2::new(e.velocity, 0.0),
                    m: 1.0,
                    h: 0.01,
                    rho,
                    p: e.pressure,
                    u: e.pressure / (0.4 * e.density),
                });
            }
        }
        rows
    }

    #[test]
    fn the_exact_solution_measures_as_exact() {
        let r = fan_check().measure(&exact_rows(|_| 0.0), 0.5);
        assert!(r.l1.rho < 2e-4 && r.l1.v < 1e-3, "{:?}", r.l1);
        let head = r.head.unwrap();
        assert!((head.measured - head.exact).abs() < 2e-3, "{head:?}");
        assert!((head.exact_kink - 0.408).abs() < 1e-3);
        assert!(r.y_spread.unwrap() < 1e-4);
    }

    #[test]
    fn a_wobble_across_y_shows_as_spread() {
        let r = fan_check().measure(
            &exact_rows(|y| 0.02 * (2.0 * std::f64::consts::PI * y).sin()),
            0.5,
        );
        let s = r.y_spread.unwrap();
        // RMS of 0.02 sin: 0.02 / sqrt(2).
        assert!((s - 0.02 / 2f64.sqrt()).abs() < 1e-3, "{s}");
    }
}
