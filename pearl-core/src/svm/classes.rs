//! The distinct labels of the training data: their ascending order (the dense class indices),
//! counts, and order of first appearance (which stratified folds rank by).

use super::{MAX_CLASSES, SvmError};

/// The distinct labels, their counts and order of first appearance.
pub(super) struct Classes {
    /// Number of distinct labels `K`.
    pub(super) k: usize,
    /// Distinct labels, ascending (dense class `c` is `labels[c]`).
    pub(super) labels: [u32; MAX_CLASSES],
    /// Samples per dense class.
    pub(super) counts: [u32; MAX_CLASSES],
    /// Dense class → rank of first appearance (scikit-learn's `StratifiedKFold` encoding).
    pub(super) appearance: [u8; MAX_CLASSES],
}

impl Classes {
    pub(super) fn new(labels: &[u32]) -> Result<Classes, SvmError> {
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
    pub(super) fn dense(&self, label: u32) -> u8 {
        self.labels
            .iter()
            .take(self.k)
            .position(|&x| x == label)
            .unwrap_or(0) as u8
    }

    pub(super) fn min_count(&self) -> u32 {
        self.counts.iter().take(self.k).copied().min().unwrap_or(0)
    }
}
