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

//! # Files
//!
//! - `model`: the stored classifiers and their prediction ([`LinearClassifier`],
//!   [`RffClassifier`]);
//! - `config`: [`SvmConfig`] and the reference's [`C_GRID`];
//! - `error`: [`SvmError`];
//! - `classes`: the distinct labels of the training data, their counts and dense indices;
//! - `solver`: the dual coordinate-descent solve of one binary problem and the one-vs-rest fit
//!   around it ([`SvmScratch`], [`SolveOutcome`]);
//! - `cv`: stratified folds ([`stratified_folds`]) and the cross-validated choice of `C`
//!   followed by the final fit;
//! - `train`: [`train_linear`], and the steps it shares with [`train_rff`] (input checks,
//!   normalisation, the fit on features, dropping unpredicted classes, [`TrainReport`]);
//! - `rff`: random Fourier features, [`train_rff`] ([`RffConfig`], [`Gamma`]).

mod classes;
mod config;
mod cv;
mod error;
mod model;
mod rff;
mod solver;
#[cfg(test)]
mod tests;
mod train;

pub use config::{C_GRID, SvmConfig};
pub use cv::stratified_folds;
pub use error::SvmError;
pub use model::{LinearClassifier, MAX_RFF, RffClassifier};
pub use rff::{Gamma, RffConfig, train_rff};
pub use solver::{SolveOutcome, SvmScratch};
pub use train::{TrainReport, TrainSet, train_linear};

#[cfg(doc)]
use crate::rng::Pcg32;
use crate::space::MAX_STATE_VARS;

/// Most classes (children) one classifier node can have (Soccer's `max_clusters` is 20).
pub const MAX_CLASSES: usize = 20;

/// The widest feature vector the solver sees.
const MAX_DIM: usize = if MAX_RFF > MAX_STATE_VARS {
    MAX_RFF
} else {
    MAX_STATE_VARS
};
