//! Exact sums of `f64` terms, whose result does not depend on the terms' order, on how threads
//! or ranks split them, or on the order their partial sums are joined in.
//!
//! The total is kept as an integer multiple of `2^-1074` (the smallest subnormal), in signed
//! 32-bit chunks held in `i64`s, so adding a term is two integer additions and joining two
//! sums is adding their chunks ([`ExactSum::join`]), which the ranks do with an integer
//! all-reduce ([`crate::ranks::Ranks::exact_sums`]). The result is the exact total rounded
//! once to the nearest `f64`, ties to even (a total in the subnormal range may be rounded
//! twice, to the same value whatever the split). Infinities and NaNs are counted apart: any
//! NaN, or infinities of both signs, make the sum NaN.

use std::ops::AddAssign;

/// Bits of the total each chunk holds once carried.
const BITS: u32 = 32;
/// Chunks of the range `2^-1074 .. 2^1024` (2098 bits), with one to spare for the carries.
const CHUNKS: usize = 67;
/// Words of a sum: its chunks, then its counts of `+inf`, `-inf` and NaN terms.
pub const WORDS: usize = CHUNKS + 3;
/// Terms added between carries: a term adds less than `2^52` to a chunk, and an `i64` holds
/// `2^63`.
const BETWEEN_CARRIES: u32 = 1 << 10;

/// A sum of `f64` terms, kept exactly.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ExactSum {
    words: [i64; WORDS],
    since_carry: u32,
}

impl Default for ExactSum {
    fn default() -> Self {
        ExactSum {
            words: [0; WORDS],
            since_carry: 0,
        }
    }
}

impl ExactSum {
    /// The exact sum of `terms`.
    pub fn of(terms: impl IntoIterator<Item = f64>) -> Self {
        let mut s = ExactSum::default();
        for x in terms {
            s += x;
        }
        s
    }

    /// Add another sum's terms to this one's.
    pub fn join(&mut self, other: &ExactSum) {
        self.carry();
        let mut other = *other;
        other.carry();
        for (a, b) in self.words.iter_mut().zip(other.words) {
            *a += b;
        }
        self.carry();
    }

    /// The words, carried: every chunk but the last in `0..2^32`, so that adding the words of
    /// up to `2^31` sums cannot overflow.
    pub fn words(&self) -> [i64; WORDS] {
        let mut s = *self;
        s.carry();
        s.words
    }

    /// The sum whose words (from [`ExactSum::words`], or their sum over sums) are `words`.
    pub fn from_words(words: [i64; WORDS]) -> Self {
        let mut s = ExactSum {
            words,
            since_carry: 0,
        };
        s.carry();
        s
    }

    fn carry(&mut self) {
        carry(&mut self.words[..CHUNKS]);
        self.since_carry = 0;
    }

    /// The total, rounded once to the nearest `f64`.
    pub fn value(&self) -> f64 {
        let [pos_inf, neg_inf, nan] = [CHUNKS, CHUNKS + 1, CHUNKS + 2].map(|k| self.words[k]);
        if nan > 0 || (pos_inf > 0 && neg_inf > 0) {
            return f64::NAN;
        } else if pos_inf > 0 {
            return f64::INFINITY;
        } else if neg_inf > 0 {
            return f64::NEG_INFINITY;
        }
        let mut c = self.words;
        let c = &mut c[..CHUNKS];
        carry(c);
        let negative = c[CHUNKS - 1] < 0;
        if negative {
            c.iter_mut().for_each(|v| *v = -*v);
            carry(c);
        }
        let Some(top) = (0..CHUNKS).rev().find(|&k| c[k] != 0) else {
            return 0.0;
        };
        let at = |k: usize| top.checked_sub(k).map_or(0, |j| c[j] as u128);
        // The top chunk is not zero, so the 96 bits reach at least 12 bits below the rounding
        // place: a 1 in the lowest one stands for every nonzero chunk below them.
        let mut m = at(0) << 64 | at(1) << 32 | at(2);
        if c[..top.saturating_sub(2)].iter().any(|&v| v != 0) {
            m |= 1;
        }
        let f = scaled(m as f64, BITS as i32 * (top as i32 - 2) - 1074);
        if negative { -f } else { f }
    }
}

impl AddAssign<f64> for ExactSum {
    #[inline]
    fn add_assign(&mut self, x: f64) {
        if x == 0.0 {
            return;
        }
        let bits = x.to_bits();
        let biased = ((bits >> 52) & 0x7ff) as u32;
        if biased == 0x7ff {
            let k = if x.is_nan() {
                CHUNKS + 2
            } else if x > 0.0 {
                CHUNKS
            } else {
                CHUNKS + 1
            };
            self.words[k] += 1;
            return;
        }
        // |x| = mant 2^(place - 1074): subnormals have no hidden bit and the place of the
        // smallest normals.
        let frac = bits & ((1 << 52) - 1);
        let (mant, place) = if biased == 0 {
            (frac, 0)
        } else {
            (frac | 1 << 52, biased - 1)
        };
        // `place` is below 2046, so `k + 1` is below 65: the mask only tells the compiler so.
        let k = (place / BITS) as usize & 63;
        let shift = place % BITS;
        // The low 32 bits of `mant 2^shift`, and the rest (the bits the low word drops).
        let low = ((mant << shift) as u32) as i64;
        let high = (mant >> (BITS - shift)) as i64;
        // Negated by the sign's mask `m`: `(v ^ m) - m` is `-v` for `m = -1`, `v` for 0.
        let negative = -((bits >> 63) as i64);
        self.words[k] += (low ^ negative) - negative;
        self.words[k + 1] += (high ^ negative) - negative;
        self.since_carry += 1;
        if self.since_carry == BETWEEN_CARRIES {
            self.carry();
        }
    }
}

/// Every chunk but the last brought into `0..2^32`, its excess carried up.
fn carry(chunks: &mut [i64]) {
    for k in 0..chunks.len() - 1 {
        let up = chunks[k] >> BITS;
        chunks[k] -= up << BITS;
        chunks[k + 1] += up;
    }
}

/// `f 2^e`, for `f` below `2^97` and `e` in `-1138..=974`, in two steps where `2^e` is below
/// the normal range.
fn scaled(f: f64, e: i32) -> f64 {
    let pow = |e: i32| f64::from_bits(((e + 1023) as u64) << 52);
    if e < -1000 {
        f * pow(-1000) * pow(e + 1000)
    } else {
        f * pow(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::seq::SliceRandom;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn what_floating_point_loses_the_exact_sum_keeps() {
        assert_eq!(ExactSum::of([1e100, 1.0, -1e100]).value(), 1.0);
        assert_eq!(ExactSum::of([0.1; 10]).value(), 1.0);
        assert_eq!([0.1f64; 10].iter().sum::<f64>(), 0.9999999999999999);
        assert_eq!(ExactSum::of([]).value(), 0.0);
        assert_eq!(ExactSum::of([2.5, -2.5]).value(), 0.0);
        assert_eq!(ExactSum::of([-3.25, 1.0]).value(), -2.25);
        let tiny = f64::from_bits(1);
        assert_eq!(ExactSum::of([tiny, tiny, tiny]).value(), 3.0 * tiny);
        assert_eq!(ExactSum::of([f64::MAX, -f64::MAX, 7.0]).value(), 7.0);
        assert_eq!(ExactSum::of([f64::MAX, f64::MAX]).value(), f64::INFINITY);
        assert_eq!(
            ExactSum::of([-f64::MAX, -f64::MAX]).value(),
            f64::NEG_INFINITY
        );
        assert_eq!(ExactSum::of([1.0, f64::INFINITY]).value(), f64::INFINITY);
        assert!(
            ExactSum::of([f64::INFINITY, f64::NEG_INFINITY])
                .value()
                .is_nan()
        );
        assert!(ExactSum::of([1.0, f64::NAN]).value().is_nan());
    }

    #[test]
    fn ties_round_to_even_and_anything_below_a_tie_breaks_it() {
        // 1 + 2^-53 is halfway between 1 and its successor: to even, 1.
        let half_ulp = 2f64.powi(-53);
        assert_eq!(ExactSum::of([1.0, half_ulp]).value(), 1.0);
        // Past the tie by 2^-200, far below the 96 bits kept: up.
        let above = ExactSum::of([1.0, half_ulp, 2f64.powi(-200)]).value();
        assert_eq!(above, 1.0 + 2f64.powi(-52));
        let below = ExactSum::of([1.0 + 2f64.powi(-52), half_ulp, -(2f64.powi(-200))]).value();
        assert_eq!(below, 1.0 + 2f64.powi(-52));
    }

    #[test]
    fn a_chunk_near_the_end_of_its_range_carries_up_whole() {
        let mut s = ExactSum::default();
        s.words[2] = (1 << 62) + 5;
        s.words[3] = -7;
        let want = ((1u64 << 62) + 5) as f64 * 2f64.powi(64 - 1074) - 7.0 * 2f64.powi(96 - 1074);
        assert_eq!(s.value(), want);
        let carried = s.words();
        assert!(
            carried[..CHUNKS - 1]
                .iter()
                .all(|&w| (0..1 << BITS).contains(&w))
        );
        assert_eq!(ExactSum::from_words(carried).value(), want);
    }

    /// Terms `k 2^-40` with integer `k`, of mixed sizes, some cancelling: their exact sum is
    /// an integer sum, which `i128` holds, rounded once by the cast.
    #[test]
    fn the_sum_is_the_exact_one_rounded_once() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let scale = 2f64.powi(-40);
        for case in 0..500 {
            let ks: Vec<i64> = (0..rng.random_range(0..200))
                .map(|_| match rng.random_range(0..4) {
                    0 => rng.random_range(-(1i64 << 53)..1 << 53),
                    1 => rng.random_range(-1000..1000),
                    2 => 1 << 52,
                    _ => -(1 << 52) - case,
                })
                .collect();
            let exact: i128 = ks.iter().map(|&k| k as i128).sum();
            let got = ExactSum::of(ks.iter().map(|&k| k as f64 * scale)).value();
            assert_eq!(got, exact as f64 * scale, "{ks:?}");
        }
    }

    #[test]
    fn any_split_and_any_order_give_the_same_bits() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for _ in 0..300 {
            let xs: Vec<f64> = (0..rng.random_range(1..300))
                .map(|_| rng.random_range(-1.0..1.0) * 10f64.powi(rng.random_range(-30..30)))
                .collect();
            let whole = ExactSum::of(xs.iter().copied()).value().to_bits();
            let cut = rng.random_range(0..=xs.len());
            let mut left = ExactSum::of(xs[..cut].iter().copied());
            let right = ExactSum::of(xs[cut..].iter().copied());
            let summed: Vec<i64> = (left.words().iter().zip(right.words()))
                .map(|(a, b)| a + b)
                .collect();
            let summed = ExactSum::from_words(summed.try_into().unwrap());
            assert_eq!(summed.value().to_bits(), whole);
            left.join(&right);
            assert_eq!(left.value().to_bits(), whole);
            let mut shuffled = xs.clone();
            shuffled.shuffle(&mut rng);
            assert_eq!(ExactSum::of(shuffled).value().to_bits(), whole);
        }
    }
}
