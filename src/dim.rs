//! The dimension abstraction.
//!
//! The vector type *is* the dimension: every system is generic over a [`Vector`]
//! (`DVec1`, [`glam::DVec2`], [`glam::DVec3`]), and the scenario's `dimension` picks the
//! instantiation once, at start-up, so the inner loops never branch on it. All arithmetic
//! is `f64`.

use glam::{DVec2, DVec3};
use serde::{Serialize, de::DeserializeOwned};
use std::fmt::Debug;
use std::ops::{Add, AddAssign, Mul, Neg, Sub, SubAssign};

/// A position or velocity in `D` dimensions.
pub trait Vector:
    Copy
    + Clone
    + Debug
    + Default
    + PartialEq
    + Send
    + Sync
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<f64, Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + Serialize
    + DeserializeOwned
{
    /// Number of spatial dimensions.
    const D: usize;
    const ZERO: Self;

    fn dot(self, other: Self) -> f64;
    fn norm2(self) -> f64 {
        self.dot(self)
    }
    fn get(self, axis: usize) -> f64;
    fn set(&mut self, axis: usize, value: f64);
    /// The cross product `a x b` as a 3-vector (zero in 1D, along z in 2D).
    fn cross3(a: Self, b: Self) -> DVec3;
    /// The z component of `a x b`: the angular momentum about the z axis per unit mass
    /// when `a` is a position and `b` a velocity (zero in 1D).
    fn cross_z(a: Self, b: Self) -> f64;

    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        let mut v = Self::ZERO;
        for axis in 0..Self::D {
            v.set(axis, f(axis));
        }
        v
    }
}

/// A one-dimensional vector (glam has none).
#[derive(Copy, Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct DVec1(pub f64);

impl Add for DVec1 {
    type Output = Self;
    fn add(self, o: Self) -> Self {
        DVec1(self.0 + o.0)
    }
}
impl Sub for DVec1 {
    type Output = Self;
    fn sub(self, o: Self) -> Self {
        DVec1(self.0 - o.0)
    }
}
impl Mul<f64> for DVec1 {
    type Output = Self;
    fn mul(self, s: f64) -> Self {
        DVec1(self.0 * s)
    }
}
impl Neg for DVec1 {
    type Output = Self;
    fn neg(self) -> Self {
        DVec1(-self.0)
    }
}
impl AddAssign for DVec1 {
    fn add_assign(&mut self, o: Self) {
        self.0 += o.0;
    }
}
impl SubAssign for DVec1 {
    fn sub_assign(&mut self, o: Self) {
        self.0 -= o.0;
    }
}

impl Vector for DVec1 {
    const D: usize = 1;
    const ZERO: Self = DVec1(0.0);
    #[inline(always)]
    fn dot(self, o: Self) -> f64 {
        self.0 * o.0
    }
    #[inline(always)]
    fn get(self, _axis: usize) -> f64 {
        self.0
    }
    #[inline(always)]
    fn set(&mut self, _axis: usize, value: f64) {
        self.0 = value;
    }
    #[inline(always)]
    fn cross3(_: Self, _: Self) -> DVec3 {
        DVec3::ZERO
    }
    #[inline(always)]
    fn cross_z(_: Self, _: Self) -> f64 {
        0.0
    }
}

impl Vector for DVec2 {
    const D: usize = 2;
    const ZERO: Self = DVec2::ZERO;
    #[inline(always)]
    fn dot(self, o: Self) -> f64 {
        DVec2::dot(self, o)
    }
    #[inline(always)]
    fn get(self, axis: usize) -> f64 {
        self[axis]
    }
    #[inline(always)]
    fn set(&mut self, axis: usize, value: f64) {
        self[axis] = value;
    }
    #[inline(always)]
    fn cross3(a: Self, b: Self) -> DVec3 {
        DVec3::new(0.0, 0.0, a.perp_dot(b))
    }
    #[inline(always)]
    fn cross_z(a: Self, b: Self) -> f64 {
        a.perp_dot(b)
    }
}

impl Vector for DVec3 {
    const D: usize = 3;
    const ZERO: Self = DVec3::ZERO;
    #[inline(always)]
    fn dot(self, o: Self) -> f64 {
        DVec3::dot(self, o)
    }
    #[inline(always)]
    fn get(self, axis: usize) -> f64 {
        self[axis]
    }
    #[inline(always)]
    fn set(&mut self, axis: usize, value: f64) {
        self[axis] = value;
    }
    #[inline(always)]
    fn cross3(a: Self, b: Self) -> DVec3 {
        a.cross(b)
    }
    #[inline(always)]
    fn cross_z(a: Self, b: Self) -> f64 {
        a.x * b.y - a.y * b.x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn products_match_their_definitions() {
        let a = DVec3::new(1.0, 2.0, 3.0);
        let b = DVec3::new(-2.0, 0.5, 4.0);
        assert_eq!(Vector::dot(a, b), -2.0 + 1.0 + 12.0);
        assert_eq!(<DVec3 as Vector>::cross_z(a, b), 1.0 * 0.5 - 2.0 * -2.0);
        assert_eq!(<DVec3 as Vector>::cross3(a, b), a.cross(b));
        let p = DVec2::new(1.0, 0.0);
        let q = DVec2::new(0.0, 2.0);
        assert_eq!(<DVec2 as Vector>::cross_z(p, q), 2.0);
        assert_eq!(<DVec2 as Vector>::cross3(p, q), DVec3::new(0.0, 0.0, 2.0));
        assert_eq!(
            <DVec1 as Vector>::cross3(DVec1(1.0), DVec1(3.0)),
            DVec3::ZERO
        );
        assert_eq!(DVec2::from_fn(|k| k as f64 + 1.0), DVec2::new(1.0, 2.0));
    }
}
