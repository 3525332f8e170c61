//! A multi-class linear SVM (one-vs-rest) and the trained classifier a SPA-CAT node stores.
//!
//! The stored form, [`LinearClassifier`], is plain fixed-size data: which state variables it
//! reads, their min–max normalisation, and one weight vector and bias per class. Only the classes
//! that became children are stored, so prediction is an arg-max over the node's children and
//! every state reaches exactly one child.
//!
//! # Training (docs/algorithm.md §3.4, paper "Learning flexible refinements")
//!
//! [`train_linear`] follows the reference's `FlexibleRefinement.find_decision_boundaries`:
//!
//! 1. features: the state variables that are not constant over the data, min–max normalised over
//!    the data (reference `find_flexible_refinement`: `ptp != 0` mask, `(s − min)/(max − min)`);
//! 2. `C` from [`SvmConfig::c_grid`] (`{0.1, 1, 10}`) by stratified `k`-fold cross-validation
//!    with `k = min(5, smallest class size)`, scored by accuracy, ties to the first `C`
//!    (scikit-learn `GridSearchCV(…, cv=k)`: `StratifiedKFold(k, shuffle=False)` folds, mean
//!    fold accuracy, `best_index_` = first best); `C = 1` when `k < 2`;
//! 3. a final fit on all points with balanced class weights `n / (K · n_c)` (scikit-learn
//!    `compute_class_weight("balanced")`); as in the reference, the cross-validation fits are
//!    unweighted unless [`SvmConfig::balanced_in_cv`] is set;
//! 4. the classes predicted on the training points are kept, re-indexed `0..` in ascending
//!    label order; fewer than two is [`SvmError::OneClassPredicted`] (the reference drops the
//!    classifier when `len(set(y_pred)) < 2`).
//!
//! # The solver
//!
//! Each binary problem is the L2-regularised **L1-hinge** SVM
//! `min_w ½‖w‖² + Σ_i C_i · max(0, 1 − y_i w·x̃_i)` with `x̃ = (x, B)`, solved in the dual by
//! coordinate descent with shrinking — liblinear's `solve_l2r_l1l2_svc` (Hsieh et al. 2008,
//! "A dual coordinate descent method for large-scale linear SVM", algorithm 1 and §3.2), with the
//! sample order shuffled every pass by the caller's [`Pcg32`]. `C_i = C · weight(class of i)`.
//!
//! - **Bias**: regularised, as liblinear's: the constant feature `B` ([`SvmConfig::bias`], 1 by
//!   default) is appended and its weight `w_B` is penalised with the rest; the stored bias is
//!   `w_B · B`. (libsvm's `SVC`, which the reference calls, has an unregularised bias; on
//!   features in `[0, 1]` the difference is small, and the oracle tests state their margins.)
//! - **Multi-class**: one-vs-rest, each sample weighted by its own class's weight in every
//!   sub-problem (liblinear weights only the positive side of each one-vs-rest problem; libsvm's
//!   one-vs-one weights both sides, which is what this matches). Two classes are one problem:
//!   class 1 gets `w`, class 0 gets `−w`.
//! - **Stopping**: `max PG − min PG ≤ tol` and `|max PG|, |min PG| ≤ tol` over a full pass
//!   ([`SolveOutcome::Converged`]), or [`SvmConfig::max_iter`] passes
//!   ([`SolveOutcome::IterationCap`]).
//!
//! # Number type
//!
//! Features are `f32`, computed exactly as [`LinearClassifier::predict`] computes them, so the
//! points are trained on the values the tree will classify; the solver accumulates in `f64` (the
//! weight vector is a sum of thousands of updates, and the stopping test compares small gradient
//! differences). The stored weights are rounded to `f32`.
//!
//! # Random Fourier features
//!
//! [`train_rff`] puts the map `z(x) = √(2/D) · cos(W x + b)`, `W ~ N(0, 2γ I)`,
//! `b ~ U(0, 2π)` (Rahimi & Recht 2007) in front of the same solver, approximating the RBF
//! kernel `exp(−γ‖x − x'‖²)` the reference uses on Pinball. The result is an [`RffClassifier`].

use core::f64::consts::PI;
use core::fmt;

use crate::math;
use crate::rng::Pcg32;
use crate::space::MAX_STATE_VARS;

/// Most classes (children) one classifier node can have (Soccer's `max_clusters` is 20).
pub const MAX_CLASSES: usize = 20;

/// A trained linear classifier as a SPA-CAT node stores it.
///
/// Prediction for a state `s`: the features are `x_j = (s[var_j] − offset_j) · scale_j` for the
/// node's `n_features` non-constant variables; the class is `argmax_c (w_c · x + b_c)` over the
/// `n_classes` stored classes (the first on ties). Class `c` is the node's child `c`.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LinearClassifier {
    /// Number of features used (≤ [`MAX_STATE_VARS`]).
    pub n_features: u8,
    /// Number of classes (children), 2..=[`MAX_CLASSES`].
    pub n_classes: u8,
    /// The state variable each feature reads.
    pub vars: [u8; MAX_STATE_VARS],
    /// Per feature: the minimum subtracted before scaling.
    pub offset: [f32; MAX_STATE_VARS],
    /// Per feature: `1 / (max − min)`.
    pub scale: [f32; MAX_STATE_VARS],
    /// Per class: the weight vector over the features.
    pub weights: [[f32; MAX_STATE_VARS]; MAX_CLASSES],
    /// Per class: the bias.
    pub bias: [f32; MAX_CLASSES],
}

// `predict` is kept verbatim (the tree code relies on it); its index loops are deliberate.
#[allow(clippy::needless_range_loop)]
impl LinearClassifier {
    /// A classifier with no features and no classes (an empty arena slot).
    pub const EMPTY: LinearClassifier = LinearClassifier {
        n_features: 0,
        n_classes: 0,
        vars: [0; MAX_STATE_VARS],
        offset: [0.0; MAX_STATE_VARS],
        scale: [0.0; MAX_STATE_VARS],
        weights: [[0.0; MAX_STATE_VARS]; MAX_CLASSES],
        bias: [0.0; MAX_CLASSES],
    };

    /// The class (child index) of state `s`: always `< n_classes` when `n_classes > 0`, and 0
    /// otherwise. Variables missing from `s` read as 0; NaN scores never win.
    pub fn predict(&self, s: &[f32]) -> usize {
        let nf = usize::from(self.n_features).min(MAX_STATE_VARS);
        let nc = usize::from(self.n_classes).min(MAX_CLASSES);
        let mut x = [0.0f32; MAX_STATE_VARS];
        for j in 0..nf {
            let v = s.get(usize::from(self.vars[j])).copied().unwrap_or(0.0);
            x[j] = (v - self.offset[j]) * self.scale[j];
        }
        let mut best = 0usize;
        let mut best_score = f32::NEG_INFINITY;
        for c in 0..nc {
            let mut score = self.bias[c];
            for j in 0..nf {
                score += self.weights[c][j] * x[j];
            }
            if score > best_score {
                best_score = score;
                best = c;
            }
        }
        best
    }
}

impl LinearClassifier {
    /// The normalised features of state `s`, `x_j = (s[var_j] − offset_j) · scale_j`, into
    /// `out[..n_features]` (the same `f32` arithmetic as [`LinearClassifier::predict`]); returns
    /// the number written (fewer if `out` is shorter).
    pub fn features(&self, s: &[f32], out: &mut [f32]) -> usize {
        normalise(
            self.n_features,
            &self.vars,
            &self.offset,
            &self.scale,
            s,
            out,
        )
    }
}

/// `(s[var_j] − offset_j) · scale_j` for `j < n_features`, into `out`; missing variables read 0.
fn normalise(
    n_features: u8,
    vars: &[u8; MAX_STATE_VARS],
    offset: &[f32; MAX_STATE_VARS],
    scale: &[f32; MAX_STATE_VARS],
    s: &[f32],
    out: &mut [f32],
) -> usize {
    let nf = usize::from(n_features).min(MAX_STATE_VARS);
    let mut written = 0;
    for (((o, &var), &off), &sc) in out.iter_mut().zip(vars).zip(offset).zip(scale).take(nf) {
        let v = s.get(usize::from(var)).copied().unwrap_or(0.0);
        *o = (v - off) * sc;
        written += 1;
    }
    written
}

/// Most random Fourier features an [`RffClassifier`] holds (32 keeps every array within serde's
/// derive limit).
pub const MAX_RFF: usize = 32;

/// The widest feature vector the solver sees.
const MAX_DIM: usize = if MAX_RFF > MAX_STATE_VARS {
    MAX_RFF
} else {
    MAX_STATE_VARS
};

/// The reference's grid of `C` values (`param_grid = {'C': [0.1, 1, 10]}`).
pub const C_GRID: [f64; 3] = [0.1, 1.0, 10.0];

/// A trained classifier over random Fourier features, for nodes that approximate an RBF SVM.
///
/// Prediction for a state `s`: `x` is the normalised feature vector (as in
/// [`LinearClassifier`]); `z_k = √(2/D) · cos(Σ_j projection_kj · x_j + phase_k)` for
/// `k < n_components = D`; the class is `argmax_c (weights_c · z + bias_c)` (first on ties).
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RffClassifier {
    /// Number of input features (≤ [`MAX_STATE_VARS`]).
    pub n_features: u8,
    /// Number of random features `D` (≤ [`MAX_RFF`]).
    pub n_components: u8,
    /// Number of classes (children), 2..=[`MAX_CLASSES`].
    pub n_classes: u8,
    /// The state variable each input feature reads.
    pub vars: [u8; MAX_STATE_VARS],
    /// Per input feature: the minimum subtracted before scaling.
    pub offset: [f32; MAX_STATE_VARS],
    /// Per input feature: `1 / (max − min)`.
    pub scale: [f32; MAX_STATE_VARS],
    /// Per random feature: its frequency vector `W_k` (drawn from `N(0, 2γ I)`).
    pub projection: [[f32; MAX_STATE_VARS]; MAX_RFF],
    /// Per random feature: its phase `b_k` (drawn from `U(0, 2π)`).
    pub phase: [f32; MAX_RFF],
    /// Per class: the weight vector over the random features.
    pub weights: [[f32; MAX_RFF]; MAX_CLASSES],
    /// Per class: the bias.
    pub bias: [f32; MAX_CLASSES],
}

impl RffClassifier {
    /// A classifier with no features and no classes (an empty arena slot).
    pub const EMPTY: RffClassifier = RffClassifier {
        n_features: 0,
        n_components: 0,
        n_classes: 0,
        vars: [0; MAX_STATE_VARS],
        offset: [0.0; MAX_STATE_VARS],
        scale: [0.0; MAX_STATE_VARS],
        projection: [[0.0; MAX_STATE_VARS]; MAX_RFF],
        phase: [0.0; MAX_RFF],
        weights: [[0.0; MAX_RFF]; MAX_CLASSES],
        bias: [0.0; MAX_CLASSES],
    };

    /// The random features `z(x)` of state `s` into `out[..n_components]`; returns the number
    /// written (fewer if `out` is shorter).
    pub fn features(&self, s: &[f32], out: &mut [f32]) -> usize {
        let mut x = [0.0f32; MAX_STATE_VARS];
        let nf = normalise(
            self.n_features,
            &self.vars,
            &self.offset,
            &self.scale,
            s,
            &mut x,
        );
        let d = usize::from(self.n_components).min(MAX_RFF);
        let amp = math::sqrtf(2.0 / d.max(1) as f32);
        let mut written = 0;
        for ((o, w), &b) in out
            .iter_mut()
            .zip(&self.projection)
            .zip(&self.phase)
            .take(d)
        {
            let mut arg = b;
            for (&wj, &xj) in w.iter().zip(&x).take(nf) {
                arg += wj * xj;
            }
            *o = amp * math::cosf(arg);
            written += 1;
        }
        written
    }

    /// The class (child index) of state `s`: always `< n_classes` when `n_classes > 0`, and 0
    /// otherwise. Variables missing from `s` read as 0; NaN scores never win.
    pub fn predict(&self, s: &[f32]) -> usize {
        let mut z = [0.0f32; MAX_RFF];
        let d = self.features(s, &mut z);
        let nc = usize::from(self.n_classes).min(MAX_CLASSES);
        let mut best = 0usize;
        let mut best_score = f32::NEG_INFINITY;
        for (c, (w, &b)) in self.weights.iter().zip(&self.bias).take(nc).enumerate() {
            let mut score = b;
            for (&wj, &zj) in w.iter().zip(&z).take(d) {
                score += wj * zj;
            }
            if score > best_score {
                best_score = score;
                best = c;
            }
        }
        best
    }
}

/// Per-sample working storage of the SVM trainer; lend at least one per sample
/// (`[SvmScratch::EMPTY; N]`). Contents on return are unspecified.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SvmScratch {
    /// Dual variable α_i of the current binary problem.
    alpha: f64,
    /// `1 / Q_ii = 1 / ‖x̃_i‖²` (0 when `x̃_i = 0`).
    qd: f64,
    /// Best one-vs-rest score so far (cross-validation scoring, `f32` as `predict`).
    best: f32,
    /// Position `s` of the solver's permutation holds sample `index`.
    index: u32,
    /// Dense class of sample i (ascending label order).
    class: u8,
    /// Cross-validation fold of sample i.
    fold: u8,
    /// Predicted dense class (cross-validation scoring).
    pred: u8,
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

/// Training configuration. Build with [`SvmConfig::new`] (PEARL's defaults) and adjust fields.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub struct SvmConfig {
    /// The `C` values cross-validation chooses from ([`C_GRID`]).
    pub c_grid: [f64; 3],
    /// `C` when cross-validation is off or impossible (`k < 2`): 1.0, as the reference.
    pub c_default: f64,
    /// Choose `C` by cross-validation (on by default).
    pub cross_validate: bool,
    /// Most folds (5): `k = min(max_folds, smallest class size)`.
    pub max_folds: u8,
    /// Balanced class weights `n / (K · n_c)` in the final fit (on by default).
    pub balanced: bool,
    /// Balanced class weights in the cross-validation fits too (off: the reference's
    /// `GridSearchCV(svm.SVC(kernel="linear"))` is unweighted).
    pub balanced_in_cv: bool,
    /// Most solver passes per binary problem (1000, scikit-learn `LinearSVC`'s `max_iter`).
    pub max_iter: u32,
    /// Stopping tolerance on the projected-gradient gap (0.1, liblinear's default for this
    /// dual solver; scikit-learn's `LinearSVC` passes 1e-4, which at `C = 10` can need more
    /// than 1000 passes for a weight vector within ~1% of the one found at 0.1).
    pub tol: f64,
    /// The constant bias feature `B` (1.0, liblinear's default); 0 trains without a bias.
    pub bias: f64,
}

impl SvmConfig {
    /// PEARL's configuration (see the field docs).
    pub const fn new() -> Self {
        SvmConfig {
            c_grid: C_GRID,
            c_default: 1.0,
            cross_validate: true,
            max_folds: 5,
            balanced: true,
            balanced_in_cv: false,
            max_iter: 1000,
            tol: 0.1,
            bias: 1.0,
        }
    }

    fn is_valid(&self) -> bool {
        let pos = |c: f64| c > 0.0 && c.is_finite();
        self.c_grid.iter().all(|&c| pos(c))
            && pos(self.c_default)
            && pos(self.tol)
            && self.bias >= 0.0
            && self.bias.is_finite()
            && self.max_iter > 0
    }
}

impl Default for SvmConfig {
    fn default() -> Self {
        Self::new()
    }
}

/// How the bandwidth `γ` of the approximated RBF kernel is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Gamma {
    /// scikit-learn's `gamma="scale"`, the reference's choice: `1 / (n_features · Var(X))` over
    /// all entries of the normalised training features (1 when that variance is 0).
    Scale,
    /// A fixed `γ > 0`.
    Value(f64),
}

/// Random-Fourier-feature options for [`train_rff`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RffConfig {
    /// Number of random features `D`, `1..=MAX_RFF`.
    pub components: u8,
    /// Kernel bandwidth.
    pub gamma: Gamma,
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
    fn worst(self, other: SolveOutcome) -> SolveOutcome {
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

/// What training did, besides the classifier it wrote.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrainReport {
    /// The `C` of the final fit.
    pub c: f64,
    /// Cross-validation folds used (0: no cross-validation, `C` = [`SvmConfig::c_default`]).
    pub folds: u8,
    /// Mean fold accuracy per `c_grid` entry (NaN without cross-validation).
    pub cv_accuracy: [f64; 3],
    /// Binary cross-validation solves that hit the iteration cap.
    pub cv_capped: u32,
    /// The final fit's outcome (the worst over its binary problems).
    pub outcome: SolveOutcome,
    /// Stored classes (children).
    pub n_classes: u8,
    /// Stored class `c` → the original label it predicts (`class_map[..n_classes]`).
    pub class_map: [u32; MAX_CLASSES],
    /// Fraction of training points whose stored class maps back to their own label.
    pub train_accuracy: f64,
    /// The `γ` used (random Fourier features only; 0 for [`train_linear`]).
    pub gamma: f64,
}

/// Why training failed or was skipped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SvmError {
    /// Fewer than two samples.
    TooFewSamples,
    /// `rows` and `labels` differ in length.
    LengthMismatch,
    /// The scratch slice is shorter than the number of samples.
    ScratchTooSmall {
        /// Entries needed.
        needed: usize,
        /// Entries given.
        got: usize,
    },
    /// The feature buffer is shorter than samples × features.
    FeaturesTooSmall {
        /// Entries needed.
        needed: usize,
        /// Entries given.
        got: usize,
    },
    /// More than [`MAX_CLASSES`] distinct labels.
    TooManyClasses,
    /// Fewer than two distinct labels.
    TooFewClasses,
    /// Every state variable is constant over the data: nothing to separate on.
    NoFeatures,
    /// A state value is NaN or infinite (the sample's index).
    NonFinite(usize),
    /// A configuration value is out of range (`C`, `tol` ≤ 0, negative bias, zero passes,
    /// random-feature count outside `1..=MAX_RFF`, `γ` ≤ 0).
    InvalidConfig,
    /// The trained classifier predicts fewer than two classes on its own training points; the
    /// split should be skipped (the reference sets `clf = None`).
    OneClassPredicted,
    /// An internal invariant failed (a bug in this module, never expected).
    Internal,
}

impl fmt::Display for SvmError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SvmError::TooFewSamples => write!(f, "fewer than two samples"),
            SvmError::LengthMismatch => write!(f, "rows and labels differ in length"),
            SvmError::ScratchTooSmall { needed, got } => {
                write!(f, "svm scratch too small: need {needed}, got {got}")
            }
            SvmError::FeaturesTooSmall { needed, got } => {
                write!(f, "feature buffer too small: need {needed}, got {got}")
            }
            SvmError::TooManyClasses => write!(f, "more than {MAX_CLASSES} classes"),
            SvmError::TooFewClasses => write!(f, "fewer than two classes"),
            SvmError::NoFeatures => write!(f, "every state variable is constant"),
            SvmError::NonFinite(i) => write!(f, "sample {i} has a NaN or infinite value"),
            SvmError::InvalidConfig => write!(f, "invalid svm configuration"),
            SvmError::OneClassPredicted => {
                write!(f, "the classifier predicts fewer than two classes")
            }
            SvmError::Internal => write!(f, "internal svm invariant failed"),
        }
    }
}

impl core::error::Error for SvmError {}

/// The distinct labels, their counts and order of first appearance.
struct Classes {
    /// Number of distinct labels `K`.
    k: usize,
    /// Distinct labels, ascending (dense class `c` is `labels[c]`).
    labels: [u32; MAX_CLASSES],
    /// Samples per dense class.
    counts: [u32; MAX_CLASSES],
    /// Dense class → rank of first appearance (scikit-learn's `StratifiedKFold` encoding).
    appearance: [u8; MAX_CLASSES],
}

impl Classes {
    fn new(labels: &[u32]) -> Result<Classes, SvmError> {
        let mut c = Classes {
            k: 0,
            labels: [0; MAX_CLASSES],
            counts: [0; MAX_CLASSES],
            appearance: [0; MAX_CLASSES],
        };
        let mut first = [0u32; MAX_CLASSES];
        // Distinct labels in order of appearance, then sorted.
        for &l in labels {
            let seen = c.labels.iter().take(c.k).position(|&x| x == l);
            match seen {
                Some(p) => {
                    if let Some(n) = c.counts.get_mut(p) {
                        *n += 1;
                    }
                }
                None => {
                    let (Some(slot), Some(n), Some(f)) = (
                        c.labels.get_mut(c.k),
                        c.counts.get_mut(c.k),
                        first.get_mut(c.k),
                    ) else {
                        return Err(SvmError::TooManyClasses);
                    };
                    *slot = l;
                    *n = 1;
                    *f = c.k as u32;
                    c.k += 1;
                }
            }
        }
        if c.k < 2 {
            return Err(SvmError::TooFewClasses);
        }
        // Insertion sort by label, carrying counts and appearance ranks (K ≤ 20).
        for i in 1..c.k {
            let mut j = i;
            while j > 0 && c.labels[j - 1] > c.labels[j] {
                c.labels.swap(j - 1, j);
                c.counts.swap(j - 1, j);
                first.swap(j - 1, j);
                j -= 1;
            }
        }
        for (a, &f) in c.appearance.iter_mut().zip(&first).take(c.k) {
            *a = f as u8;
        }
        Ok(c)
    }

    /// Dense class of `label` (must be one of the labels).
    fn dense(&self, label: u32) -> u8 {
        self.labels
            .iter()
            .take(self.k)
            .position(|&x| x == label)
            .unwrap_or(0) as u8
    }

    fn min_count(&self) -> u32 {
        self.counts.iter().take(self.k).copied().min().unwrap_or(0)
    }
}

/// Stratified fold assignment, scikit-learn's `StratifiedKFold(n_splits, shuffle=False)`
/// (`_make_test_folds`, scikit-learn 1.7): classes are ranked by first appearance; the sorted
/// ranks are dealt round-robin to the folds, which fixes each fold's quota per class; each
/// class's samples, in data order, fill fold 0's quota first, then fold 1's, and so on.
/// Feed the samples in data order to [`FoldPlan::next`].
struct FoldPlan {
    s: usize,
    start_by_rank: [usize; MAX_CLASSES],
    count_by_rank: [usize; MAX_CLASSES],
    seen: [usize; MAX_CLASSES],
}

impl FoldPlan {
    fn new(classes: &Classes, n_splits: usize) -> FoldPlan {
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
    fn next(&mut self, classes: &Classes, dense: u8) -> u8 {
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

/// The feature vector of sample `i` in the row-major buffer.
#[inline]
fn row(x: &[f32], dim: usize, i: usize) -> &[f32] {
    x.get(i * dim..i * dim + dim).unwrap_or(&[])
}

/// `w · x + w_b · B`, summed in four interleaved partial sums (a short dependency chain: the
/// solver's inner loop is latency-bound).
#[inline]
fn score(w: &[f64; MAX_DIM], wb: f64, bias: f64, xi: &[f32]) -> f64 {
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
struct Coord {
    alpha: f64,
    qd: f64,
    class: u8,
}

/// One binary L1-hinge SVM by dual coordinate descent with shrinking (liblinear
/// `solve_l2r_l1l2_svc`, Hsieh et al. 2008 alg. 1): samples in class `positive` are `+1`, the
/// rest `−1`; samples whose fold is `hold_out` are left out; `C_i = c · class_w[class_i]`.
#[allow(clippy::too_many_arguments)]
fn solve_binary(
    x: &[f32],
    dim: usize,
    sc: &mut [SvmScratch],
    hold_out: Option<u8>,
    positive: u8,
    c: f64,
    class_w: &[f64; MAX_CLASSES],
    cfg: &SvmConfig,
    rng: &mut Pcg32,
    w: &mut [f64; MAX_DIM],
    wb: &mut f64,
) -> SolveOutcome {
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
#[allow(clippy::too_many_arguments)]
fn fit_ovr(
    x: &[f32],
    dim: usize,
    sc: &mut [SvmScratch],
    k: usize,
    hold_out: Option<u8>,
    c: f64,
    class_w: &[f64; MAX_CLASSES],
    cfg: &SvmConfig,
    rng: &mut Pcg32,
    mut store: impl FnMut(usize, &[f64], f64, &mut [SvmScratch]),
) -> SolveOutcome {
    let mut w = [0.0f64; MAX_DIM];
    let mut wb = 0.0f64;
    let mut outcome = SolveOutcome::Converged { iterations: 0 };
    if k == 2 {
        let o = solve_binary(
            x, dim, sc, hold_out, 1, c, class_w, cfg, rng, &mut w, &mut wb,
        );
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
            let o = solve_binary(
                x,
                dim,
                sc,
                hold_out,
                class as u8,
                c,
                class_w,
                cfg,
                rng,
                &mut w,
                &mut wb,
            );
            outcome = outcome.worst(o);
            store(class, w.get(..dim).unwrap_or(&[]), wb * cfg.bias, sc);
        }
    }
    outcome
}

/// Weights per dense class: balanced `n / (K · n_c)` or all 1.
fn class_weights(classes: &Classes, n: usize, balanced: bool) -> [f64; MAX_CLASSES] {
    let mut w = [1.0f64; MAX_CLASSES];
    if balanced {
        for (wc, &cnt) in w.iter_mut().zip(&classes.counts).take(classes.k) {
            *wc = n as f64 / (classes.k as f64 * f64::from(cnt.max(1)));
        }
    }
    w
}

/// What [`select_and_fit`] found.
struct CoreFit {
    c: f64,
    folds: u8,
    cv_accuracy: [f64; 3],
    cv_capped: u32,
    outcome: SolveOutcome,
}

/// Cross-validated choice of `C` (if possible and asked for), then the final fit on every sample
/// with `store` receiving each class's weights.
fn select_and_fit(
    x: &[f32],
    dim: usize,
    sc: &mut [SvmScratch],
    classes: &Classes,
    cfg: &SvmConfig,
    rng: &mut Pcg32,
    mut store: impl FnMut(usize, &[f64], f64),
) -> CoreFit {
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
                let o = fit_ovr(
                    x,
                    dim,
                    sc,
                    k,
                    Some(f),
                    c,
                    &cv_w,
                    cfg,
                    rng,
                    |class, w, b, sc| {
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
                    },
                );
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
    fit.outcome = fit_ovr(
        x,
        dim,
        sc,
        k,
        None,
        fit.c,
        &final_w,
        cfg,
        rng,
        |c, w, b, _| store(c, w, b),
    );
    fit
}

/// Checks the shared inputs; returns `n`.
fn check_inputs<S: AsRef<[f32]>>(
    rows: &[S],
    labels: &[u32],
    cfg: &SvmConfig,
    scratch_len: usize,
) -> Result<usize, SvmError> {
    if !cfg.is_valid() {
        return Err(SvmError::InvalidConfig);
    }
    let n = rows.len();
    if labels.len() != n {
        return Err(SvmError::LengthMismatch);
    }
    if n < 2 {
        return Err(SvmError::TooFewSamples);
    }
    if n > u32::MAX as usize {
        return Err(SvmError::ScratchTooSmall {
            needed: n,
            got: u32::MAX as usize,
        });
    }
    if scratch_len < n {
        return Err(SvmError::ScratchTooSmall {
            needed: n,
            got: scratch_len,
        });
    }
    Ok(n)
}

/// Min–max normalisation of the variables `0..n_vars` that are not constant over `rows`
/// (reference: `np.ptp(states, axis=0) != 0`, then `(s − min) / (max − min)`; here the scale is
/// stored as `1 / (max − min)` in `f32`). Returns the number of features.
fn fit_normalisation<S: AsRef<[f32]>>(
    rows: &[S],
    n_vars: usize,
    vars: &mut [u8; MAX_STATE_VARS],
    offset: &mut [f32; MAX_STATE_VARS],
    scale: &mut [f32; MAX_STATE_VARS],
) -> Result<u8, SvmError> {
    let mut nf = 0usize;
    for v in 0..n_vars.min(MAX_STATE_VARS) {
        let mut lo = f32::INFINITY;
        let mut hi = f32::NEG_INFINITY;
        for (i, r) in rows.iter().enumerate() {
            let x = r.as_ref().get(v).copied().unwrap_or(0.0);
            if !x.is_finite() {
                return Err(SvmError::NonFinite(i));
            }
            lo = lo.min(x);
            hi = hi.max(x);
        }
        if hi > lo {
            let sc = (1.0 / (f64::from(hi) - f64::from(lo))) as f32;
            if sc.is_finite()
                && sc > 0.0
                && let (Some(va), Some(o), Some(s)) =
                    (vars.get_mut(nf), offset.get_mut(nf), scale.get_mut(nf))
            {
                *va = v as u8;
                *o = lo;
                *s = sc;
                nf += 1;
            }
        }
    }
    if nf == 0 {
        return Err(SvmError::NoFeatures);
    }
    Ok(nf as u8)
}

/// Keeps the classes in `hit` (in order), moving their rows to the front and clearing the rest;
/// fills `class_map`. Returns how many were kept.
fn keep_predicted<const W: usize>(
    hit: &[bool; MAX_CLASSES],
    classes: &Classes,
    weights: &mut [[f32; W]; MAX_CLASSES],
    bias: &mut [f32; MAX_CLASSES],
    class_map: &mut [u32; MAX_CLASSES],
) -> usize {
    let mut m = 0usize;
    for c in 0..classes.k.min(MAX_CLASSES) {
        if hit.get(c) != Some(&true) {
            continue;
        }
        let (Some(&wc), Some(&bc), Some(&lc)) =
            (weights.get(c), bias.get(c), classes.labels.get(c))
        else {
            continue;
        };
        if let (Some(wm), Some(bm), Some(cm)) =
            (weights.get_mut(m), bias.get_mut(m), class_map.get_mut(m))
        {
            *wm = wc;
            *bm = bc;
            *cm = lc;
        }
        m += 1;
    }
    for ((w, b), cm) in weights
        .iter_mut()
        .zip(bias.iter_mut())
        .zip(class_map.iter_mut())
        .skip(m)
    {
        *w = [0.0; W];
        *b = 0.0;
        *cm = 0;
    }
    m
}

/// Which dense classes `predict` gives on the training rows.
fn predicted<S: AsRef<[f32]>>(
    rows: &[S],
    predict: impl Fn(&[f32]) -> usize,
) -> [bool; MAX_CLASSES] {
    let mut hit = [false; MAX_CLASSES];
    for r in rows {
        if let Some(h) = hit.get_mut(predict(r.as_ref())) {
            *h = true;
        }
    }
    hit
}

/// Fraction of rows whose mapped prediction equals their label.
fn accuracy<S: AsRef<[f32]>>(
    rows: &[S],
    labels: &[u32],
    class_map: &[u32; MAX_CLASSES],
    predict: impl Fn(&[f32]) -> usize,
) -> f64 {
    let right = rows
        .iter()
        .zip(labels)
        .filter(|(r, l)| class_map.get(predict(r.as_ref())) == Some(*l))
        .count();
    right as f64 / rows.len().max(1) as f64
}

/// Trains the multi-class linear SVM of a flexible refinement (docs/algorithm.md §3.4; see the
/// [module docs](self)) on `rows` (states; variables `0..n_vars` are candidates) labelled by
/// `labels` (cluster labels, any `u32`s, at most [`MAX_CLASSES`] distinct), into `out`.
///
/// Storage: `scratch` needs `rows.len()` entries; `features` needs `rows.len() ×` (number of
/// non-constant variables) entries — `rows.len() × n_vars` always suffices. `rng` shuffles the
/// solver's passes (results are a deterministic function of its state).
///
/// On success `out` holds the stored classes `0..n_classes`; `report.class_map` maps each back
/// to its label.
///
/// # Errors
///
/// Input and storage problems as [`SvmError`] describes; [`SvmError::OneClassPredicted`] when the
/// split should be skipped. On error `out` is [`LinearClassifier::EMPTY`].
#[allow(clippy::too_many_arguments)]
pub fn train_linear<S: AsRef<[f32]>>(
    rows: &[S],
    n_vars: usize,
    labels: &[u32],
    cfg: &SvmConfig,
    scratch: &mut [SvmScratch],
    features: &mut [f32],
    rng: &mut Pcg32,
    out: &mut LinearClassifier,
) -> Result<TrainReport, SvmError> {
    *out = LinearClassifier::EMPTY;
    let result = train_linear_inner(rows, n_vars, labels, cfg, scratch, features, rng, out);
    if result.is_err() {
        *out = LinearClassifier::EMPTY;
    }
    result
}

#[allow(clippy::too_many_arguments)]
fn train_linear_inner<S: AsRef<[f32]>>(
    rows: &[S],
    n_vars: usize,
    labels: &[u32],
    cfg: &SvmConfig,
    scratch: &mut [SvmScratch],
    features: &mut [f32],
    rng: &mut Pcg32,
    out: &mut LinearClassifier,
) -> Result<TrainReport, SvmError> {
    let (sc, classes) = prepare(rows, labels, cfg, scratch)?;
    let nf = fit_normalisation(rows, n_vars, &mut out.vars, &mut out.offset, &mut out.scale)?;
    out.n_features = nf;
    fit_on_features(
        rows,
        labels,
        usize::from(nf),
        sc,
        &classes,
        cfg,
        features,
        rng,
        out,
        0.0,
    )
}

/// The first steps of both trainers: checks the inputs and returns the used scratch entries,
/// each reset and holding its sample's dense class, with the classes.
fn prepare<'s, S: AsRef<[f32]>>(
    rows: &[S],
    labels: &[u32],
    cfg: &SvmConfig,
    scratch: &'s mut [SvmScratch],
) -> Result<(&'s mut [SvmScratch], Classes), SvmError> {
    let n = check_inputs(rows, labels, cfg, scratch.len())?;
    let sc = scratch.get_mut(..n).ok_or(SvmError::Internal)?;
    let classes = Classes::new(labels)?;
    for (e, &l) in sc.iter_mut().zip(labels) {
        *e = SvmScratch::EMPTY;
        e.class = classes.dense(l);
    }
    Ok((sc, classes))
}

/// What the shared end of training needs of a classifier whose input map is already set: its
/// feature map, its prediction, and its per-class weights (`W` a class) and biases.
trait Trainable<const W: usize> {
    fn map(&self, s: &[f32], out: &mut [f32]) -> usize;
    fn class_of(&self, s: &[f32]) -> usize;
    fn weights_bias(&mut self) -> (&mut [[f32; W]; MAX_CLASSES], &mut [f32; MAX_CLASSES]);
    fn set_classes(&mut self, n: u8);
}

impl Trainable<MAX_STATE_VARS> for LinearClassifier {
    fn map(&self, s: &[f32], out: &mut [f32]) -> usize {
        self.features(s, out)
    }
    fn class_of(&self, s: &[f32]) -> usize {
        self.predict(s)
    }
    fn weights_bias(
        &mut self,
    ) -> (
        &mut [[f32; MAX_STATE_VARS]; MAX_CLASSES],
        &mut [f32; MAX_CLASSES],
    ) {
        (&mut self.weights, &mut self.bias)
    }
    fn set_classes(&mut self, n: u8) {
        self.n_classes = n;
    }
}

impl Trainable<MAX_RFF> for RffClassifier {
    fn map(&self, s: &[f32], out: &mut [f32]) -> usize {
        self.features(s, out)
    }
    fn class_of(&self, s: &[f32]) -> usize {
        self.predict(s)
    }
    fn weights_bias(&mut self) -> (&mut [[f32; MAX_RFF]; MAX_CLASSES], &mut [f32; MAX_CLASSES]) {
        (&mut self.weights, &mut self.bias)
    }
    fn set_classes(&mut self, n: u8) {
        self.n_classes = n;
    }
}

/// The shared end of both trainers: maps every row to its `dim` features in `features`, runs
/// the cross-validated one-vs-rest fit into `out`'s weights, drops the classes no training row
/// is predicted as, and reports (`gamma` as given).
#[allow(clippy::too_many_arguments)]
fn fit_on_features<S: AsRef<[f32]>, const W: usize, C: Trainable<W>>(
    rows: &[S],
    labels: &[u32],
    dim: usize,
    sc: &mut [SvmScratch],
    classes: &Classes,
    cfg: &SvmConfig,
    features: &mut [f32],
    rng: &mut Pcg32,
    out: &mut C,
    gamma: f64,
) -> Result<TrainReport, SvmError> {
    let got = features.len();
    let needed = sc
        .len()
        .checked_mul(dim)
        .ok_or(SvmError::FeaturesTooSmall {
            needed: usize::MAX,
            got,
        })?;
    let x = features
        .get_mut(..needed)
        .ok_or(SvmError::FeaturesTooSmall { needed, got })?;
    for (chunk, r) in x.chunks_exact_mut(dim).zip(rows) {
        out.map(r.as_ref(), chunk);
    }
    let x = &*x;
    let (weights, bias) = out.weights_bias();
    let fit = select_and_fit(x, dim, sc, classes, cfg, rng, |c, w, b| {
        if let (Some(wc), Some(bc)) = (weights.get_mut(c), bias.get_mut(c)) {
            for (o, &v) in wc.iter_mut().zip(w) {
                *o = v as f32;
            }
            *bc = b as f32;
        }
    });
    out.set_classes(classes.k as u8);
    let hit = predicted(rows, |s| out.class_of(s));
    let mut class_map = [0u32; MAX_CLASSES];
    let (weights, bias) = out.weights_bias();
    let m = keep_predicted(&hit, classes, weights, bias, &mut class_map);
    out.set_classes(m as u8);
    if m < 2 {
        return Err(SvmError::OneClassPredicted);
    }
    Ok(TrainReport {
        c: fit.c,
        folds: fit.folds,
        cv_accuracy: fit.cv_accuracy,
        cv_capped: fit.cv_capped,
        outcome: fit.outcome,
        n_classes: m as u8,
        class_map,
        train_accuracy: accuracy(rows, labels, &class_map, |s| out.class_of(s)),
        gamma,
    })
}

/// A standard normal draw (Box–Muller, the cosine branch) from `rng`.
fn normal(rng: &mut Pcg32) -> f64 {
    let u1 = 1.0 - rng.next_f64(); // (0, 1]
    let u2 = rng.next_f64();
    math::sqrt(-2.0 * math::ln(u1)) * math::cos(2.0 * PI * u2)
}

/// [`train_linear`] behind random Fourier features (the RBF-kernel option of docs/algorithm.md §6): the same
/// normalisation, then `z(x) = √(2/D)·cos(W x + b)` with `W ~ N(0, 2γ I)` and `b ~ U(0, 2π)`
/// drawn from `rng` (row by row of `W`, then `b`), then the same cross-validated one-vs-rest
/// SVM on `z`. Cross-validation uses the same features (the reference cross-validates a linear
/// kernel even when the final kernel is RBF).
///
/// `features` needs `rows.len() × rff.components` entries.
///
/// # Errors
///
/// As [`train_linear`]; [`SvmError::InvalidConfig`] for `components` outside `1..=MAX_RFF` or
/// a fixed `γ ≤ 0`. On error `out` is [`RffClassifier::EMPTY`].
#[allow(clippy::too_many_arguments)]
pub fn train_rff<S: AsRef<[f32]>>(
    rows: &[S],
    n_vars: usize,
    labels: &[u32],
    cfg: &SvmConfig,
    rff: &RffConfig,
    scratch: &mut [SvmScratch],
    features: &mut [f32],
    rng: &mut Pcg32,
    out: &mut RffClassifier,
) -> Result<TrainReport, SvmError> {
    *out = RffClassifier::EMPTY;
    let result = train_rff_inner(rows, n_vars, labels, cfg, rff, scratch, features, rng, out);
    if result.is_err() {
        *out = RffClassifier::EMPTY;
    }
    result
}

#[allow(clippy::too_many_arguments)]
fn train_rff_inner<S: AsRef<[f32]>>(
    rows: &[S],
    n_vars: usize,
    labels: &[u32],
    cfg: &SvmConfig,
    rff: &RffConfig,
    scratch: &mut [SvmScratch],
    features: &mut [f32],
    rng: &mut Pcg32,
    out: &mut RffClassifier,
) -> Result<TrainReport, SvmError> {
    let d = usize::from(rff.components);
    if d == 0 || d > MAX_RFF {
        return Err(SvmError::InvalidConfig);
    }
    if let Gamma::Value(g) = rff.gamma
        && !(g > 0.0 && g.is_finite())
    {
        return Err(SvmError::InvalidConfig);
    }
    let (sc, classes) = prepare(rows, labels, cfg, scratch)?;
    let nf = fit_normalisation(rows, n_vars, &mut out.vars, &mut out.offset, &mut out.scale)?;
    out.n_features = nf;
    let gamma = match rff.gamma {
        Gamma::Value(g) => g,
        Gamma::Scale => {
            // Var over all n × nf normalised entries (Welford).
            let (mut count, mut mean, mut m2) = (0.0f64, 0.0f64, 0.0f64);
            let mut x = [0.0f32; MAX_STATE_VARS];
            for r in rows {
                let k = normalise(nf, &out.vars, &out.offset, &out.scale, r.as_ref(), &mut x);
                for &v in x.iter().take(k) {
                    count += 1.0;
                    let dv = f64::from(v) - mean;
                    mean += dv / count;
                    m2 += dv * (f64::from(v) - mean);
                }
            }
            let var = if count > 0.0 { m2 / count } else { 0.0 };
            if var > 0.0 {
                1.0 / (f64::from(nf) * var)
            } else {
                1.0
            }
        }
    };
    let sd = math::sqrt(2.0 * gamma);
    for w in out.projection.iter_mut().take(d) {
        for wj in w.iter_mut().take(usize::from(nf)) {
            *wj = (sd * normal(rng)) as f32;
        }
    }
    for b in out.phase.iter_mut().take(d) {
        *b = (2.0 * PI * rng.next_f64()) as f32;
    }
    out.n_components = d as u8;
    fit_on_features(
        rows, labels, d, sc, &classes, cfg, features, rng, out, gamma,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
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
        let r = train_linear(rows, 2, labels, cfg, &mut sc, &mut feat, &mut rng, &mut out)?;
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
                fit_ovr(
                    &x,
                    2,
                    &mut sc,
                    3,
                    Some(f),
                    c,
                    &ones,
                    &cfg,
                    &mut rng,
                    |k, w, b, _| {
                        for (o, &v) in clf.weights[k].iter_mut().zip(w) {
                            *o = v as f32;
                        }
                        clf.bias[k] = b as f32;
                    },
                );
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
                &rows,
                2,
                &[0, 1],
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
                &rows,
                2,
                &[0, 1],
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
            &rows2,
            2,
            &[0, 0, 0, 1],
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
            &rows, 2, &y, &cfg, &rff, &mut sc, &mut feat, &mut rng, &mut out,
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
            &rows, 2, &y, &cfg, &rff, &mut sc, &mut feat, &mut rng2, &mut out2,
        )
        .unwrap();
        assert_eq!(out, out2);
        let bad = RffConfig {
            components: 0,
            gamma: Gamma::Scale,
        };
        assert_eq!(
            train_rff(
                &rows, 2, &y, &cfg, &bad, &mut sc, &mut feat, &mut rng, &mut out
            ),
            Err(SvmError::InvalidConfig)
        );
    }
}
