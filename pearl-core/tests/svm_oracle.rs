//! `pearl_core::svm` against smartcore 0.7's linear `SVC` (dev-dependency).
//!
//! Both get the same inputs: the min–max normalised features our trainer builds (read back with
//! `LinearClassifier::features`). The objectives differ in one stated way: our bias is
//! regularised (liblinear style, constant feature B = 1) while smartcore's (LaSVM, Bordes et al.
//! 2005) is not, and smartcore is an approximate solver (a few epochs). Hence:
//!
//! - separable data with a margin gap: predictions must be *equal* (and correct) on every
//!   training and test point;
//! - noisy (overlapping) data, 400 training points: test accuracies within 0.03 of each other,
//!   both within 0.05 of the Bayes rate. (With 200 training points and C = 0.1 the regularised
//!   bias costs accuracy: seed 0 gave 0.765 against smartcore's 0.846, and 0.772 at tol 1e-4,
//!   so it is the model, not convergence. The margin holds where C·n is large enough.);
//! - three classes: our one-vs-rest and smartcore's one-vs-one agree on every test point drawn
//!   from well-separated blobs;
//! - balanced class weights on 9:1 imbalanced data raise the minority class's recall.

use pearl_core::rng::Pcg32;
use pearl_core::svm::{
    LinearClassifier, SolveOutcome, SvmConfig, SvmError, SvmScratch, TrainReport, TrainSet,
    train_linear,
};
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::svm::Kernels;
use smartcore::svm::svc::{MultiClassSVC, SVC, SVCParameters};

fn normal(g: &mut Pcg32) -> f64 {
    let u1 = 1.0 - g.next_f64();
    let u2 = g.next_f64();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Our fit with a fixed C (no cross-validation), so both solvers see the same C.
fn fit_ours(
    rows: &[[f32; 2]],
    y: &[u32],
    c: f64,
    balanced: bool,
) -> (LinearClassifier, TrainReport) {
    try_fit_ours(rows, y, c, balanced).expect("training succeeds")
}

fn try_fit_ours(
    rows: &[[f32; 2]],
    y: &[u32],
    c: f64,
    balanced: bool,
) -> Result<(LinearClassifier, TrainReport), SvmError> {
    let n = rows.len();
    let mut cfg = SvmConfig::new();
    cfg.cross_validate = false;
    cfg.c_default = c;
    cfg.balanced = balanced;
    let mut sc = vec![SvmScratch::EMPTY; n];
    let mut feat = vec![0.0f32; n * 2];
    let mut out = LinearClassifier::EMPTY;
    let mut rng = Pcg32::new(42, 3);
    let rep = train_linear(
        TrainSet {
            rows,
            n_vars: 2,
            labels: y,
        },
        &cfg,
        &mut sc,
        &mut feat,
        &mut rng,
        &mut out,
    )?;
    Ok((out, rep))
}

/// The normalised features `clf` computes for `rows`, as smartcore's input matrix.
fn matrix(clf: &LinearClassifier, rows: &[[f32; 2]]) -> DenseMatrix<f64> {
    let v: Vec<Vec<f64>> = rows
        .iter()
        .map(|r| {
            let mut x = [0.0f32; 2];
            let k = clf.features(r, &mut x);
            x[..k].iter().map(|&v| f64::from(v)).collect()
        })
        .collect();
    DenseMatrix::from_2d_vec(&v).expect("matrix")
}

/// Predicted original labels.
fn predict_ours(clf: &LinearClassifier, rep: &TrainReport, rows: &[[f32; 2]]) -> Vec<u32> {
    rows.iter().map(|r| rep.class_map[clf.predict(r)]).collect()
}

/// Points in [0,1]² mapped to "state units" (x ∈ [−2, 2], y ∈ [0, 10]) so the normalisation has
/// work to do, labelled by the side of the line n·p = c, with no point within `gap` of it.
fn separable(g: &mut Pcg32, count: usize, dir: f64, c: f64, gap: f64) -> (Vec<[f32; 2]>, Vec<u32>) {
    let (nx, ny) = (dir.cos(), dir.sin());
    let mut rows = Vec::new();
    let mut y = Vec::new();
    while rows.len() < count {
        let (px, py) = (g.next_f64(), g.next_f64());
        let s = nx * px + ny * py - c;
        if s.abs() < gap {
            continue;
        }
        rows.push([(4.0 * px - 2.0) as f32, (10.0 * py) as f32]);
        y.push(u32::from(s > 0.0));
    }
    (rows, y)
}

#[test]
fn separable_sets_give_equal_predictions() {
    let mut checked = 0;
    for seed in 0..12u64 {
        let mut g = Pcg32::new(seed, 77);
        let dir = 2.0 * std::f64::consts::PI * g.next_f64();
        let c = (0.5 * dir.cos() + 0.5 * dir.sin()) + 0.3 * (g.next_f64() - 0.5);
        let (train, ytr) = separable(&mut g, 300, dir, c, 0.08);
        let (test, yte) = separable(&mut g, 1000, dir, c, 0.08);
        // Both classes need a few points.
        let ones = ytr.iter().filter(|&&v| v == 1).count();
        if !(20..=280).contains(&ones) {
            continue;
        }
        let (clf, rep) = fit_ours(&train, &ytr, 10.0, false);
        assert!(
            matches!(rep.outcome, SolveOutcome::Converged { .. }),
            "seed {seed}"
        );
        let ytr_i: Vec<i32> = ytr.iter().map(|&v| v as i32).collect();
        let xtr = matrix(&clf, &train);
        let params = SVCParameters::default()
            .with_c(10.0)
            .with_epoch(5)
            .with_seed(Some(seed))
            .with_kernel(Kernels::linear());
        let svc = SVC::fit(&xtr, &ytr_i, &params).expect("smartcore fit");
        for (rows, truth) in [(&train, &ytr), (&test, &yte)] {
            let xs = matrix(&clf, rows);
            let theirs: Vec<u32> = svc
                .predict(&xs)
                .unwrap()
                .iter()
                .map(|&v| v as u32)
                .collect();
            let mine = predict_ours(&clf, &rep, rows);
            assert_eq!(mine, theirs, "seed {seed}");
            assert_eq!(&mine, truth, "seed {seed}");
        }
        checked += 1;
    }
    assert!(checked >= 9, "only {checked} usable seeds");
}

#[test]
fn noisy_sets_give_close_accuracy() {
    // Two Gaussian classes, means 0.3 apart along x, sd 0.15: Bayes accuracy Φ(1) = 0.841.
    let bayes = 0.8413;
    for seed in 0..2u64 {
        let mut g = Pcg32::new(seed, 99);
        let mut draw = |count: usize| {
            let mut rows = Vec::new();
            let mut y = Vec::new();
            for i in 0..count {
                let cls = (i % 2) as u32;
                let mx = if cls == 0 { 0.35 } else { 0.65 };
                rows.push([
                    (mx + 0.15 * normal(&mut g)) as f32,
                    (0.5 + 0.15 * normal(&mut g)) as f32,
                ]);
                y.push(cls);
            }
            (rows, y)
        };
        let (train, ytr) = draw(400);
        let (test, yte) = draw(2000);
        for c in [0.1, 1.0, 10.0] {
            let (clf, rep) = fit_ours(&train, &ytr, c, false);
            let xtr = matrix(&clf, &train);
            let ytr_i: Vec<i32> = ytr.iter().map(|&v| v as i32).collect();
            let params = SVCParameters::default()
                .with_c(c)
                .with_epoch(5)
                .with_seed(Some(seed))
                .with_kernel(Kernels::linear());
            let svc = SVC::fit(&xtr, &ytr_i, &params).expect("smartcore fit");
            let theirs: Vec<u32> = svc
                .predict(&matrix(&clf, &test))
                .unwrap()
                .iter()
                .map(|&v| v as u32)
                .collect();
            let mine = predict_ours(&clf, &rep, &test);
            let acc = |p: &[u32]| {
                p.iter().zip(&yte).filter(|(a, b)| a == b).count() as f64 / yte.len() as f64
            };
            let (a, b) = (acc(&mine), acc(&theirs));
            assert!(
                (a - b).abs() <= 0.03,
                "seed {seed} C {c}: ours {a}, smartcore {b}"
            );
            assert!(a >= bayes - 0.05, "seed {seed} C {c}: ours {a}");
            assert!(b >= bayes - 0.05, "seed {seed} C {c}: smartcore {b}");
        }
    }
}

#[test]
fn three_blobs_agree_with_one_vs_one() {
    for seed in 0..4u64 {
        let mut g = Pcg32::new(seed, 5);
        let means = [(0.2, 0.2), (0.8, 0.3), (0.5, 0.85)];
        let mut draw = |count: usize| {
            let mut rows = Vec::new();
            let mut y = Vec::new();
            for i in 0..count {
                let cls = i % 3;
                let (mx, my) = means[cls];
                rows.push([
                    (mx + 0.06 * normal(&mut g)) as f32,
                    (my + 0.06 * normal(&mut g)) as f32,
                ]);
                // Labels as cluster ids that are not 0..k, to exercise the class map.
                y.push([7u32, 2, 11][cls]);
            }
            (rows, y)
        };
        let (train, ytr) = draw(240);
        let (test, yte) = draw(900);
        // The full PEARL pipeline (cross-validated C, balanced weights).
        let n = train.len();
        let mut sc = vec![SvmScratch::EMPTY; n];
        let mut feat = vec![0.0f32; n * 2];
        let mut clf = LinearClassifier::EMPTY;
        let mut rng = Pcg32::new(seed, 1);
        let rep = train_linear(
            TrainSet {
                rows: &train,
                n_vars: 2,
                labels: &ytr,
            },
            &SvmConfig::new(),
            &mut sc,
            &mut feat,
            &mut rng,
            &mut clf,
        )
        .expect("training succeeds");
        assert_eq!(rep.n_classes, 3);
        assert_eq!(&rep.class_map[..3], &[2, 7, 11]);
        let ytr_i: Vec<i32> = ytr.iter().map(|&v| v as i32).collect();
        let xtr = matrix(&clf, &train);
        let params = SVCParameters::default()
            .with_c(rep.c)
            .with_epoch(5)
            .with_seed(Some(seed))
            .with_kernel(Kernels::linear());
        let svc = MultiClassSVC::fit(&xtr, &ytr_i, &params).expect("smartcore fit");
        let theirs: Vec<u32> = svc
            .predict(&matrix(&clf, &test))
            .unwrap()
            .iter()
            .map(|&v| v as u32)
            .collect();
        let mine = predict_ours(&clf, &rep, &test);
        let agree = mine.iter().zip(&theirs).filter(|(a, b)| a == b).count();
        // Blobs 0.06 wide with centres ≥ 0.5 apart: any sane separator classifies all of them.
        assert_eq!(agree, test.len(), "seed {seed}");
        assert_eq!(mine, yte, "seed {seed}");
    }
}

#[test]
fn balanced_weights_raise_minority_recall() {
    let mut gains = Vec::new();
    for seed in 0..6u64 {
        let mut g = Pcg32::new(seed, 123);
        let mut draw = |n0: usize, n1: usize| {
            let mut rows = Vec::new();
            let mut y = Vec::new();
            for (cls, count, mx) in [(0u32, n0, 0.4), (1, n1, 0.6)] {
                for _ in 0..count {
                    rows.push([(mx + 0.12 * normal(&mut g)) as f32, g.next_f64() as f32]);
                    y.push(cls);
                }
            }
            (rows, y)
        };
        let (train, ytr) = draw(450, 50);
        let (test, yte) = draw(2000, 2000);
        let recall = |clf: &LinearClassifier, rep: &TrainReport, cls: u32| {
            let p = predict_ours(clf, rep, &test);
            let hits = p
                .iter()
                .zip(&yte)
                .filter(|(a, b)| **b == cls && **a == cls)
                .count();
            hits as f64 / yte.iter().filter(|&&b| b == cls).count() as f64
        };
        let (weighted, rw) = fit_ours(&train, &ytr, 1.0, true);
        // Unweighted, the minority class may lose every training point (then the split is
        // skipped: minority recall 0, majority recall 1).
        let (min_plain, maj_plain) = match try_fit_ours(&train, &ytr, 1.0, false) {
            Ok((plain, rp)) => (recall(&plain, &rp, 1), recall(&plain, &rp, 0)),
            Err(SvmError::OneClassPredicted) => (0.0, 1.0),
            Err(e) => panic!("seed {seed}: {e}"),
        };
        let (min_w, maj_w) = (recall(&weighted, &rw, 1), recall(&weighted, &rw, 0));
        assert!(
            min_w > min_plain + 0.1,
            "seed {seed}: minority recall {min_plain} -> {min_w}"
        );
        // The boundary moves towards the majority class: its recall drops.
        assert!(
            maj_w < maj_plain,
            "seed {seed}: majority recall {maj_plain} -> {maj_w}"
        );
        gains.push(min_w - min_plain);
    }
    eprintln!("minority recall gains: {gains:?}");
}
