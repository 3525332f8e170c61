//! The arithmetic of one policy evaluation: [`Arith`], and the private number trait `Num` on
//! top of [`crate::math::Value`] (`f32` or Q16.16).

#[cfg(feature = "policy-rff")]
use crate::math;
use crate::math::{Fix, Value};
use crate::rng::Pcg32;
use crate::tree::integer_range;

/// Which arithmetic evaluates the policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Arith {
    /// `f32`, exactly as the learner's SPA-CAT lookup and APT sampling.
    F32,
    /// Q16.16 fixed point ([`Fix`]), integer operations only.
    Fixed,
}

/// The operations of one policy evaluation, in `f32` (the learner's exact arithmetic) or in
/// Q16.16 (integer only), on top of [`Value`] (its constants and conversions; Q16.16 also its
/// saturating `+ − ×`).
///
/// The `f32` walk adds and multiplies with plain IEEE operations, not [`Value`]'s saturating
/// ones: it must decide exactly as the learner's [`crate::svm::LinearClassifier::predict`] and
/// [`crate::svm::RffClassifier::predict`], which compute in plain `f32` (the two differ only
/// when a score overflows, and then so must the policy).
pub(super) trait Num: Value {
    /// Below every score a classifier can produce (NaN and this value never win).
    const LOWEST: Self;
    /// A value read from a validated blob (finite). `f32`: itself; Q16.16: rounded to nearest
    /// (ties to even), saturating, by [`fix_of_f32`], integer operations only.
    fn of_blob(x: f32) -> Self;
    /// An observation given in `f64` (the host's and the simulated environments' type): `f32`:
    /// rounded to `f32`; Q16.16: rounded directly from `f64` ([`Value::from_f64`]).
    fn of_obs(x: f64) -> Self;
    /// An observation given in `f32` (a device's type), never through `f64`. `f32`: itself,
    /// so `of_obs32(x as f32) == of_obs(x)` always; Q16.16: [`fix_of_f32`], which equals
    /// `of_obs(x)` unless rounding `x` to `f32` lands on a Q16.16 rounding boundary or loses
    /// a bit Q16.16 keeps (`|x| ≥ 128`) (module documentation, "Observations in `f32`").
    fn of_obs32(x: f32) -> Self;
    /// `x` clamped to `[lo, hi]`, NaN to `lo` (as [`crate::math::clampf`]).
    #[inline]
    fn clamp(x: Self, lo: Self, hi: Self) -> Self {
        if x >= hi {
            hi
        } else if x >= lo {
            x
        } else {
            lo
        }
    }
    /// `a + b` (`f32`: plain; Q16.16: [`Value::add`], saturating).
    #[inline]
    fn plus(a: Self, b: Self) -> Self {
        Value::add(a, b)
    }
    /// `a − b` (`f32`: plain; Q16.16: [`Value::sub`], saturating).
    #[inline]
    fn minus(a: Self, b: Self) -> Self {
        Value::sub(a, b)
    }
    /// `a · b` (`f32`: plain; Q16.16: [`Value::mul`], saturating).
    #[inline]
    fn times(a: Self, b: Self) -> Self {
        Value::mul(a, b)
    }
    #[cfg(feature = "policy-rff")]
    fn cos(x: Self) -> Self;
    fn midpoint(lo: Self, hi: Self) -> f64;
    fn uniform(lo: Self, hi: Self, rng: &mut Pcg32) -> f64;
    fn integers(lo: Self, hi: Self, closed: bool) -> (i64, i64);
}

impl Num for f32 {
    const LOWEST: Self = f32::NEG_INFINITY;
    #[inline]
    fn of_blob(x: f32) -> Self {
        x
    }
    #[inline]
    fn of_obs(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn of_obs32(x: f32) -> Self {
        x
    }
    #[inline]
    fn plus(a: Self, b: Self) -> Self {
        a + b
    }
    #[inline]
    fn minus(a: Self, b: Self) -> Self {
        a - b
    }
    #[inline]
    fn times(a: Self, b: Self) -> Self {
        a * b
    }
    #[cfg(feature = "policy-rff")]
    #[inline]
    fn cos(x: Self) -> Self {
        math::cosf(x)
    }
    /// `(lo + hi)/2` as `f64` (`(f64(lo) + f64(hi))·0.5`, bit for bit), in `f32` when the sum
    /// and the halving are exact there (checked with the TwoSum error term), which saves the
    /// software `f64` addition and multiplication on an `f32`-only FPU.
    #[inline]
    fn midpoint(lo: Self, hi: Self) -> f64 {
        let s = lo + hi;
        let h = s * 0.5;
        // TwoSum: `err` is the rounding error of `s` (exact for finite operands and sum).
        let b = s - lo;
        let err = (lo - (s - b)) + (hi - b);
        if err == 0.0 && s.is_finite() && h + h == s {
            f64::from(h)
        } else {
            (f64::from(lo) + f64::from(hi)) * 0.5
        }
    }
    #[inline]
    fn uniform(lo: Self, hi: Self, rng: &mut Pcg32) -> f64 {
        rng.uniform(f64::from(lo), f64::from(hi))
    }
    #[inline]
    fn integers(lo: Self, hi: Self, closed: bool) -> (i64, i64) {
        integer_range(lo, hi, closed)
    }
}

impl Num for Fix {
    const LOWEST: Self = Fix::MIN;
    #[inline]
    fn of_blob(x: f32) -> Self {
        fix_of_f32(x)
    }
    #[inline]
    fn of_obs(x: f64) -> Self {
        <Fix as Value>::from_f64(x)
    }
    #[inline]
    fn of_obs32(x: f32) -> Self {
        fix_of_f32(x)
    }
    #[cfg(feature = "policy-rff")]
    #[inline]
    fn cos(x: Self) -> Self {
        fix_cos(x)
    }
    /// `⌊(lo + hi)/2⌋` in Q16.16 bits (no overflow: halves first).
    #[inline]
    fn midpoint(lo: Self, hi: Self) -> f64 {
        let (a, b) = (lo.to_bits(), hi.to_bits());
        fix_bits_to_f64((a >> 1) + (b >> 1) + (a & b & 1))
    }
    /// `lo + (hi − lo)·u` with `u` the top 16 bits of one draw as a Q0.16 fraction; `lo` when
    /// the result is not below `hi` (as [`Pcg32::uniform`]).
    #[inline]
    fn uniform(lo: Self, hi: Self, rng: &mut Pcg32) -> f64 {
        let u = i64::from(rng.next_u32() >> 16);
        let lo_b = i64::from(lo.to_bits());
        let hi_b = i64::from(hi.to_bits());
        let x = lo_b + (((hi_b - lo_b) * u) >> 16);
        // lo_b ≤ x < hi_b, both `i32`: the cast is exact.
        fix_bits_to_f64(if x < hi_b { x as i32 } else { lo.to_bits() })
    }
    #[inline]
    fn integers(lo: Self, hi: Self, closed: bool) -> (i64, i64) {
        let lo_b = i64::from(lo.to_bits());
        let hi_b = i64::from(hi.to_bits());
        let first = (lo_b + 0xffff) >> 16;
        let last = if closed {
            hi_b >> 16
        } else {
            ((hi_b + 0xffff) >> 16) - 1
        };
        (first, last)
    }
}

/// `x` in Q16.16, rounded to nearest with ties to even, saturating at [`Fix::MIN`] /
/// [`Fix::MAX`], NaN to zero: the value of [`Value::from_f32`] (the `fixed` crate's
/// `saturating_from_num`), computed with 32-bit integer operations on the bit pattern only
/// (cheap on a Cortex-M0, which has neither an FPU nor a 64-bit shifter).
#[inline]
pub fn fix_of_f32(x: f32) -> Fix {
    let b = x.to_bits();
    let negative = b >> 31 != 0;
    let e = (b >> 23) & 0xff;
    let frac = b & 0x7f_ffff;
    if e == 0xff {
        return match (frac, negative) {
            (0, false) => Fix::MAX,
            (0, true) => Fix::MIN,
            _ => Fix::ZERO,
        };
    }
    // |x| = m · 2^(e' − 150), i.e. m · 2^(e' − 134) Q16.16 units (e' = 1 for subnormals).
    let (m, e) = if e == 0 {
        (frac, 1)
    } else {
        (frac | 0x80_0000, e)
    };
    let magnitude = if e >= 134 {
        let up = e - 134;
        if up > 8 {
            // |x| ≥ 2^24 · 2^(up − 16) > 2^32 units: beyond the range.
            u32::MAX
        } else {
            // m < 2^24, up ≤ 8: fits in 32 bits.
            m << up
        }
    } else {
        let down = 134 - e;
        if down > 24 {
            // m / 2^down < 2^24 / 2^25 = ½ unit: rounds to zero.
            0
        } else {
            let q = m >> down;
            let rest = m & ((1 << down) - 1);
            let half = 1 << (down - 1);
            if rest > half || (rest == half && q & 1 == 1) {
                q + 1
            } else {
                q
            }
        }
    };
    if negative {
        if magnitude >= 0x8000_0000 {
            Fix::MIN
        } else {
            Fix::from_bits(-(magnitude as i32))
        }
    } else if magnitude > 0x7fff_ffff {
        Fix::MAX
    } else {
        Fix::from_bits(magnitude as i32)
    }
}

/// `cos(x)` in Q16.16 with integer operations only: `x` reduced modulo 2π to `[0, π]` (cos is
/// even and 2π-periodic), folded to `y ∈ [0, π/2]` (`cos(π − y) = −cos(y)`), then the Taylor
/// series to `y⁸` in Horner form (truncation error below `2.5e-6` at `π/2`).
/// (Feature `policy-rff`.)
#[cfg(feature = "policy-rff")]
#[inline]
pub fn fix_cos(x: Fix) -> Fix {
    const ONE: i64 = 1 << 16;
    // round(2π·2¹⁶), round(π·2¹⁶), round(π/2·2¹⁶).
    const TWO_PI: i64 = 411_775;
    const PI: i64 = 205_887;
    const HALF_PI: i64 = 102_944;
    let mut t = i64::from(x.to_bits()).rem_euclid(TWO_PI);
    if t > PI {
        t = TWO_PI - t;
    }
    let (y, negative) = if t > HALF_PI {
        (PI - t, true)
    } else {
        (t, false)
    };
    let y2 = (y * y) >> 16;
    let mut r = ONE - y2 / 56;
    r = ONE - ((y2 * r) >> 16) / 30;
    r = ONE - ((y2 * r) >> 16) / 12;
    r = ONE - ((y2 * r) >> 16) / 2;
    let r = if negative { -r } else { r };
    // |r| ≤ 1 + 2⁻¹⁶: always in range.
    Fix::from_bits(r.clamp(-ONE, ONE) as i32)
}

/// A Q16.16 bit pattern as `f64`, exactly `bits · 2⁻¹⁶`: the integer converted, then 16
/// subtracted from its exponent field (no `f64` multiplication, which a Cortex-M does in
/// software; the result of a non-zero `i32` is normal, so this is exact).
#[inline]
pub(super) fn fix_bits_to_f64(bits: i32) -> f64 {
    if bits == 0 {
        return 0.0;
    }
    f64::from_bits(f64::from(bits).to_bits() - (16u64 << 52))
}
