//! Paired tests over trials: the Wilcoxon signed-rank test as `scipy.stats.wilcoxon` computes it.
//!
//! [`wilcoxon`] matches `scipy.stats.wilcoxon(x, y, zero_method="wilcox", correction=True,
//! alternative="two-sided", method="auto")` of scipy 1.17.1 (checked against it by
//! `pearl-host/tests/wilcoxon.rs` on the fixture `pearl-host/tests/data/wilcoxon.csv`):
//!
//! - the differences `d = x − y` that are exactly zero are dropped before ranking (`"wilcox"`);
//!   the others are ranked by `|d|`, ties getting their average rank; `r⁺` and `r⁻` are the rank
//!   sums of the positive and negative differences, the statistic is `W = min(r⁺, r⁻)`;
//! - with `n` pairs (zeros included, as scipy counts them): `n > 50` takes the normal
//!   approximation; otherwise, without ties or zeros, the exact null distribution of `r⁺`;
//!   otherwise, with `n ≤ 13`, the exact permutation test over all `2ⁿ` sign flips (scipy's
//!   `PermutationMethod`, deterministic there); otherwise the normal approximation;
//! - the normal approximation: `z = (r⁺ − m)/s` with `m = k(k+1)/4`, `s² = (k(k+1)(2k+1) −
//!   Σ(t³ − t)/2)/24` over the `k` non-zero differences and their tie groups of size `t`, the
//!   continuity correction `z − sign(z)·0.5/s`, and `p = erfc(|z|/√2)`. With every difference
//!   zero and `n > 13`, `s = 0` and `p` is NaN, as in scipy.
//!
//! Note that scipy's own default is `correction=False`; the report uses the continuity
//! correction.

/// Which of scipy's routes computed the p-value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Route {
    /// The exact null distribution of `r⁺` (n ≤ 50, no ties, no zeros).
    Exact,
    /// The exact permutation test over all sign flips (n ≤ 13 with ties or zeros).
    Permutation,
    /// The normal approximation with tie and continuity correction.
    Asymptotic,
}

impl Route {
    /// scipy's name of the route: `exact`, `permutation`, `asymptotic`.
    pub fn as_str(self) -> &'static str {
        match self {
            Route::Exact => "exact",
            Route::Permutation => "permutation",
            Route::Asymptotic => "asymptotic",
        }
    }
}

/// The result of [`wilcoxon`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wilcoxon {
    /// Pairs, zeros included.
    pub n: usize,
    /// Pairs whose difference is not zero (the ones ranked).
    pub n_nonzero: usize,
    /// Rank sum of the positive differences.
    pub r_plus: f64,
    /// Rank sum of the negative differences.
    pub r_minus: f64,
    /// `min(r⁺, r⁻)`, scipy's two-sided statistic.
    pub statistic: f64,
    /// The two-sided p-value (NaN when every difference is zero and `n > 13`, as scipy).
    pub p: f64,
    /// How `p` was computed.
    pub route: Route,
}

/// The largest `n` for which scipy's `method="auto"` considers an exact null distribution.
pub const EXACT_MAX_N: usize = 50;
/// The largest `n` for which scipy runs the exact permutation test (2ⁿ ≤ 9 999 resamples).
pub const PERMUTATION_MAX_N: usize = 13;

/// Average ranks (1-based) of `v` (all finite), and the sizes of its tie groups.
fn average_ranks(v: &[f64]) -> (Vec<f64>, Vec<usize>) {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut ranks = vec![0.0; v.len()];
    let mut ties = Vec::new();
    let mut i = 0;
    while i < idx.len() {
        let mut j = i + 1;
        while j < idx.len() && v[idx[j]] == v[idx[i]] {
            j += 1;
        }
        // Positions i..j (0-based) share the average of the ranks i+1..=j.
        let r = (i + 1 + j) as f64 / 2.0;
        for &k in &idx[i..j] {
            ranks[k] = r;
        }
        ties.push(j - i);
        i = j;
    }
    (ranks, ties)
}

/// Counts of the null distribution of `r⁺` for `n` untied ranks: `c[k]` subsets of `1..=n`
/// sum to `k` (exact in `u64` for `n ≤ 50`).
fn exact_counts(n: usize) -> Vec<u64> {
    let max = n * (n + 1) / 2;
    let mut c = vec![0u64; max + 1];
    c[0] = 1;
    for r in 1..=n {
        for k in (r..=max).rev() {
            c[k] += c[k - r];
        }
    }
    c
}

/// The standard normal's upper tail doubled, `2·P(Z > |z|) = erfc(|z|/√2)`.
fn two_sided_normal(z: f64) -> f64 {
    libm::erfc(libm::fabs(z) / core::f64::consts::SQRT_2)
}

/// The Wilcoxon signed-rank test on the paired differences `d` (see the module text). Rank
/// sums start from +0.0, so an empty sum is 0, not −0.
/// `None` when `d` is empty or holds a non-finite value.
pub fn wilcoxon(d: &[f64]) -> Option<Wilcoxon> {
    if d.is_empty() || d.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let n = d.len();
    let nonzero: Vec<f64> = d.iter().copied().filter(|&x| x != 0.0).collect();
    let k = nonzero.len();
    let abs: Vec<f64> = nonzero.iter().map(|&x| libm::fabs(x)).collect();
    let (ranks, ties) = average_ranks(&abs);
    let r_plus: f64 = nonzero
        .iter()
        .zip(&ranks)
        .filter(|(x, _)| **x > 0.0)
        .fold(0.0, |acc, (_, r)| acc + r);
    let r_minus: f64 = nonzero
        .iter()
        .zip(&ranks)
        .filter(|(x, _)| **x < 0.0)
        .fold(0.0, |acc, (_, r)| acc + r);
    let has_ties = ties.iter().any(|&t| t > 1);
    let has_zeros = k < n;
    let route = if n > EXACT_MAX_N {
        Route::Asymptotic
    } else if !has_ties && !has_zeros {
        Route::Exact
    } else if n <= PERMUTATION_MAX_N {
        Route::Permutation
    } else {
        Route::Asymptotic
    };
    let p = match route {
        Route::Exact => {
            let c = exact_counts(k);
            let total = (1u64 << k) as f64;
            // r⁺ is an integer here (no ties); scipy rounds down for sf, up for cdf.
            let lo = libm::floor(r_plus) as usize;
            let hi = libm::ceil(r_plus) as usize;
            let sf: u64 = c.iter().skip(lo).sum();
            let cdf: u64 = c.iter().take(hi + 1).sum();
            (2.0 * (sf.min(cdf) as f64 / total)).min(1.0)
        }
        Route::Permutation => {
            // Every sign flip of the non-zero differences (a flipped zero is the same sample,
            // so each pattern stands for 2^(n−k) of scipy's 2^n; the ratios are equal).
            let eps = f64::EPSILON * 100.0;
            let gamma = libm::fabs(eps * r_plus);
            let (mut less, mut greater) = (0u64, 0u64);
            for mask in 0u32..(1u32 << k) {
                let s: f64 = ranks
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| mask & (1 << i) != 0)
                    .fold(0.0, |acc, (_, r)| acc + r);
                if s <= r_plus + gamma {
                    less += 1;
                }
                if s >= r_plus - gamma {
                    greater += 1;
                }
            }
            let total = (1u64 << k) as f64;
            (2.0 * (less.min(greater) as f64 / total)).clamp(0.0, 1.0)
        }
        Route::Asymptotic => {
            let kf = k as f64;
            let mn = kf * (kf + 1.0) * 0.25;
            let tie: f64 = ties
                .iter()
                .map(|&t| {
                    let t = t as f64;
                    t * t * t - t
                })
                .sum();
            let se = libm::sqrt((kf * (kf + 1.0) * (2.0 * kf + 1.0) - tie / 2.0) / 24.0);
            let z = (r_plus - mn) / se;
            let sign = if z > 0.0 {
                1.0
            } else if z < 0.0 {
                -1.0
            } else if z == 0.0 {
                0.0
            } else {
                f64::NAN
            };
            two_sided_normal(z - sign * 0.5 / se)
        }
    };
    Some(Wilcoxon {
        n,
        n_nonzero: k,
        r_plus,
        r_minus,
        statistic: r_plus.min(r_minus),
        p,
        route,
    })
}

/// The median of `xs` (the mean of the two middle values for an even count); `None` when
/// empty.
pub fn median(xs: &[f64]) -> Option<f64> {
    if xs.is_empty() {
        return None;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    Some(if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranks_average_ties() {
        let (r, t) = average_ranks(&[3.0, 1.0, 3.0, 2.0]);
        assert_eq!(r, vec![3.5, 1.0, 3.5, 2.0]);
        assert_eq!(t, vec![1, 1, 2]);
    }

    #[test]
    fn exact_counts_sum_to_two_to_the_n() {
        for n in [0usize, 1, 5, 50] {
            let c = exact_counts(n);
            assert_eq!(c.iter().sum::<u64>(), 1u64 << n, "n = {n}");
            assert_eq!(c.len(), n * (n + 1) / 2 + 1);
        }
        assert_eq!(exact_counts(3), vec![1, 1, 1, 2, 1, 1, 1]);
    }

    #[test]
    fn all_positive_is_the_smallest_exact_p() {
        let d: Vec<f64> = (1..=10).map(f64::from).collect();
        let w = wilcoxon(&d).unwrap();
        assert_eq!(w.route, Route::Exact);
        assert_eq!(w.statistic, 0.0);
        assert_eq!(w.r_plus, 55.0);
        assert_eq!(w.p, 2.0 / 1024.0);
    }

    #[test]
    fn empty_and_nan_are_refused() {
        assert_eq!(wilcoxon(&[]), None);
        assert_eq!(wilcoxon(&[1.0, f64::NAN]), None);
    }

    #[test]
    fn medians() {
        assert_eq!(median(&[]), None);
        assert_eq!(median(&[3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), Some(2.5));
    }
}
