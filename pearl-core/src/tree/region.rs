//! Boxes and where they are cut: the [`SplitRule`] (with its [`Midpoint`] rounding), a node's
//! [`StateBox`], and the split value of one interval (integer or real, docs/algorithm.md §1).

use crate::space::{MAX_ACTIONS, MAX_STATE_VARS, VarKind};

/// How boxes are cut.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct SplitRule {
    /// A real interval is refinable while `hi − lo > min_width` (docs/algorithm.md §1: 0.001).
    pub min_width: f32,
    /// Where a real interval is cut.
    pub midpoint: Midpoint,
    /// Action parameters that no bisection cuts: bit `j` of entry `l` freezes parameter `j`
    /// of label `l` (`AgentConfig::frozen_params`; the APT forest reads it, the SPA-CAT
    /// ignores it). All zero by default: every parameter is cut.
    pub frozen_params: [u8; MAX_ACTIONS],
}

impl SplitRule {
    /// `min_width` 0.001, exact midpoints, no frozen parameter.
    pub const DEFAULT: SplitRule = SplitRule {
        min_width: 0.001,
        midpoint: Midpoint::Exact,
        frozen_params: [0; MAX_ACTIONS],
    };
    /// A rule with the given minimum width and midpoint (no frozen parameter).
    pub const fn new(min_width: f32, midpoint: Midpoint) -> Self {
        SplitRule {
            min_width,
            midpoint,
            frozen_params: [0; MAX_ACTIONS],
        }
    }
    /// This rule with the action parameters of `masks` frozen
    /// ([`SplitRule::frozen_params`]).
    pub const fn with_frozen_params(self, masks: [u8; MAX_ACTIONS]) -> Self {
        SplitRule {
            frozen_params: masks,
            ..self
        }
    }
}

impl Default for SplitRule {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Where a real interval `[lo, hi)` is cut.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Midpoint {
    /// `(lo + hi) / 2` computed in `f64` and rounded once to `f32` (pearl's default).
    Exact,
    /// The reference's rule: the midpoint rounded to 3 decimals (`round(x·1000)/1000`, half away
    /// from zero), as `f32`. When that value is not strictly inside `(lo, hi)` the exact
    /// midpoint is used instead, so no child is ever empty.
    Round3,
}

/// The box of a node: per variable `[lo, hi)`, or `[lo, hi]` where the bound is the space's own
/// upper bound (bit `v` of `closed`). Integer variables hold the integers in the box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateBox {
    /// Number of variables.
    pub n: u8,
    /// Per variable: its kind.
    pub kinds: [VarKind; MAX_STATE_VARS],
    /// Per variable: the inclusive lower bound.
    pub lo: [f32; MAX_STATE_VARS],
    /// Per variable: the upper bound (exclusive unless closed).
    pub hi: [f32; MAX_STATE_VARS],
    /// Bit `v`: the upper bound of variable `v` is inclusive (it is the space's upper bound).
    pub closed: u32,
}

impl StateBox {
    /// Whether `s` lies in the box (lower inclusive, upper exclusive unless closed). `s` must
    /// have the box's length.
    pub fn contains(&self, s: &[f32]) -> bool {
        let n = usize::from(self.n);
        if s.len() != n {
            return false;
        }
        (0..n).all(|v| {
            let x = s.get(v).copied().unwrap_or(f32::NAN);
            let lo = self.lo.get(v).copied().unwrap_or(0.0);
            let hi = self.hi.get(v).copied().unwrap_or(0.0);
            x >= lo && (x < hi || (self.closed & (1 << v) != 0 && x <= hi))
        })
    }

    /// Whether variable `v` of this box can be cut under `rule`.
    pub fn is_refinable(&self, v: usize, rule: &SplitRule) -> bool {
        self.split_value(v, rule).is_some()
    }

    /// The value variable `v` would be cut at, if it is refinable.
    pub fn split_value(&self, v: usize, rule: &SplitRule) -> Option<f32> {
        if v >= usize::from(self.n) {
            return None;
        }
        let integer = !matches!(self.kinds.get(v)?, VarKind::Continuous);
        split_value(
            integer,
            *self.lo.get(v)?,
            *self.hi.get(v)?,
            self.closed & (1 << v) != 0,
            rule,
        )
    }
}

/// The integers `first ..= last` held by `[lo, hi)` (or `[lo, hi]` if `closed`); empty when
/// `first > last`. Shared by state boxes and APT parameter boxes.
pub(crate) fn integer_range(lo: f32, hi: f32, closed: bool) -> (i64, i64) {
    let first = crate::math::ceil(f64::from(lo)) as i64;
    let last = if closed {
        crate::math::floor(f64::from(hi)) as i64
    } else {
        (crate::math::ceil(f64::from(hi)) as i64).saturating_sub(1)
    };
    (first, last)
}

/// The split value of one interval, or `None` if it is not refinable (docs/algorithm.md §1).
///
/// Integer intervals `{a..=b}` (`b ≥ a + 1`) split at `⌊(a+b)/2⌋ + 1`; real intervals wider than
/// `min_width` split at the midpoint chosen by `rule` (strictly inside the interval).
pub(crate) fn split_value(
    integer: bool,
    lo: f32,
    hi: f32,
    closed: bool,
    rule: &SplitRule,
) -> Option<f32> {
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    if integer {
        let (a, b) = integer_range(lo, hi, closed);
        if b.saturating_sub(a) < 1 {
            return None;
        }
        let m = a.saturating_add(b).div_euclid(2);
        let t = m.saturating_add(1) as f32;
        // Each side must keep an integer: a < t ≤ b (exact for |t| < 2^24).
        (t > lo && t <= hi).then_some(t)
    } else {
        let width = f64::from(hi) - f64::from(lo);
        if width.is_nan() || width <= f64::from(rule.min_width) {
            return None;
        }
        let exact = ((f64::from(lo) + f64::from(hi)) * 0.5) as f32;
        let mid = match rule.midpoint {
            Midpoint::Exact => exact,
            Midpoint::Round3 => {
                let r = (crate::math::round(((f64::from(lo) + f64::from(hi)) * 0.5) * 1000.0)
                    / 1000.0) as f32;
                if r > lo && r < hi { r } else { exact }
            }
        };
        (mid > lo && mid < hi).then_some(mid)
    }
}
