//! Boundary conditions per axis and the periodic / mirror images they create.
//!
//! * `Open`: nothing; particles may leave into vacuum.
//! * `Periodic`: positions wrap into `[min, max)`; pair separations use the minimum image,
//!   which is unique while the kernel diameter `4h` stays below the period.
//! * `Wall`: a reflecting wall at `min` and/or `max`. Near a wall every particle sees the
//!   mirror images of its neighbours (position mirrored, normal velocity reversed, the same
//!   `m, rho, p, h`), so the pressure gradient holds the gas off the wall and the viscosity
//!   acts on the normal velocity; a particle that crosses a wall anyway is reflected back.
//!
//! A neighbour entry is a `u32`: the neighbour's slot in the low [`INDEX_BITS`] bits and, in the
//! high bits, two bits per axis saying which mirror image (none, `min` wall, `max` wall).

use crate::dim::Vector;
use bevy_ecs::prelude::Resource;
use serde::{Deserialize, Serialize};

/// The scenario's `boundaries` section: one condition per axis.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct Boundaries {
    #[serde(default)]
    pub x: Boundary,
    #[serde(default)]
    pub y: Boundary,
    #[serde(default)]
    pub z: Boundary,
}

#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum Boundary {
    /// Nothing: gas may stream out into vacuum.
    #[default]
    Open,
    /// Periodic over `[min, max)`.
    Periodic { min: f64, max: f64 },
    /// Reflecting walls at `min` and/or `max`.
    Wall {
        #[serde(default)]
        min: Option<f64>,
        #[serde(default)]
        max: Option<f64>,
    },
}

/// Bits of a neighbour entry that hold the particle slot.
pub const INDEX_BITS: u32 = 26;
/// Largest number of particles a run may hold.
pub const MAX_PARTICLES: usize = 1 << INDEX_BITS;
const INDEX_MASK: u32 = (1 << INDEX_BITS) - 1;

/// The boundary condition of one axis.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum AxisBoundary {
    Open,
    Periodic { min: f64, max: f64 },
    Wall { min: Option<f64>, max: Option<f64> },
}

/// Boundary conditions of every axis.
#[derive(Resource, Clone, Debug)]
pub struct Domain<V: Vector> {
    axes: [AxisBoundary; 3],
    any_periodic: bool,
    any_wall: bool,
    /// Period of each axis, 0 where not periodic.
    periods: [f64; 3],
    _dim: std::marker::PhantomData<V>,
}

/// Pack a neighbour slot and its image code into one entry.
#[inline(always)]
pub fn encode(slot: usize, image: u32) -> u32 {
    slot as u32 | (image << INDEX_BITS)
}

/// Split a neighbour entry into its slot and image code.
#[inline(always)]
pub fn decode(entry: u32) -> (usize, u32) {
    ((entry & INDEX_MASK) as usize, entry >> INDEX_BITS)
}

impl<V: Vector> Domain<V> {
    pub fn new(axes: [AxisBoundary; 3]) -> Self {
        let used = &axes[..V::D];
        Domain {
            axes,
            any_periodic: used
                .iter()
                .any(|a| matches!(a, AxisBoundary::Periodic { .. })),
            any_wall: used.iter().any(|a| matches!(a, AxisBoundary::Wall { .. })),
            periods: axes.map(|a| match a {
                AxisBoundary::Periodic { min, max } => max - min,
                _ => 0.0,
            }),
            _dim: std::marker::PhantomData,
        }
    }

    pub fn open() -> Self {
        Self::new([AxisBoundary::Open; 3])
    }

    pub fn axis(&self, axis: usize) -> AxisBoundary {
        self.axes[axis]
    }

    /// True when some axis is not open, so the boundary system has work to do.
    pub fn is_bounded(&self) -> bool {
        self.any_periodic || self.any_wall
    }

    /// The period of an axis, if it is periodic.
    pub fn period(&self, axis: usize) -> Option<f64> {
        match self.axes[axis] {
            AxisBoundary::Periodic { min, max } => Some(max - min),
            _ => None,
        }
    }

    /// Query points whose plain neighbours are the images of the neighbours of `x` within
    /// `radius`: `x` itself, its periodic shifts, and its mirrors in walls it is near, each with
    /// the image code to record.
    pub fn query_points(&self, x: V, radius: f64, out: &mut Vec<(V, u32)>) {
        out.clear();
        out.push((x, 0));
        if !self.is_bounded() {
            return;
        }
        for axis in 0..V::D {
            let xa = x.get(axis);
            let mut extra: [(f64, u32); 2] = [(0.0, u32::MAX); 2];
            match self.axes[axis] {
                AxisBoundary::Open => continue,
                AxisBoundary::Periodic { min, max } => {
                    let l = max - min;
                    if xa - radius < min {
                        extra[0] = (xa + l, 0);
                    }
                    if xa + radius >= max {
                        extra[1] = (xa - l, 0);
                    }
                }
                AxisBoundary::Wall { min, max } => {
                    if let Some(w) = min
                        && xa - radius < w
                    {
                        extra[0] = (2.0 * w - xa, 1 << (2 * axis));
                    }
                    if let Some(w) = max
                        && xa + radius > w
                    {
                        extra[1] = (2.0 * w - xa, 2 << (2 * axis));
                    }
                }
            }
            let existing = out.len();
            for &(value, code) in extra.iter().filter(|e| e.1 != u32::MAX) {
                for k in 0..existing {
                    let (mut p, c) = out[k];
                    p.set(axis, value);
                    out.push((p, c | code));
                }
            }
        }
    }

    #[inline(always)]
    fn mirror(&self, mut x: V, image: u32) -> V {
        for axis in 0..V::D {
            let code = (image >> (2 * axis)) & 3;
            if code != 0
                && let AxisBoundary::Wall { min, max } = self.axes[axis]
            {
                let w = if code == 1 { min } else { max };
                x.set(axis, 2.0 * w.unwrap_or(0.0) - x.get(axis));
            }
        }
        x
    }

    /// Velocity of the image `image` of a particle moving with `v`.
    #[inline(always)]
    pub fn image_velocity(&self, mut v: V, image: u32) -> V {
        if image != 0 {
            for axis in 0..V::D {
                if (image >> (2 * axis)) & 3 != 0 {
                    v.set(axis, -v.get(axis));
                }
            }
        }
        v
    }

    /// Separation `x_i - x_j'` from the image `j'` of `x_j`, minimum image on periodic axes.
    #[inline(always)]
    pub fn separation(&self, xi: V, xj: V, image: u32) -> V {
        self.minimum_images(self.raw_separation(xi, xj, image))
    }

    /// The minimum image of a separation `d` on every periodic axis.
    #[inline(always)]
    pub fn minimum_images(&self, mut d: V) -> V {
        if self.any_periodic {
            for axis in 0..V::D {
                d.set(axis, self.minimum_image(axis, d.get(axis)));
            }
        }
        d
    }

    /// `x_i - x_j'` before the minimum image ([`Domain::separation`] is this, wrapped).
    #[inline(always)]
    pub fn raw_separation(&self, xi: V, xj: V, image: u32) -> V {
        let xj = if image != 0 {
            self.mirror(xj, image)
        } else {
            xj
        };
        xi - xj
    }

    /// The minimum image on `axis` of a separation `d` along it (`d` itself on an axis that is
    /// not periodic). A select, not a branch: it runs in vector lanes.
    #[inline(always)]
    pub fn minimum_image(&self, axis: usize, d: f64) -> f64 {
        let l = self.periods[axis];
        if l > 0.0 && d.abs() > 0.5 * l {
            d - l.copysign(d)
        } else {
            d
        }
    }

    /// The position of `x_j`'s image `image` (mirrored), shifted by a period on each periodic
    /// axis where that brings it nearer `centre`: `x_j` itself, unless an image is asked for.
    /// Near any point of its reach the same image, with the same bits.
    #[inline(always)]
    pub fn image_near(&self, centre: V, xj: V, image: u32) -> V {
        let mut p = if image != 0 {
            self.mirror(xj, image)
        } else {
            xj
        };
        if self.any_periodic {
            for axis in 0..V::D {
                let (l, a) = (self.periods[axis], p.get(axis));
                let d = centre.get(axis) - a;
                if l > 0.0 && d.abs() > 0.5 * l {
                    p.set(axis, a + l.copysign(d));
                }
            }
        }
        p
    }

    /// Whether any axis is periodic (so that [`Domain::minimum_image`] can change a
    /// separation).
    #[inline(always)]
    pub fn any_periodic(&self) -> bool {
        self.any_periodic
    }

    /// Put a particle back inside the domain: wrap on periodic axes, reflect off walls.
    /// Returns the axes it was reflected on (bit `1 << axis`).
    pub fn enforce(&self, x: &mut V, v: &mut V) -> u8 {
        let mut reflected = 0;
        for axis in 0..V::D {
            match self.axes[axis] {
                AxisBoundary::Open => {}
                AxisBoundary::Periodic { min, max } => {
                    let l = max - min;
                    let xa = x.get(axis);
                    if !(min..max).contains(&xa) {
                        let wrapped = min + (xa - min).rem_euclid(l);
                        // rem_euclid can round up to exactly l.
                        x.set(axis, if wrapped >= max { min } else { wrapped });
                    }
                }
                AxisBoundary::Wall { min, max } => {
                    let xa = x.get(axis);
                    if let Some(w) = min
                        && xa < w
                    {
                        x.set(axis, 2.0 * w - xa);
                        v.set(axis, v.get(axis).abs());
                        reflected |= 1 << axis;
                    }
                    if let Some(w) = max
                        && xa > w
                    {
                        x.set(axis, 2.0 * w - xa);
                        v.set(axis, -v.get(axis).abs());
                        reflected |= 1 << axis;
                    }
                }
            }
        }
        reflected
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec2;

    #[test]
    fn entries_round_trip() {
        let e = encode(12345, 0b10_01);
        assert_eq!(decode(e), (12345, 0b10_01));
        assert_eq!(decode(encode(MAX_PARTICLES - 1, 0)), (MAX_PARTICLES - 1, 0));
    }

    #[test]
    fn periodic_separation_is_minimum_image_and_antisymmetric() {
        let d = Domain::<DVec2>::new([
            AxisBoundary::Periodic { min: 0.0, max: 1.0 },
            AxisBoundary::Open,
            AxisBoundary::Open,
        ]);
        let a = DVec2::new(0.05, 0.3);
        let b = DVec2::new(0.97, 0.1);
        let s = d.separation(a, b, 0);
        assert!((s.x - 0.08).abs() < 1e-12 && (s.y - 0.2).abs() < 1e-12);
        assert_eq!(d.separation(b, a, 0), -s);
    }

    #[test]
    fn wall_images_mirror_position_and_normal_velocity() {
        let d = Domain::<DVec2>::new([
            AxisBoundary::Wall {
                min: Some(0.0),
                max: None,
            },
            AxisBoundary::Open,
            AxisBoundary::Open,
        ]);
        let mut pts = Vec::new();
        d.query_points(DVec2::new(0.1, 0.5), 0.2, &mut pts);
        assert_eq!(
            pts,
            vec![(DVec2::new(0.1, 0.5), 0), (DVec2::new(-0.1, 0.5), 1)]
        );
        let s = d.separation(DVec2::new(0.1, 0.5), DVec2::new(0.05, 0.5), 1);
        assert!((s.x - 0.15).abs() < 1e-15);
        assert_eq!(
            d.image_velocity(DVec2::new(-1.0, 2.0), 1),
            DVec2::new(1.0, 2.0)
        );
        let mut x = DVec2::new(-0.01, 0.0);
        let mut v = DVec2::new(-3.0, 1.0);
        d.enforce(&mut x, &mut v);
        assert_eq!((x, v), (DVec2::new(0.01, 0.0), DVec2::new(3.0, 1.0)));
    }

    #[test]
    fn periodic_wrap_stays_inside() {
        let d = Domain::<DVec2>::new([
            AxisBoundary::Periodic { min: 0.0, max: 1.0 },
            AxisBoundary::Periodic {
                min: -1.0,
                max: 1.0,
            },
            AxisBoundary::Open,
        ]);
        let mut x = DVec2::new(1.25, -1.5);
        let mut v = DVec2::ZERO;
        d.enforce(&mut x, &mut v);
        assert!((x.x - 0.25).abs() < 1e-15 && (x.y - 0.5).abs() < 1e-15);
        let mut corner = Vec::new();
        d.query_points(DVec2::new(0.01, 0.95), 0.1, &mut corner);
        assert_eq!(corner.len(), 4);
    }
}
