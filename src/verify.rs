//! Measuring a run against the exact solution its scenario names.

use crate::dim::Vector;
use crate::exact::isothermal::{self, IsothermalRiemann};
use crate::exact::{Riemann, Sedov, VacuumFan};
use crate::hydro::eos::Eos;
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
    #[serde(skip_serializing_if = "Option::is_none")]
    pub shock: Option<Shock>,
}

/// Where a blast's shock is: the radius of the peak of the density averaged in shells, and
/// the exact radius.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Shock {
    pub measured: f64,
    pub exact: f64,
}

/// An exact solution in one coordinate (`x`, or the distance from a blast's centre) and `t`.
#[derive(Clone, Debug)]
pub enum Exact {
    Riemann {
        solution: Riemann,
        x0: f64,
    },
    /// The isothermal gas's: `p = c^2 rho`, no contact.
    IsothermalRiemann {
        solution: IsothermalRiemann,
        x0: f64,
    },
    VacuumFan(VacuumFan),
    Sedov {
        solution: Box<Sedov>,
        centre: [f64; 3],
    },
}

impl Exact {
    /// The Riemann problem of `left | right` at `x0`: the isothermal gas's for that law, else
    /// the ideal gas's of `gamma`.
    fn riemann(law: Eos, (left, right): (Primitive, Primitive), x0: f64, gamma: f64) -> Exact {
        match law {
            Eos::Isothermal { c_s } => {
                let state = |p: Primitive| isothermal::State {
                    density: p.density,
                    velocity: p.velocity,
                };
                Exact::IsothermalRiemann {
                    solution: IsothermalRiemann::new(state(left), state(right), c_s),
                    x0,
                }
            }
            _ => Exact::Riemann {
                solution: Riemann::new(left, right, gamma),
                x0,
            },
        }
    }

    pub fn at(&self, x: f64, t: f64) -> Primitive {
        match self {
            Exact::Riemann { solution, x0 } => solution.at(x, *x0, t),
            Exact::IsothermalRiemann { solution, x0 } => {
                let s = solution.at(x, *x0, t);
                Primitive {
                    density: s.density,
                    velocity: s.velocity,
                    pressure: solution.c * solution.c * s.density,
                }
            }
            Exact::VacuumFan(f) => f.at(x, t),
            Exact::Sedov { solution, .. } => solution.at(x, t),
        }
    }

    /// The coordinate the solution is in and the velocity along it, of a particle at `x`
    /// moving at `v`: `(x, v_x)`, or the distance from the centre and the radial velocity.
    pub fn coordinate<V: Vector>(&self, x: V, v: V) -> (f64, f64) {
        match self {
            Exact::Sedov { centre, .. } => {
                let d = |a: usize| x.get(a) - centre[a];
                let r = (0..V::D).map(|a| d(a) * d(a)).sum::<f64>().sqrt();
                let vr = (0..V::D).map(|a| d(a) * v.get(a)).sum::<f64>();
                (r, if r > 0.0 { vr / r } else { 0.0 })
            }
            _ => (x.get(0), v.get(0)),
        }
    }
}

/// What to measure and how.
#[derive(Clone, Debug)]
pub struct Check {
    pub exact: Exact,
    pub interval: (f64, f64),
    pub gamma: f64,
    /// Bins of the y-averaged profile (`None`: compare particle by particle).
    pub bins: Option<usize>,
    /// Shells in which a blast's density is averaged to find its shock.
    pub shells: Option<usize>,
    pub flat: Option<(f64, f64)>,
}

impl Check {
    /// The check a scenario asks for, or why it cannot be made.
    pub fn of(s: &Scenario) -> Result<Option<Check>, String> {
        let Some(v) = &s.verify else { return Ok(None) };
        let law = s.equation_of_state().law;
        let isothermal_riemann =
            matches!((law, v), (Eos::Isothermal { .. }, Verify::Riemann { .. }));
        if !law.evolves_energy() && !isothermal_riemann {
            return Err(format!(
                "verify has exact solutions for the ideal gas, and Riemann for the \
                 isothermal gas too, not for a {} gas",
                law.name()
            ));
        }
        Ok(Some(match v {
            Verify::Riemann {
                left,
                right,
                x0,
                interval,
            } => Check {
                exact: Exact::riemann(law, (*left, *right), *x0, s.gamma),
                interval: *interval,
                gamma: s.gamma,
                bins: None,
                shells: None,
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
                shells: None,
                flat: *flat,
            },
            Verify::Sedov {
                energy,
                density,
                centre,
                interval,
                bins,
            } => {
                let mut c = [0.0; 3];
                for (a, x) in centre.iter().take(3).enumerate() {
                    c[a] = *x;
                }
                Check {
                    exact: Exact::Sedov {
                        solution: Box::new(Sedov::new(
                            s.gamma,
                            s.dimension as usize,
                            *energy,
                            *density,
                        )?),
                        centre: c,
                    },
                    interval: *interval,
                    gamma: s.gamma,
                    bins: None,
                    shells: Some(*bins),
                    flat: None,
                }
            }
        }))
    }

    pub fn name(&self) -> &'static str {
        match self.exact {
            Exact::Riemann { .. } => "exact Riemann solution",
            Exact::IsothermalRiemann { .. } => "exact isothermal Riemann solution",
            Exact::VacuumFan(_) => "exact vacuum fan (y-averaged)",
            Exact::Sedov { .. } => "Sedov-Taylor similarity solution",
        }
    }

    /// Whether `u` is compared where the exact state is `e`: not in a blast's hot core, where
    /// the exact density falls to 0 at finite pressure (below 1% of the ambient density).
    fn finite_u(&self, e: &Primitive) -> bool {
        match &self.exact {
            Exact::Sedov { solution, .. } => e.density >= 0.01 * solution.rho0,
            // No energy equation: `u` is not a state of the solution.
            Exact::IsothermalRiemann { .. } => false,
            _ => true,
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
            .filter(|r| (self.interval.0..=self.interval.1).contains(&self.coordinate(r).0))
            .collect();
        let samples: Vec<(f64, [f64; 4])> = match self.bins {
            None => inside
                .iter()
                .map(|r| {
                    let (x, v) = self.coordinate(r);
                    (x, [r.rho, v, r.p, r.u])
                })
                .collect(),
            Some(n) => self.profile(&inside, n),
        };
        let l1 = self.sample_l1(&samples, t);
        let shock = match (&self.exact, self.shells) {
            (Exact::Sedov { solution, .. }, Some(n)) => Some(Shock {
                measured: self.peak(&inside, n),
                exact: solution.radius(t),
            }),
            _ => None,
        };
        let (head, y_spread) = match &self.exact {
            Exact::VacuumFan(fan) => (
                head(fan, &samples, t),
                self.flat
                    .filter(|_| V::D > 1)
                    .map(|band| spread(&inside, &samples, band)),
            ),
            Exact::Riemann { .. } | Exact::IsothermalRiemann { .. } | Exact::Sedov { .. } => {
                (None, None)
            }
        };
        VerifyReport {
            solution: self.name(),
            interval: self.interval,
            particles: inside.len(),
            l1,
            head,
            y_spread,
            shock,
        }
    }

    /// Whether the solution's coordinate is `x` (a map's cut along x can show it).
    pub fn along_x(&self) -> bool {
        !matches!(self.exact, Exact::Sedov { .. })
    }

    /// The coordinate and the velocity along it of a row ([`Exact::coordinate`]).
    pub fn coordinate<V: Vector>(&self, r: &Row<V>) -> (f64, f64) {
        self.exact.coordinate(r.x, r.v)
    }

    /// `mean |q - exact|` over the samples, the exact solution at each sample's coordinate
    /// (`u` over those where it is finite).
    fn sample_l1(&self, samples: &[(f64, [f64; 4])], t: f64) -> L1 {
        let mut sum = [0.0; 4];
        let mut with_u = 0usize;
        for (x, q) in samples {
            let e = self.exact.at(*x, t);
            let exact = [e.density, e.velocity, e.pressure, self.specific_energy(&e)];
            let terms = if self.finite_u(&e) {
                with_u += 1;
                4
            } else {
                3
            };
            for k in 0..terms {
                sum[k] += (q[k] - exact[k]).abs();
            }
        }
        let n = samples.len().max(1) as f64;
        L1 {
            rho: sum[0] / n,
            v: sum[1] / n,
            p: sum[2] / n,
            u: sum[3] / with_u.max(1) as f64,
        }
    }

    /// The centre of the shell, of `n` over the interval, where the mean density peaks.
    fn peak<V: Vector>(&self, rows: &[&Row<V>], n: usize) -> f64 {
        self.profile(rows, n)
            .into_iter()
            .max_by(|a, b| a.1[0].total_cmp(&b.1[0]))
            .map_or(self.interval.0, |(x, _)| x)
    }

    /// Means of `(rho, v, p, u)` over the particles in each of `n` bins of the coordinate
    /// (empty bins left out), at the bins' centres.
    fn profile<V: Vector>(&self, rows: &[&Row<V>], n: usize) -> Vec<(f64, [f64; 4])> {
        let (lo, hi) = self.interval;
        let width = (hi - lo) / n as f64;
        let mut acc = vec![([0.0; 4], 0usize); n];
        for r in rows {
            let (x, v) = self.coordinate(r);
            let b = (((x - lo) / width) as usize).min(n - 1);
            let q = [r.rho, v, r.p, r.u];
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
            shells: None,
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
    fn a_blast_carrying_the_exact_solution_measures_as_exact() {
        let sedov = Sedov::new(1.4, 2, 1.0, 1.0).unwrap();
        let centre = [0.1, -0.2];
        let check = Check {
            exact: Exact::Sedov {
                solution: Box::new(sedov.clone()),
                centre: [centre[0], centre[1], 0.0],
            },
            interval: (0.0, 0.45),
            gamma: 1.4,
            bins: None,
            shells: Some(90),
            flat: None,
        };
        let t = 0.08928;
        let mut rows = Vec::new();
        for i in 0..500 {
            for k in 0..64 {
                let r = (i as f64 + 0.5) * 0.001;
                let phi = k as f64 * std::f64::consts::TAU / 64.0;
                let e = sedov.at(r, t);
                let dir = DVec2::new(phi.cos(), phi.sin());
                rows.push(Row {
                    id: rows.len() as u64,
                    x: DVec2::new(centre[0], centre[1]) + dir * r,
                    v: dir * e.velocity,
                    m: 1.0,
                    h: 0.01,
                    rho: e.density,
                    p: e.pressure,
                    u: 0.0,
                });
            }
        }
        let report = check.measure(&rows, t);
        assert_eq!(report.particles, 450 * 64);
        assert!(
            report.l1.rho < 1e-12 && report.l1.v < 1e-12,
            "{:?}",
            report.l1
        );
        let shock = report.shock.unwrap();
        assert!((shock.exact - 0.3).abs() < 1e-4, "{shock:?}");
        // The peak is in the shell just inside the shock (width 0.005).
        assert!(shock.measured < shock.exact && shock.exact - shock.measured < 0.005);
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
