//! The only place in pearl-core that does transcendental or rounding maths.
//!
//! Every function here is a thin wrapper over [`libm`], so results are bit-identical on the host
//! (x86_64) and on Cortex-M targets, whatever else the build links in. Method syntax such as
//! `x.sqrt()` is never used in this crate: when a workspace build turns `std` on, those methods
//! silently resolve to the platform's maths library, which can differ from `libm` by an ulp.
//!
//! The [`Value`] trait is the number type of Q-values and TD(λ) arithmetic; it is implemented for
//! `f32` and for the Q16.16 fixed-point type [`Fix`] (`fixed::types::I16F16`), both with
//! saturating arithmetic, so no reward, α, γ or λ can overflow, panic or turn a Q value into an
//! infinity or a NaN.

pub use fixed::types::I16F16 as Fix;

/// `sqrt` in `f64` (libm).
#[inline]
pub fn sqrt(x: f64) -> f64 {
    libm::sqrt(x)
}
/// `sqrt` in `f32` (libm).
#[inline]
pub fn sqrtf(x: f32) -> f32 {
    libm::sqrtf(x)
}
/// `|x|` in `f64`.
#[inline]
pub fn abs(x: f64) -> f64 {
    libm::fabs(x)
}
/// `|x|` in `f32`.
#[inline]
pub fn absf(x: f32) -> f32 {
    libm::fabsf(x)
}
/// `floor` in `f64`.
#[inline]
pub fn floor(x: f64) -> f64 {
    libm::floor(x)
}
/// `floor` in `f32`.
#[inline]
pub fn floorf(x: f32) -> f32 {
    libm::floorf(x)
}
/// `ceil` in `f64`.
#[inline]
pub fn ceil(x: f64) -> f64 {
    libm::ceil(x)
}
/// Round half away from zero, `f64`.
#[inline]
pub fn round(x: f64) -> f64 {
    libm::round(x)
}
/// `sin` in `f64`.
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}
/// `cos` in `f64`.
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}
/// `cos` in `f32`.
#[inline]
pub fn cosf(x: f32) -> f32 {
    libm::cosf(x)
}
/// `atan2(y, x)` in `f64`.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    libm::atan2(y, x)
}
/// `acos` in `f64`.
#[inline]
pub fn acos(x: f64) -> f64 {
    libm::acos(x)
}
/// `e^x` in `f64`.
#[inline]
pub fn exp(x: f64) -> f64 {
    libm::exp(x)
}
/// Natural logarithm in `f64`.
#[inline]
pub fn ln(x: f64) -> f64 {
    libm::log(x)
}
/// `x^y` in `f64`.
#[inline]
pub fn pow(x: f64, y: f64) -> f64 {
    libm::pow(x, y)
}
/// `sqrt(x² + y²)` in `f64` without undue overflow (libm `hypot`).
#[inline]
pub fn hypot(x: f64, y: f64) -> f64 {
    libm::hypot(x, y)
}
/// `x` clamped to `[lo, hi]`; NaN maps to `lo`.
#[inline]
pub fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    if x >= hi {
        hi
    } else if x >= lo {
        x
    } else {
        lo
    }
}
/// `x` clamped to `[lo, hi]` in `f32`; NaN maps to `lo`.
#[inline]
pub fn clampf(x: f32, lo: f32, hi: f32) -> f32 {
    if x >= hi {
        hi
    } else if x >= lo {
        x
    } else {
        lo
    }
}

/// The number type of Q-values, TD errors and traces.
///
/// Implemented for `f32` and for [`Fix`] (Q16.16). All arithmetic is total: every result
/// saturates at the type's range instead of overflowing (`f32`: ±[`f32::MAX`], never an
/// infinity; Q16.16: ±32 768), and conversion of a NaN gives zero, so the TD(λ) update never
/// panics and never produces an infinite or NaN Q value, whatever its inputs. A result inside
/// the range is exactly the plain operation's, so saturation changes nothing in a run whose
/// values stay in range; [`Value::is_saturated`] tells a value that hit the limit (the agent
/// counts those).
pub trait Value: Copy + PartialOrd + PartialEq + Default + core::fmt::Debug {
    /// The additive identity.
    const ZERO: Self;
    /// The multiplicative identity.
    const ONE: Self;
    /// The largest value (the saturation limit; the smallest is its negation, or
    /// [`Fix::MIN`] for Q16.16).
    const MAX: Self;
    /// Converts from `f32`, saturating at the type's range (NaN gives zero).
    fn from_f32(x: f32) -> Self;
    /// Converts from `f64`, saturating at the type's range (NaN gives zero).
    fn from_f64(x: f64) -> Self;
    /// Converts to `f32` (exact for Q16.16 values up to rounding of the last bits).
    fn to_f32(self) -> f32;
    /// `self + rhs`, saturating.
    fn add(self, rhs: Self) -> Self;
    /// `self - rhs`, saturating.
    fn sub(self, rhs: Self) -> Self;
    /// `self * rhs`, saturating.
    fn mul(self, rhs: Self) -> Self;
    /// The larger of the two (the first on ties).
    #[inline]
    fn max(self, rhs: Self) -> Self {
        if rhs > self { rhs } else { self }
    }
    /// `true` when the value sits at the type's limit (a saturated result).
    fn is_saturated(self) -> bool;
}

/// `x` saturated to ±[`f32::MAX`] (an infinity becomes the limit; NaN passes unchanged, and
/// arises only from NaN or infinite operands, which [`Value`] never produces).
#[inline]
fn saturate_f32(x: f32) -> f32 {
    x.clamp(-f32::MAX, f32::MAX)
}

impl Value for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const MAX: Self = f32::MAX;
    #[inline]
    fn from_f32(x: f32) -> Self {
        if x.is_nan() { 0.0 } else { saturate_f32(x) }
    }
    #[inline]
    fn from_f64(x: f64) -> Self {
        if x.is_nan() {
            0.0
        } else {
            saturate_f32(x as f32)
        }
    }
    #[inline]
    fn to_f32(self) -> f32 {
        self
    }
    #[inline]
    fn add(self, rhs: Self) -> Self {
        saturate_f32(self + rhs)
    }
    #[inline]
    fn sub(self, rhs: Self) -> Self {
        saturate_f32(self - rhs)
    }
    #[inline]
    fn mul(self, rhs: Self) -> Self {
        saturate_f32(self * rhs)
    }
    #[inline]
    fn is_saturated(self) -> bool {
        !(self < f32::MAX && self > -f32::MAX)
    }
}

impl Value for Fix {
    const ZERO: Self = Fix::ZERO;
    const ONE: Self = Fix::ONE;
    const MAX: Self = Fix::MAX;
    #[inline]
    fn from_f32(x: f32) -> Self {
        if x.is_nan() {
            Fix::ZERO
        } else {
            Fix::saturating_from_num(x)
        }
    }
    #[inline]
    fn from_f64(x: f64) -> Self {
        if x.is_nan() {
            Fix::ZERO
        } else {
            Fix::saturating_from_num(x)
        }
    }
    #[inline]
    fn to_f32(self) -> f32 {
        self.to_num::<f32>()
    }
    #[inline]
    fn add(self, rhs: Self) -> Self {
        self.saturating_add(rhs)
    }
    #[inline]
    fn sub(self, rhs: Self) -> Self {
        self.saturating_sub(rhs)
    }
    #[inline]
    fn mul(self, rhs: Self) -> Self {
        self.saturating_mul(rhs)
    }
    #[inline]
    fn is_saturated(self) -> bool {
        self == Fix::MAX || self == Fix::MIN
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_saturates_instead_of_overflowing() {
        let big = Fix::from_f32(30_000.0);
        assert_eq!(big.add(big), Fix::MAX);
        assert_eq!(Fix::from_f32(-30_000.0).sub(big), Fix::MIN);
        assert_eq!(big.mul(big), Fix::MAX);
        assert_eq!(Fix::from_f64(1e12), Fix::MAX);
        assert_eq!(Fix::from_f64(f64::NAN), Fix::ZERO);
        assert_eq!(<f32 as Value>::from_f64(f64::NAN), 0.0);
        assert!(Fix::MAX.is_saturated() && Fix::MIN.is_saturated());
        assert!(!Fix::from_f32(30_000.0).is_saturated());
    }

    #[test]
    fn f32_saturates_at_its_range_and_never_gives_an_infinity() {
        let v = <f32 as Value>::from_f64(1e300);
        assert_eq!(v, f32::MAX);
        assert_eq!(<f32 as Value>::from_f64(f64::NEG_INFINITY), -f32::MAX);
        assert_eq!(<f32 as Value>::from_f32(f32::INFINITY), f32::MAX);
        assert_eq!(v.add(v), f32::MAX);
        assert_eq!(v.mul(v), f32::MAX);
        assert_eq!((-v).sub(v), -f32::MAX);
        assert!(v.is_saturated() && (-v).is_saturated());
        // Inside the range the result is the plain operation's, bit for bit.
        let (a, b) = (0.1f32, 0.7f32);
        assert_eq!(a.add(b).to_bits(), (a + b).to_bits());
        assert_eq!(a.sub(b).to_bits(), (a - b).to_bits());
        assert_eq!(a.mul(b).to_bits(), (a * b).to_bits());
        assert!(!(1e38f32).is_saturated());
    }

    #[test]
    fn clamp_handles_nan_and_edges() {
        assert_eq!(clamp(f64::NAN, -1.0, 1.0), -1.0);
        assert_eq!(clamp(2.0, -1.0, 1.0), 1.0);
        assert_eq!(clamp(-2.0, -1.0, 1.0), -1.0);
        assert_eq!(clampf(0.5, -1.0, 1.0), 0.5);
    }
}
