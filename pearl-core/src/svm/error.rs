//! Why training failed or was skipped: [`SvmError`].

use core::fmt;

use super::MAX_CLASSES;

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
