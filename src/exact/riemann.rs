//! Exact solution of the Riemann problem for the ideal gas (Toro 1999, chapter 4):
//! the star pressure from Newton iteration on `f_L(p) + f_R(p) + u_R - u_L = 0`, then the
//! self-similar sampling of the wave pattern at `s = (x - x0) / t`. States that pull apart
//! faster than `2 (c_L + c_R) / (gamma - 1)` open a vacuum between two rarefactions whose
//! fronts move at `u_L + 2 c_L / (gamma - 1)` and `u_R - 2 c_R / (gamma - 1)` (Toro 4.6).

use crate::exact::settings::Primitive;

/// The star region between the left and right waves.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Star {
    pub p: f64,
    pub u: f64,
    pub rho_left: f64,
    pub rho_right: f64,
}

/// A Riemann problem with its solved star state.
#[derive(Copy, Clone, Debug)]
pub struct Riemann {
    pub left: Primitive,
    pub right: Primitive,
    pub gamma: f64,
    /// Zero pressure and densities when a vacuum opens (then `u` is NaN: see `vacuum`).
    pub star: Star,
    /// The speeds of the left and right vacuum fronts, when a vacuum opens.
    pub vacuum: Option<(f64, f64)>,
}

fn sound(s: &Primitive, g: f64) -> f64 {
    (g * s.pressure / s.density).sqrt()
}

/// `f_K(p)` and its derivative for one side (Toro eqs. 4.6-4.7, 4.37).
fn pressure_function(p: f64, s: &Primitive, g: f64) -> (f64, f64) {
    let c = sound(s, g);
    if p > s.pressure {
        let a = 2.0 / ((g + 1.0) * s.density);
        let b = (g - 1.0) / (g + 1.0) * s.pressure;
        let q = (a / (p + b)).sqrt();
        (
            (p - s.pressure) * q,
            q * (1.0 - 0.5 * (p - s.pressure) / (b + p)),
        )
    } else {
        let ratio = p / s.pressure;
        let e = (g - 1.0) / (2.0 * g);
        (
            2.0 * c / (g - 1.0) * (ratio.powf(e) - 1.0),
            ratio.powf(-(g + 1.0) / (2.0 * g)) / (s.density * c),
        )
    }
}

impl Riemann {
    pub fn new(left: Primitive, right: Primitive, gamma: f64) -> Self {
        let g = gamma;
        let (cl, cr) = (sound(&left, g), sound(&right, g));
        if 2.0 / (g - 1.0) * (cl + cr) <= right.velocity - left.velocity {
            return Riemann {
                left,
                right,
                gamma,
                star: Star {
                    p: 0.0,
                    u: f64::NAN,
                    rho_left: 0.0,
                    rho_right: 0.0,
                },
                vacuum: Some((
                    left.velocity + 2.0 * cl / (g - 1.0),
                    right.velocity - 2.0 * cr / (g - 1.0),
                )),
            };
        }
        // Two-rarefaction guess (Toro 4.46), robust for every test of Table 4.1.
        let z = (g - 1.0) / (2.0 * g);
        let guess = ((cl + cr - 0.5 * (g - 1.0) * (right.velocity - left.velocity))
            / (cl / left.pressure.powf(z) + cr / right.pressure.powf(z)))
        .powf(1.0 / z);
        let du = right.velocity - left.velocity;
        let mut p = guess.max(1e-10 * (left.pressure + right.pressure));
        for _ in 0..100 {
            let (fl, dfl) = pressure_function(p, &left, g);
            let (fr, dfr) = pressure_function(p, &right, g);
            let next = (p - (fl + fr + du) / (dfl + dfr)).max(1e-14 * p);
            let change = 2.0 * (next - p).abs() / (next + p);
            p = next;
            if change < 1e-14 {
                break;
            }
        }
        let (fl, _) = pressure_function(p, &left, g);
        let (fr, _) = pressure_function(p, &right, g);
        let u = 0.5 * (left.velocity + right.velocity) + 0.5 * (fr - fl);
        let star_density = |s: &Primitive| {
            let r = p / s.pressure;
            let k = (g - 1.0) / (g + 1.0);
            if p > s.pressure {
                s.density * (r + k) / (k * r + 1.0)
            } else {
                s.density * r.powf(1.0 / g)
            }
        };
        Riemann {
            left,
            right,
            gamma,
            star: Star {
                p,
                u,
                rho_left: star_density(&left),
                rho_right: star_density(&right),
            },
            vacuum: None,
        }
    }

    /// `(rho, u, p)` at speed `s = (x - x0) / t` (Toro section 4.5).
    pub fn sample(&self, s: f64) -> Primitive {
        let g = self.gamma;
        let st = self.star;
        let prim = |density, velocity, pressure| Primitive {
            density,
            velocity,
            pressure,
        };
        // The star velocity each side's wave ends at: the vacuum front's, if one opens.
        let (on_left, u_left, u_right) = match self.vacuum {
            None => (s <= st.u, st.u, st.u),
            Some((front_left, front_right)) => {
                if s > front_left && s < front_right {
                    return prim(0.0, 0.0, 0.0);
                }
                (s <= front_left, front_left, front_right)
            }
        };
        // Mirror the right side onto the left so one code path serves both.
        let (side, sign, s, rho_star, u_star) = if on_left {
            (self.left, 1.0, s, st.rho_left, u_left)
        } else {
            let mut r = self.right;
            r.velocity = -r.velocity;
            (r, -1.0, -s, st.rho_right, -u_right)
        };
        let c = sound(&side, g);
        let out = if st.p > side.pressure {
            let shock = side.velocity
                - c * ((g + 1.0) / (2.0 * g) * st.p / side.pressure + (g - 1.0) / (2.0 * g)).sqrt();
            if s <= shock {
                side
            } else {
                prim(rho_star, u_star, st.p)
            }
        } else {
            let head = side.velocity - c;
            let c_star = c * (st.p / side.pressure).powf((g - 1.0) / (2.0 * g));
            let tail = u_star - c_star;
            if s <= head {
                side
            } else if s >= tail {
                prim(rho_star, u_star, st.p)
            } else {
                let k = 2.0 / (g + 1.0) + (g - 1.0) / ((g + 1.0) * c) * (side.velocity - s);
                prim(
                    side.density * k.powf(2.0 / (g - 1.0)),
                    2.0 / (g + 1.0) * (c + 0.5 * (g - 1.0) * side.velocity + s),
                    side.pressure * k.powf(2.0 * g / (g - 1.0)),
                )
            }
        };
        prim(out.density, sign * out.velocity, out.pressure)
    }

    /// `(rho, u, p)` at `x`, time `t`, for the discontinuity initially at `x0`.
    pub fn at(&self, x: f64, x0: f64, t: f64) -> Primitive {
        if t <= 0.0 {
            return if x < x0 { self.left } else { self.right };
        }
        self.sample((x - x0) / t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prim(density: f64, velocity: f64, pressure: f64) -> Primitive {
        Primitive {
            density,
            velocity,
            pressure,
        }
    }

    /// `a` agrees with Toro's printed `b` to the digits he prints (5 significant).
    fn agrees(a: f64, b: f64, digits: i32) -> bool {
        if b == 0.0 {
            return a.abs() < 1e-9;
        }
        let unit = 10f64.powi(b.abs().log10().floor() as i32 - (digits - 1));
        (a - b).abs() <= 0.5 * unit
    }

    /// Toro's Table 4.1 tests with the star values of his Tables 4.2 and 4.3.
    #[test]
    fn star_states_of_toro_tests() {
        let cases = [
            (
                prim(1.0, 0.0, 1.0),
                prim(0.125, 0.0, 0.1),
                0.30313,
                0.92745,
                0.42632,
                0.26557,
            ),
            (
                prim(1.0, -2.0, 0.4),
                prim(1.0, 2.0, 0.4),
                0.00189,
                0.0,
                0.02185,
                0.02185,
            ),
            (
                prim(1.0, 0.0, 1000.0),
                prim(1.0, 0.0, 0.01),
                460.894,
                19.5975,
                0.57506,
                5.99924,
            ),
            (
                prim(1.0, 0.0, 0.01),
                prim(1.0, 0.0, 100.0),
                46.0950,
                -6.19633,
                5.99242,
                0.57511,
            ),
            (
                prim(5.99924, 19.5975, 460.894),
                prim(5.99242, -6.19633, 46.0950),
                1691.64,
                8.68975,
                14.2823,
                31.0426,
            ),
        ];
        for (k, (l, r, p, u, rl, rr)) in cases.into_iter().enumerate() {
            let s = Riemann::new(l, r, 1.4).star;
            // Toro prints test 2's star pressure to 3 and its densities to 4 significant digits.
            let (p_digits, rho_digits) = if k == 1 { (3, 4) } else { (5, 5) };
            let n = k + 1;
            assert!(agrees(s.p, p, p_digits), "test {n}: p* {} vs {p}", s.p);
            assert!(agrees(s.u, u, 5), "test {n}: u* {} vs {u}", s.u);
            assert!(
                agrees(s.rho_left, rl, rho_digits),
                "test {n}: rho*L {} vs {rl}",
                s.rho_left
            );
            assert!(
                agrees(s.rho_right, rr, rho_digits),
                "test {n}: rho*R {} vs {rr}",
                s.rho_right
            );
        }
    }

    #[test]
    fn sod_profile_regions() {
        let r = Riemann::new(prim(1.0, 0.0, 1.0), prim(0.125, 0.0, 0.1), 1.4);
        let t = 0.25;
        assert_eq!(r.at(0.0, 0.5, t), prim(1.0, 0.0, 1.0));
        assert_eq!(r.at(1.0, 0.5, t), prim(0.125, 0.0, 0.1));
        let between = r.at(0.5 + 0.5 * r.star.u * t, 0.5, t);
        assert!((between.pressure - r.star.p).abs() < 1e-12);
        assert!((between.density - r.star.rho_left).abs() < 1e-12);
        // Inside the fan the solution is continuous and monotone.
        let a = r.at(0.35, 0.5, t);
        let b = r.at(0.4, 0.5, t);
        assert!(a.density > b.density && a.velocity < b.velocity);
    }

    #[test]
    fn pulling_apart_fast_opens_a_vacuum_between_two_fans() {
        // 2 (c_L + c_R) / (gamma - 1) = 7.48 < u_R - u_L = 10.
        let r = Riemann::new(prim(1.0, -5.0, 0.4), prim(1.0, 5.0, 0.4), 1.4);
        let c = (1.4f64 * 0.4).sqrt();
        let (fl, fr) = r.vacuum.expect("a vacuum opens");
        assert!((fl - (-5.0 + 5.0 * c)).abs() < 1e-14 && (fr - (5.0 - 5.0 * c)).abs() < 1e-14);
        let t = 0.1;
        assert_eq!(r.at(0.5, 0.5, t), prim(0.0, 0.0, 0.0));
        assert_eq!(
            r.at(0.5 + (-5.0 - c) * t - 1e-9, 0.5, t),
            prim(1.0, -5.0, 0.4)
        );
        // Symmetric, the density falls to zero at the fronts through the fans.
        for s in [-5.2, -4.0, -2.0] {
            let (a, b) = (r.sample(s), r.sample(-s));
            assert!(
                (a.density - b.density).abs() < 1e-14 && (a.velocity + b.velocity).abs() < 1e-14
            );
        }
        assert!(r.sample(fl - 1e-9).density < 1e-12);
        assert!(r.sample(-5.0 - c + 1e-9).density > 0.999);
        // The fan is the rarefaction of the left state into vacuum (Toro 4.104).
        let s = -4.0;
        let k = 2.0 / 2.4 + 0.4 / (2.4 * c) * (-5.0 - s);
        assert!((r.sample(s).density - k.powf(5.0)).abs() < 1e-14);
    }
}
