//! A multi-class linear SVM (one-vs-rest) and the trained classifier a SPA-CAT node stores.
//!
//! The stored form, [`LinearClassifier`], is plain fixed-size data: which state variables it
//! reads, their min–max normalisation, and one weight vector and bias per class. Only the classes
//! that became children are stored, so prediction is an arg-max over the node's children and
//! every state reaches exactly one child.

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
