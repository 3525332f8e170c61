//! The trainer's configuration, [`SvmConfig`], and the reference's grid of `C` values.

/// The reference's grid of `C` values (`param_grid = {'C': [0.1, 1, 10]}`).
pub const C_GRID: [f64; 3] = [0.1, 1.0, 10.0];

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

    pub(super) fn is_valid(&self) -> bool {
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
