//! The stored classifiers of SPA-CAT nodes and their prediction: [`LinearClassifier`] (an
//! arg-max over linear scores of min–max normalised variables) and [`RffClassifier`] (the same
//! over random Fourier features of them).

use super::MAX_CLASSES;
use crate::math;
use crate::space::MAX_STATE_VARS;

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
pub(super) fn normalise(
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
