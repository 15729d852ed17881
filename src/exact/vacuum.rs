//! Expansion of a gas at rest into vacuum: the centred rarefaction (Toro 1999, section 4.6).
//!
//! Gas `(rho0, p0)` at rest fills `x < x0`, vacuum beyond. For `t > 0`, with `c0 = sqrt(gamma
//! p0 / rho0)` and `s = (x - x0) / t`: undisturbed for `s < -c0`; in the fan
//! `-c0 < s < 2 c0 / (gamma - 1)`:
//! `u = 2/(gamma+1) (c0 + s)`, `c = 2/(gamma+1) c0 - (gamma-1)/(gamma+1) s`,
//! `rho = rho0 (c/c0)^(2/(gamma-1))`, `p = p0 (c/c0)^(2 gamma/(gamma-1))`; vacuum beyond.
//! A wall behind the gas (at `x < x0`) is first felt at `t = (x0 - x_wall) / c0`.

use crate::exact::settings::Primitive;

#[derive(Copy, Clone, Debug)]
pub struct VacuumFan {
    pub rho0: f64,
    pub p0: f64,
    pub x0: f64,
    pub gamma: f64,
}

impl VacuumFan {
    pub fn sound_speed(&self) -> f64 {
        (self.gamma * self.p0 / self.rho0).sqrt()
    }

    /// Position of the rarefaction head at `t`.
    pub fn head(&self, t: f64) -> f64 {
        self.x0 - self.sound_speed() * t
    }

    /// `(rho, u, p)` at `x`, time `t`.
    pub fn at(&self, x: f64, t: f64) -> Primitive {
        let g = self.gamma;
        let c0 = self.sound_speed();
        let rest = Primitive {
            density: self.rho0,
            velocity: 0.0,
            pressure: self.p0,
        };
        if t <= 0.0 {
            return if x < self.x0 {
                rest
            } else {
                Primitive {
                    density: 0.0,
                    velocity: 0.0,
                    pressure: 0.0,
                }
            };
        }
        let s = (x - self.x0) / t;
        if s <= -c0 {
            return rest;
        }
        if s >= 2.0 * c0 / (g - 1.0) {
            return Primitive {
                density: 0.0,
                velocity: 2.0 * c0 / (g - 1.0),
                pressure: 0.0,
            };
        }
        let c = 2.0 / (g + 1.0) * c0 - (g - 1.0) / (g + 1.0) * s;
        Primitive {
            density: self.rho0 * (c / c0).powf(2.0 / (g - 1.0)),
            velocity: 2.0 / (g + 1.0) * (c0 + s),
            pressure: self.p0 * (c / c0).powf(2.0 * g / (g - 1.0)),
        }
    }

    /// Where the density has fallen to `fraction * rho0`.
    pub fn position_of_density(&self, fraction: f64, t: f64) -> f64 {
        let g = self.gamma;
        let c0 = self.sound_speed();
        let c = c0 * fraction.powf((g - 1.0) / 2.0);
        let s = (2.0 / (g + 1.0) * c0 - c) * (g + 1.0) / (g - 1.0);
        self.x0 + s * t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fan() -> VacuumFan {
        VacuumFan {
            rho0: 1.0,
            p0: 1.0,
            x0: 1.0,
            gamma: 1.4,
        }
    }

    #[test]
    fn the_papers_fan() {
        let f = fan();
        assert!((f.head(0.5) - 0.408).abs() < 1e-3);
        // The paper's formula for the fan density.
        for x in [0.5, 0.8, 1.0, 1.5, 3.0] {
            let c0 = 1.4f64.sqrt();
            let paper = (2.0 / 2.4 - 0.4 / 2.4 * (x - 1.0) / (c0 * 0.5)).powf(5.0);
            assert!((f.at(x, 0.5).density - paper).abs() < 1e-12, "x = {x}");
        }
        assert_eq!(f.at(0.3, 0.5).density, 1.0);
        assert_eq!(f.at(5.0, 0.5).density, 0.0);
    }

    #[test]
    fn the_fan_is_the_riemann_solution_against_near_vacuum() {
        let f = fan();
        let near_vacuum = Primitive {
            density: 1e-12,
            velocity: 0.0,
            pressure: 1e-16,
        };
        let r = crate::exact::Riemann::new(
            Primitive {
                density: 1.0,
                velocity: 0.0,
                pressure: 1.0,
            },
            near_vacuum,
            1.4,
        );
        for x in [0.45, 0.7, 1.0, 1.3] {
            let a = f.at(x, 0.5);
            let b = r.at(x, 1.0, 0.5);
            assert!(
                (a.density - b.density).abs() < 1e-3,
                "x = {x}: {a:?} vs {b:?}"
            );
            assert!((a.velocity - b.velocity).abs() < 1e-3);
        }
        let x = f.position_of_density(0.99, 0.5);
        assert!((f.at(x, 0.5).density - 0.99).abs() < 1e-12);
    }
}
