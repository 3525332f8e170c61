//! Unit tests of the SVM: folds, cross-validation, the solver's score, features, errors.

use core::f64::consts::PI;

use super::classes::Classes;
use super::rff::normal;
use super::solver::{FitParams, Matrix, fit_ovr, score};
use super::train::fit_normalisation;
use super::*;
use crate::math;
use crate::rng::Pcg32;
use std::vec;
use std::vec::Vec;

fn train(
    rows: &[[f32; 2]],
    labels: &[u32],
    cfg: &SvmConfig,
) -> Result<(LinearClassifier, TrainReport), SvmError> {
    let n = rows.len();
    let mut sc = vec![SvmScratch::EMPTY; n];
    let mut feat = vec![0.0f32; n * 2];
    let mut out = LinearClassifier::EMPTY;
    let mut rng = Pcg32::new(7, 11);
    let r = train_linear(
        TrainSet {
            rows,
            n_vars: 2,
            labels,
        },
        cfg,
        &mut sc,
        &mut feat,
        &mut rng,
        &mut out,
    )?;
    Ok((out, r))
}

#[test]
fn folds_match_sklearn_round_robin_blocks() {
    // sklearn StratifiedKFold(3).split on y = [0]*3 + [1]*7: test folds
    // [0,1,2, 0,0,0,1,1,2,2] (quota per fold: class 0 → 1,1,1; class 1 → 3,2,2).
    let y = [0, 0, 0, 1, 1, 1, 1, 1, 1, 1];
    let mut f = [9u8; 10];
    stratified_folds(&y, 3, &mut f).unwrap();
    assert_eq!(f, [0, 1, 2, 0, 0, 0, 1, 1, 2, 2]);
    // Classes are ranked by first appearance, not by value: y = [1,1,0,0,0,1], 2 folds.
    // Sorted ranks [0,0,0,1,1,1] dealt to folds 0/1: rank 0 (label 1) quotas 2,1; rank 1
    // (label 0) quotas 1,2.
    let y = [1, 1, 0, 0, 0, 1];
    let mut f = [9u8; 6];
    stratified_folds(&y, 2, &mut f).unwrap();
    assert_eq!(f, [0, 0, 0, 1, 1, 1]);
    assert_eq!(
        stratified_folds(&y, 0, &mut f),
        Err(SvmError::InvalidConfig)
    );
    assert_eq!(
        stratified_folds(&y, 2, &mut [0u8; 3]),
        Err(SvmError::LengthMismatch)
    );
}

#[test]
fn fold_count_is_min_of_five_and_smallest_class() {
    let cfg = SvmConfig::new();
    let mk = |n0: usize, n1: usize| {
        let mut rows = Vec::new();
        let mut y = Vec::new();
        for i in 0..n0 {
            rows.push([0.1 * i as f32 / n0 as f32, 0.5]);
            y.push(3);
        }
        for i in 0..n1 {
            rows.push([0.9 + 0.1 * i as f32 / n1 as f32, 0.2 * (i % 3) as f32]);
            y.push(8);
        }
        (rows, y)
    };
    let (r, y) = mk(3, 40);
    assert_eq!(train(&r, &y, &cfg).unwrap().1.folds, 3);
    let (r, y) = mk(7, 9);
    assert_eq!(train(&r, &y, &cfg).unwrap().1.folds, 5);
    let (r, y) = mk(1, 10);
    let (_, rep) = train(&r, &y, &cfg).unwrap();
    assert_eq!(rep.folds, 0);
    assert_eq!(rep.c, 1.0);
    assert!(rep.cv_accuracy.iter().all(|a| a.is_nan()));
}

#[test]
fn cv_ties_pick_the_first_c() {
    // Well separated: every C scores 1.0 in every fold, so GridSearchCV keeps C = 0.1.
    let mut rows = Vec::new();
    let mut y = Vec::new();
    for i in 0..30 {
        let t = i as f32 / 29.0;
        rows.push([0.2 * t, t]);
        y.push(0);
        rows.push([0.8 + 0.2 * t, t]);
        y.push(1);
    }
    let (clf, rep) = train(&rows, &y, &SvmConfig::new()).unwrap();
    assert_eq!(rep.cv_accuracy, [1.0; 3]);
    assert_eq!(rep.c, 0.1);
    assert_eq!(rep.folds, 5);
    assert_eq!(rep.train_accuracy, 1.0);
    assert_eq!(&rep.class_map[..2], &[0, 1]);
    assert!(matches!(rep.outcome, SolveOutcome::Converged { .. }));
    for (r, &l) in rows.iter().zip(&y) {
        assert_eq!(clf.predict(r) as u32, l);
    }
}

#[test]
fn cv_accuracy_matches_an_independent_recomputation() {
    // Overlapping classes, so the three C values score differently. Recompute each fold's
    // accuracy from `stratified_folds`, the private solver and a `LinearClassifier`'s f32
    // prediction, consuming the generator in the same order as `select_and_fit`.
    let mut g = Pcg32::new(1, 2);
    let mut rows = Vec::new();
    let mut y = Vec::new();
    for i in 0..90 {
        let c = (i % 3) as u32;
        let cx = [0.2f64, 0.5, 0.8][c as usize];
        rows.push([(cx + 0.25 * normal(&mut g)) as f32, g.next_f64() as f32]);
        y.push(c);
    }
    let cfg = SvmConfig::new();
    let (_, rep) = train(&rows, &y, &cfg).unwrap();
    assert_eq!(rep.folds, 5);

    // Independent path.
    let n = rows.len();
    let classes = Classes::new(&y).unwrap();
    let mut norm = LinearClassifier::EMPTY;
    let nf =
        fit_normalisation(&rows, 2, &mut norm.vars, &mut norm.offset, &mut norm.scale).unwrap();
    norm.n_features = nf;
    let mut x = vec![0.0f32; n * 2];
    for (ch, r) in x.chunks_exact_mut(2).zip(&rows) {
        norm.features(r, ch);
    }
    let mut folds = vec![0u8; n];
    stratified_folds(&y, 5, &mut folds).unwrap();
    let mut sc = vec![SvmScratch::EMPTY; n];
    for ((e, &l), &f) in sc.iter_mut().zip(&y).zip(&folds) {
        e.class = classes.dense(l);
        e.fold = f;
    }
    let ones = [1.0f64; MAX_CLASSES];
    let mut rng = Pcg32::new(7, 11);
    let mut sums = [0.0f64; 3];
    for f in 0..5u8 {
        for (gi, &c) in C_GRID.iter().enumerate() {
            let mut clf = norm.clone();
            clf.n_classes = 3;
            let params = FitParams {
                hold_out: Some(f),
                c,
                class_w: &ones,
                cfg: &cfg,
            };
            let m = Matrix { x: &x, dim: 2 };
            fit_ovr(m, &mut sc, 3, &params, &mut rng, |k, w, b, _| {
                for (o, &v) in clf.weights[k].iter_mut().zip(w) {
                    *o = v as f32;
                }
                clf.bias[k] = b as f32;
            });
            let (mut right, mut total) = (0, 0);
            for i in (0..n).filter(|&i| folds[i] == f) {
                total += 1;
                if clf.predict(&rows[i]) as u32 == y[i] {
                    right += 1;
                }
            }
            sums[gi] += right as f64 / total as f64;
        }
    }
    for gi in 0..3 {
        let mean = sums[gi] / 5.0;
        assert!(
            (mean - rep.cv_accuracy[gi]).abs() < 1e-12,
            "C={}: {mean} vs {}",
            C_GRID[gi],
            rep.cv_accuracy[gi]
        );
    }
    // The chosen C is the first best.
    let best = rep
        .cv_accuracy
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    let first = rep.cv_accuracy.iter().position(|&a| a == best).unwrap();
    assert_eq!(rep.c, C_GRID[first]);
}

#[test]
fn score_is_the_dot_product_in_every_dimension() {
    let mut w = [0.0f64; MAX_DIM];
    for (j, wj) in w.iter_mut().enumerate() {
        *wj = 0.5 + j as f64;
    }
    for dim in 0..=MAX_DIM {
        let x: Vec<f32> = (0..dim).map(|j| 1.0 + 0.25 * j as f32).collect();
        let plain: f64 = 0.75 * 2.0
            + x.iter()
                .zip(&w)
                .map(|(&xj, &wj)| wj * f64::from(xj))
                .sum::<f64>();
        let got = score(&w, 0.75, 2.0, &x);
        assert!(
            (got - plain).abs() <= 1e-9 * plain.abs(),
            "dim {dim}: {got} vs {plain}"
        );
    }
}

#[test]
fn features_use_predict_arithmetic() {
    let mut clf = LinearClassifier::EMPTY;
    clf.n_features = 2;
    clf.n_classes = 2;
    clf.vars[0] = 2;
    clf.vars[1] = 0;
    clf.offset = [0.5; MAX_STATE_VARS];
    clf.scale = [3.0; MAX_STATE_VARS];
    clf.weights[1][0] = 1.0;
    clf.bias[1] = -0.2;
    let mut x = [0.0f32; 4];
    assert_eq!(clf.features(&[1.0, 9.0, 0.6], &mut x), 2);
    assert_eq!(x[..2], [(0.6f32 - 0.5) * 3.0, (1.0f32 - 0.5) * 3.0]);
    assert_eq!(clf.predict(&[1.0, 9.0, 0.6]), 1);
    assert_eq!(clf.predict(&[1.0, 9.0, 0.5]), 0);
}

#[test]
fn errors_and_skips() {
    let cfg = SvmConfig::new();
    assert_eq!(
        train(&[[0.0, 0.0]], &[0], &cfg).unwrap_err(),
        SvmError::TooFewSamples
    );
    assert_eq!(
        train(&[[0.0, 0.0], [1.0, 1.0]], &[0, 0], &cfg).unwrap_err(),
        SvmError::TooFewClasses
    );
    assert_eq!(
        train(&[[0.5, 0.5], [0.5, 0.5]], &[0, 1], &cfg).unwrap_err(),
        SvmError::NoFeatures
    );
    assert_eq!(
        train(&[[0.5, f32::NAN], [0.5, 0.5]], &[0, 1], &cfg).unwrap_err(),
        SvmError::NonFinite(0)
    );
    let rows: Vec<[f32; 2]> = (0..21).map(|i| [i as f32, 0.0]).collect();
    let y: Vec<u32> = (0..21).collect();
    assert_eq!(
        train(&rows, &y, &cfg).unwrap_err(),
        SvmError::TooManyClasses
    );
    let mut bad = cfg;
    bad.tol = 0.0;
    assert_eq!(
        train(&[[0.0, 0.0], [1.0, 1.0]], &[0, 1], &bad).unwrap_err(),
        SvmError::InvalidConfig
    );
    // Zero-capacity storage.
    let mut out = LinearClassifier::EMPTY;
    let mut rng = Pcg32::new(0, 0);
    let rows = [[0.0f32, 0.0], [1.0, 1.0]];
    assert_eq!(
        train_linear(
            TrainSet {
                rows: &rows,
                n_vars: 2,
                labels: &[0, 1]
            },
            &cfg,
            &mut [],
            &mut [0.0; 4],
            &mut rng,
            &mut out
        ),
        Err(SvmError::ScratchTooSmall { needed: 2, got: 0 })
    );
    assert_eq!(
        train_linear(
            TrainSet {
                rows: &rows,
                n_vars: 2,
                labels: &[0, 1]
            },
            &cfg,
            &mut [SvmScratch::EMPTY; 2],
            &mut [],
            &mut rng,
            &mut out
        ),
        Err(SvmError::FeaturesTooSmall { needed: 4, got: 0 })
    );
    // A tiny class that no region wins: 1 point of class 2 inside class 0's cloud, with
    // unbalanced weights and a small C, so only classes 0 and 1 are predicted.
    let mut rows = Vec::new();
    let mut y = Vec::new();
    for i in 0..20 {
        let t = i as f32 / 19.0;
        rows.push([0.3 * t, t]);
        y.push(0);
        rows.push([0.7 + 0.3 * t, t]);
        y.push(1);
    }
    rows.push([0.15, 0.5]);
    y.push(2);
    let mut c = cfg;
    c.balanced = false;
    c.cross_validate = false;
    c.c_default = 0.1;
    let (clf, rep) = train(&rows, &y, &c).unwrap();
    assert_eq!(rep.n_classes, 2);
    assert_eq!(clf.n_classes, 2);
    assert_eq!(&rep.class_map[..2], &[0, 1]);
    assert!(clf.weights[2].iter().all(|&w| w == 0.0));
    // Only one class survives: the split is skipped and `out` is cleared.
    let rows2 = [[0.0f32, 0.0], [0.1, 0.0], [0.2, 0.0], [1.0, 0.0]];
    let mut c2 = cfg;
    c2.cross_validate = false;
    c2.balanced = false;
    c2.c_default = 1e-4;
    let mut sc = [SvmScratch::EMPTY; 4];
    let mut feat = [0.0f32; 8];
    let r = train_linear(
        TrainSet {
            rows: &rows2,
            n_vars: 2,
            labels: &[0, 0, 0, 1],
        },
        &c2,
        &mut sc,
        &mut feat,
        &mut rng,
        &mut out,
    );
    assert_eq!(r, Err(SvmError::OneClassPredicted));
    assert_eq!(out, LinearClassifier::EMPTY);
}

#[test]
fn iteration_cap_is_reported() {
    let mut g = Pcg32::new(5, 5);
    let rows: Vec<[f32; 2]> = (0..200).map(|_| [g.next_f32(), g.next_f32()]).collect();
    let y: Vec<u32> = (0..200).map(|_| g.below(2)).collect();
    let mut cfg = SvmConfig::new();
    cfg.cross_validate = false;
    cfg.c_default = 1000.0;
    cfg.max_iter = 2;
    cfg.tol = 1e-9;
    match train(&rows, &y, &cfg) {
        Ok((_, rep)) => assert_eq!(rep.outcome, SolveOutcome::IterationCap),
        Err(e) => assert_eq!(e, SvmError::OneClassPredicted),
    }
}

#[test]
fn rff_learns_a_ring() {
    // Inner disc vs outer ring: no linear boundary exists; an RBF one does.
    let mut g = Pcg32::new(3, 9);
    let mut rows = Vec::new();
    let mut y = Vec::new();
    for i in 0..300 {
        let inner = i % 2 == 0;
        let r = if inner {
            0.3 * g.next_f64()
        } else {
            0.6 + 0.3 * g.next_f64()
        };
        let a = 2.0 * PI * g.next_f64();
        rows.push([(r * math::cos(a)) as f32, (r * math::sin(a)) as f32]);
        y.push(u32::from(!inner));
    }
    let n = rows.len();
    let cfg = SvmConfig::new();
    let rff = RffConfig {
        components: 32,
        gamma: Gamma::Scale,
    };
    let mut sc = vec![SvmScratch::EMPTY; n];
    let mut feat = vec![0.0f32; n * MAX_RFF];
    let mut out = RffClassifier::EMPTY;
    let mut rng = Pcg32::new(1, 1);
    let rep = train_rff(
        TrainSet {
            rows: &rows,
            n_vars: 2,
            labels: &y,
        },
        &cfg,
        &rff,
        &mut sc,
        &mut feat,
        &mut rng,
        &mut out,
    )
    .unwrap();
    assert!(rep.train_accuracy > 0.95, "{rep:?}");
    assert!(rep.gamma > 0.0);
    // The linear SVM cannot do this.
    let (_, lin) = train(&rows, &y, &cfg).unwrap_or((LinearClassifier::EMPTY, rep));
    assert!(lin.train_accuracy < 0.8 || lin.n_classes < 2);
    // Deterministic given the generator state.
    let mut out2 = RffClassifier::EMPTY;
    let mut rng2 = Pcg32::new(1, 1);
    train_rff(
        TrainSet {
            rows: &rows,
            n_vars: 2,
            labels: &y,
        },
        &cfg,
        &rff,
        &mut sc,
        &mut feat,
        &mut rng2,
        &mut out2,
    )
    .unwrap();
    assert_eq!(out, out2);
    let bad = RffConfig {
        components: 0,
        gamma: Gamma::Scale,
    };
    assert_eq!(
        train_rff(
            TrainSet {
                rows: &rows,
                n_vars: 2,
                labels: &y
            },
            &cfg,
            &bad,
            &mut sc,
            &mut feat,
            &mut rng,
            &mut out
        ),
        Err(SvmError::InvalidConfig)
    );
}
