//! Cross-validation: stratified folds (scikit-learn `StratifiedKFold(shuffle=False)`), the
//! cross-validated choice of `C` over [`SvmConfig::c_grid`], and the final fit with the chosen
//! `C` and the class weights.

use super::classes::Classes;
use super::solver::{FitParams, Matrix, fit_ovr, row};
use super::{MAX_CLASSES, SolveOutcome, SvmConfig, SvmError, SvmScratch};
use crate::rng::Pcg32;

/// Stratified fold assignment, scikit-learn's `StratifiedKFold(n_splits, shuffle=False)`
/// (`_make_test_folds`, scikit-learn 1.7): classes are ranked by first appearance; the sorted
/// ranks are dealt round-robin to the folds, which fixes each fold's quota per class; each
/// class's samples, in data order, fill fold 0's quota first, then fold 1's, and so on.
/// Feed the samples in data order to [`FoldPlan::next`].
pub(super) struct FoldPlan {
    s: usize,
    start_by_rank: [usize; MAX_CLASSES],
    count_by_rank: [usize; MAX_CLASSES],
    seen: [usize; MAX_CLASSES],
}

impl FoldPlan {
    pub(super) fn new(classes: &Classes, n_splits: usize) -> FoldPlan {
        let mut p = FoldPlan {
            s: n_splits.max(1),
            start_by_rank: [0; MAX_CLASSES],
            count_by_rank: [0; MAX_CLASSES],
            seen: [0; MAX_CLASSES],
        };
        for (&r, &cnt) in classes
            .appearance
            .iter()
            .zip(&classes.counts)
            .take(classes.k)
        {
            if let Some(x) = p.count_by_rank.get_mut(usize::from(r)) {
                *x = cnt as usize;
            }
        }
        let mut acc = 0;
        for (st, &cnt) in p.start_by_rank.iter_mut().zip(&p.count_by_rank) {
            *st = acc;
            acc += cnt;
        }
        p
    }

    /// Sorted-rank positions `q` in `[start_r, start_r + count_r)` with `q % s == f`: the
    /// number of class-`r` samples fold `f` tests on.
    fn quota(&self, f: usize, r: usize) -> usize {
        let s = self.s;
        let upto = |x: usize| (x + s - 1 - f) / s;
        let a = self.start_by_rank.get(r).copied().unwrap_or(0);
        let b = a + self.count_by_rank.get(r).copied().unwrap_or(0);
        upto(b) - upto(a)
    }

    /// The fold of the next sample, whose dense class is `dense`.
    pub(super) fn next(&mut self, classes: &Classes, dense: u8) -> u8 {
        let r = usize::from(
            classes
                .appearance
                .get(usize::from(dense))
                .copied()
                .unwrap_or(0),
        );
        let rank_in_class = self.seen.get(r).copied().unwrap_or(0);
        if let Some(x) = self.seen.get_mut(r) {
            *x += 1;
        }
        let mut f = 0;
        let mut filled = self.quota(0, r);
        while rank_in_class >= filled && f + 1 < self.s {
            f += 1;
            filled += self.quota(f, r);
        }
        f as u8
    }
}

/// Stratified `n_splits`-fold assignment of `labels` into `folds` (scikit-learn
/// `StratifiedKFold(n_splits, shuffle=False)`, the folds `GridSearchCV(cv=n_splits)` uses for a
/// classifier): `folds[i]` is the test fold of sample `i`.
///
/// # Errors
///
/// [`SvmError::LengthMismatch`] if `folds` is shorter than `labels`; [`SvmError::TooManyClasses`]
/// / [`SvmError::TooFewClasses`]; [`SvmError::InvalidConfig`] if `n_splits` is 0 or above 255.
pub fn stratified_folds(labels: &[u32], n_splits: usize, folds: &mut [u8]) -> Result<(), SvmError> {
    if folds.len() < labels.len() {
        return Err(SvmError::LengthMismatch);
    }
    if n_splits == 0 || n_splits > usize::from(u8::MAX) {
        return Err(SvmError::InvalidConfig);
    }
    let classes = Classes::new(labels)?;
    let mut plan = FoldPlan::new(&classes, n_splits);
    for (f, &l) in folds.iter_mut().zip(labels) {
        *f = plan.next(&classes, classes.dense(l));
    }
    Ok(())
}

/// Weights per dense class: balanced `n / (K · n_c)` or all 1.
pub(super) fn class_weights(classes: &Classes, n: usize, balanced: bool) -> [f64; MAX_CLASSES] {
    let mut w = [1.0f64; MAX_CLASSES];
    if balanced {
        for (wc, &cnt) in w.iter_mut().zip(&classes.counts).take(classes.k) {
            *wc = n as f64 / (classes.k as f64 * f64::from(cnt.max(1)));
        }
    }
    w
}

/// What [`select_and_fit`] found.
pub(super) struct CoreFit {
    pub(super) c: f64,
    pub(super) folds: u8,
    pub(super) cv_accuracy: [f64; 3],
    pub(super) cv_capped: u32,
    pub(super) outcome: SolveOutcome,
}

/// Cross-validated choice of `C` (if possible and asked for), then the final fit on every sample
/// with `store` receiving each class's weights.
pub(super) fn select_and_fit(
    x: &[f32],
    dim: usize,
    sc: &mut [SvmScratch],
    classes: &Classes,
    cfg: &SvmConfig,
    rng: &mut Pcg32,
    mut store: impl FnMut(usize, &[f64], f64),
) -> CoreFit {
    let m = Matrix { x, dim };
    let n = sc.len();
    let k = classes.k;
    let n_splits = usize::from(cfg.max_folds).min(classes.min_count() as usize);
    let mut fit = CoreFit {
        c: cfg.c_default,
        folds: 0,
        cv_accuracy: [f64::NAN; 3],
        cv_capped: 0,
        outcome: SolveOutcome::Converged { iterations: 0 },
    };
    if cfg.cross_validate && n_splits >= 2 {
        fit.folds = n_splits as u8;
        let mut plan = FoldPlan::new(classes, n_splits);
        for e in sc.iter_mut() {
            e.fold = plan.next(classes, e.class);
        }
        let cv_w = class_weights(classes, n, cfg.balanced_in_cv);
        let mut acc_sum = [0.0f64; 3];
        for f in 0..n_splits as u8 {
            for (&c, a) in cfg.c_grid.iter().zip(acc_sum.iter_mut()) {
                for e in sc.iter_mut() {
                    e.best = f32::NEG_INFINITY;
                    e.pred = 0;
                }
                let params = FitParams {
                    hold_out: Some(f),
                    c,
                    class_w: &cv_w,
                    cfg,
                };
                let o = fit_ovr(m, sc, k, &params, rng, |class, w, b, sc| {
                    for (i, e) in sc.iter_mut().enumerate() {
                        if e.fold != f {
                            continue;
                        }
                        let mut s = b;
                        for (&wj, &xj) in w.iter().zip(row(x, dim, i)) {
                            s += wj * f64::from(xj);
                        }
                        // Arg-max in class order, first on ties, NaN never wins (as `predict`).
                        let s = s as f32;
                        if s > e.best {
                            e.best = s;
                            e.pred = class as u8;
                        }
                    }
                });
                if o == SolveOutcome::IterationCap {
                    fit.cv_capped += 1;
                }
                let (mut right, mut held) = (0u32, 0u32);
                for e in sc.iter().filter(|e| e.fold == f) {
                    held += 1;
                    if e.pred == e.class {
                        right += 1;
                    }
                }
                *a += f64::from(right) / f64::from(held.max(1));
            }
        }
        let mut best = f64::NEG_INFINITY;
        for (gi, (&c, a)) in cfg.c_grid.iter().zip(acc_sum).enumerate() {
            let mean = a / n_splits as f64;
            if let Some(slot) = fit.cv_accuracy.get_mut(gi) {
                *slot = mean;
            }
            // First best wins (GridSearchCV's rank_test_score / best_index_).
            if mean > best {
                best = mean;
                fit.c = c;
            }
        }
    }
    let final_w = class_weights(classes, n, cfg.balanced);
    // The final fit uses no fold.
    for e in sc.iter_mut() {
        e.fold = u8::MAX;
    }
    let params = FitParams {
        hold_out: None,
        c: fit.c,
        class_w: &final_w,
        cfg,
    };
    fit.outcome = fit_ovr(m, sc, k, &params, rng, |c, w, b, _| store(c, w, b));
    fit
}
