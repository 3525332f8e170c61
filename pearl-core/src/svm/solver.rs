//! The solver: one binary L2-regularised L1-hinge SVM by dual coordinate descent with
//! shrinking (liblinear `solve_l2r_l1l2_svc`), and the one-vs-rest fit over the classes that
//! runs it once per class (once for two classes).

use super::{MAX_CLASSES, MAX_DIM, SvmConfig};
use crate::math;
use crate::rng::Pcg32;

/// Per-sample working storage of the SVM trainer; lend at least one per sample
/// (`[SvmScratch::EMPTY; N]`). Contents on return are unspecified.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SvmScratch {
    /// Dual variable α_i of the current binary problem.
    pub(super) alpha: f64,
    /// `1 / Q_ii = 1 / ‖x̃_i‖²` (0 when `x̃_i = 0`).
    pub(super) qd: f64,
    /// Best one-vs-rest score so far (cross-validation scoring, `f32` as `predict`).
    pub(super) best: f32,
    /// Position `s` of the solver's permutation holds sample `index`.
    pub(super) index: u32,
    /// Dense class of sample i (ascending label order).
    pub(super) class: u8,
    /// Cross-validation fold of sample i.
    pub(super) fold: u8,
    /// Predicted dense class (cross-validation scoring).
    pub(super) pred: u8,
}

impl SvmScratch {
    /// An unused scratch entry.
    pub const EMPTY: SvmScratch = SvmScratch {
        alpha: 0.0,
        qd: 0.0,
        best: 0.0,
        index: 0,
        class: 0,
        fold: 0,
        pred: 0,
    };
}

/// How one binary solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolveOutcome {
    /// The projected-gradient gap fell to `tol` after this many passes.
    Converged {
        /// Passes over the data.
        iterations: u32,
    },
    /// [`SvmConfig::max_iter`] passes ran without reaching `tol`.
    IterationCap,
}

impl SolveOutcome {
    /// The worse of two outcomes (a cap beats convergence; more passes beat fewer).
    pub(super) fn worst(self, other: SolveOutcome) -> SolveOutcome {
        match (self, other) {
            (
                SolveOutcome::Converged { iterations: a },
                SolveOutcome::Converged { iterations: b },
            ) => SolveOutcome::Converged {
                iterations: a.max(b),
            },
            _ => SolveOutcome::IterationCap,
        }
    }
}

/// The feature vector of sample `i` in the row-major buffer.
#[inline]
pub(super) fn row(x: &[f32], dim: usize, i: usize) -> &[f32] {
    x.get(i * dim..i * dim + dim).unwrap_or(&[])
}

/// `w · x + w_b · B`, summed in four interleaved partial sums (a short dependency chain: the
/// solver's inner loop is latency-bound).
#[inline]
pub(super) fn score(w: &[f64; MAX_DIM], wb: f64, bias: f64, xi: &[f32]) -> f64 {
    let mut acc = [0.0f64; 4];
    let w = w.get(..xi.len()).unwrap_or(w);
    let mut xs = xi.chunks_exact(4);
    let mut ws = w.chunks_exact(4);
    for (xc, wc) in (&mut xs).zip(&mut ws) {
        for ((a, &xj), &wj) in acc.iter_mut().zip(xc).zip(wc) {
            *a += wj * f64::from(xj);
        }
    }
    for ((a, &xj), &wj) in acc.iter_mut().zip(xs.remainder()).zip(ws.remainder()) {
        *a += wj * f64::from(xj);
    }
    ((acc[0] + acc[1]) + (acc[2] + acc[3])) + wb * bias
}

/// The fields of one sample the solver's inner loop reads.
pub(super) struct Coord {
    alpha: f64,
    qd: f64,
    class: u8,
}

/// The feature matrix the solver reads: one row of `dim` features per sample, row-major.
#[derive(Clone, Copy)]
pub(super) struct Matrix<'x> {
    /// The features, `samples × dim`.
    pub(super) x: &'x [f32],
    /// Features per sample.
    pub(super) dim: usize,
}

/// What one fit's binary problems share: the fold left out (`None`: the final fit on every
/// sample), `C`, the class weights (`C_i = c · class_w[class_i]`) and the configuration.
#[derive(Clone, Copy)]
pub(super) struct FitParams<'a> {
    /// Samples whose fold is this one are left out.
    pub(super) hold_out: Option<u8>,
    /// The regularisation constant `C`.
    pub(super) c: f64,
    /// Per dense class: its weight.
    pub(super) class_w: &'a [f64; MAX_CLASSES],
    /// Bias feature, iteration cap and tolerance.
    pub(super) cfg: &'a SvmConfig,
}

/// One binary L1-hinge SVM by dual coordinate descent with shrinking (liblinear
/// `solve_l2r_l1l2_svc`, Hsieh et al. 2008 alg. 1): samples in class `positive` are `+1`, the
/// rest `−1`; samples whose fold is `hold_out` are left out; `C_i = c · class_w[class_i]`.
pub(super) fn solve_binary(
    m: Matrix<'_>,
    sc: &mut [SvmScratch],
    fit: &FitParams<'_>,
    positive: u8,
    rng: &mut Pcg32,
    w: &mut [f64; MAX_DIM],
    wb: &mut f64,
) -> SolveOutcome {
    let Matrix { x, dim } = m;
    let FitParams {
        hold_out,
        c,
        class_w,
        cfg,
    } = *fit;
    let bias = cfg.bias;
    *w = [0.0; MAX_DIM];
    *wb = 0.0;
    // The training set, as a permutation list in `index`; α = 0, w = 0.
    let mut l = 0usize;
    for i in 0..sc.len() {
        let Some(e) = sc.get_mut(i) else { break };
        e.alpha = 0.0;
        if hold_out == Some(e.fold) {
            continue;
        }
        let mut q = bias * bias;
        for &xj in row(x, dim, i) {
            q += f64::from(xj) * f64::from(xj);
        }
        // Stored as 1 / Q_ii: the update multiplies (a division would lengthen the chain).
        e.qd = if q > 0.0 { 1.0 / q } else { 0.0 };
        if let Some(slot) = sc.get_mut(l) {
            slot.index = i as u32;
        }
        l += 1;
    }
    let mut active = l;
    let mut pg_max_old = f64::INFINITY;
    let mut pg_min_old = f64::NEG_INFINITY;
    let mut iter = 0u32;
    while iter < cfg.max_iter {
        let mut pg_max_new = f64::NEG_INFINITY;
        let mut pg_min_new = f64::INFINITY;
        // Fisher–Yates over the active prefix (liblinear: j = i + rand() % (active − i)); the
        // draw is a multiply-shift (bias below 2⁻²⁰ for any set this size, no division).
        for s in 0..active {
            let j = s + ((u64::from(rng.next_u32()) * (active - s) as u64) >> 32) as usize;
            let a = sc.get(s).map_or(0, |e| e.index);
            let b = sc.get(j).map_or(0, |e| e.index);
            if let Some(e) = sc.get_mut(s) {
                e.index = b;
            }
            if let Some(e) = sc.get_mut(j) {
                e.index = a;
            }
        }
        let mut s = 0usize;
        while s < active {
            let i = sc.get(s).map_or(0, |e| e.index) as usize;
            let Some(e) = sc.get(i).map(|e| Coord {
                alpha: e.alpha,
                qd: e.qd,
                class: e.class,
            }) else {
                s += 1;
                continue;
            };
            let yi = if e.class == positive { 1.0 } else { -1.0 };
            let xi = row(x, dim, i);
            let g = yi * score(w, *wb, bias, xi) - 1.0;
            let upper = c * class_w.get(usize::from(e.class)).copied().unwrap_or(1.0);
            let mut pg = 0.0;
            if e.alpha == 0.0 {
                if g > pg_max_old {
                    // Shrink: swap sample out of the active prefix.
                    active -= 1;
                    let last = sc.get(active).map_or(0, |e| e.index);
                    if let Some(es) = sc.get_mut(s) {
                        es.index = last;
                    }
                    if let Some(ea) = sc.get_mut(active) {
                        ea.index = i as u32;
                    }
                    continue;
                } else if g < 0.0 {
                    pg = g;
                }
            } else if e.alpha == upper {
                if g < pg_min_old {
                    active -= 1;
                    let last = sc.get(active).map_or(0, |e| e.index);
                    if let Some(es) = sc.get_mut(s) {
                        es.index = last;
                    }
                    if let Some(ea) = sc.get_mut(active) {
                        ea.index = i as u32;
                    }
                    continue;
                } else if g > 0.0 {
                    pg = g;
                }
            } else {
                pg = g;
            }
            if e.qd <= 0.0 {
                // x̃_i = 0: α_i cannot move w; leave it out of the stopping test.
                pg = 0.0;
            }
            pg_max_new = pg_max_new.max(pg);
            pg_min_new = pg_min_new.min(pg);
            if math::abs(pg) > 1e-12 {
                let alpha = (e.alpha - g * e.qd).max(0.0).min(upper);
                let d = (alpha - e.alpha) * yi;
                if let Some(em) = sc.get_mut(i) {
                    em.alpha = alpha;
                }
                for (wj, &xj) in w.iter_mut().zip(xi) {
                    *wj += d * f64::from(xj);
                }
                *wb += d * bias;
            }
            s += 1;
        }
        iter += 1;
        // liblinear ≥ 2.40: besides the gap, both extremes must be small (without an equality
        // constraint, optimality is PG = 0 everywhere).
        if pg_max_new - pg_min_new <= cfg.tol
            && math::abs(pg_max_new) <= cfg.tol
            && math::abs(pg_min_new) <= cfg.tol
        {
            if active == l {
                return SolveOutcome::Converged { iterations: iter };
            }
            // Converged on the shrunk set: check once more on everything.
            active = l;
            pg_max_old = f64::INFINITY;
            pg_min_old = f64::NEG_INFINITY;
            continue;
        }
        pg_max_old = if pg_max_new <= 0.0 {
            f64::INFINITY
        } else {
            pg_max_new
        };
        pg_min_old = if pg_min_new >= 0.0 {
            f64::NEG_INFINITY
        } else {
            pg_min_new
        };
    }
    SolveOutcome::IterationCap
}

/// Trains the one-vs-rest problems for classes `0..k` (one problem when `k == 2`: class 1 is
/// the positive side and class 0 gets the negated weights) and hands each class's
/// `(w, w_B · B)` to `store`, classes in increasing order. Returns the worst outcome.
pub(super) fn fit_ovr(
    m: Matrix<'_>,
    sc: &mut [SvmScratch],
    k: usize,
    fit: &FitParams<'_>,
    rng: &mut Pcg32,
    mut store: impl FnMut(usize, &[f64], f64, &mut [SvmScratch]),
) -> SolveOutcome {
    let dim = m.dim;
    let cfg = fit.cfg;
    let mut w = [0.0f64; MAX_DIM];
    let mut wb = 0.0f64;
    let mut outcome = SolveOutcome::Converged { iterations: 0 };
    if k == 2 {
        let o = solve_binary(m, sc, fit, 1, rng, &mut w, &mut wb);
        outcome = outcome.worst(o);
        let bias = wb * cfg.bias;
        let mut neg = [0.0f64; MAX_DIM];
        for (n, &v) in neg.iter_mut().zip(&w) {
            *n = -v;
        }
        store(0, neg.get(..dim).unwrap_or(&[]), -bias, sc);
        store(1, w.get(..dim).unwrap_or(&[]), bias, sc);
    } else {
        for class in 0..k {
            let o = solve_binary(m, sc, fit, class as u8, rng, &mut w, &mut wb);
            outcome = outcome.worst(o);
            store(class, w.get(..dim).unwrap_or(&[]), wb * cfg.bias, sc);
        }
    }
    outcome
}
