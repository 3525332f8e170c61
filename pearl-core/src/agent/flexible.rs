//! The flexible split pipeline of one state (docs/algorithm.md §3.4): gather the points, their
//! J values, the Ward cut and merge, the SVM, the split. An `impl` block of [`Agent`] because
//! it works on the agent's private arenas, configuration, statistics stream and counters.

use crate::cluster::{
    MERGE_THRESHOLD, cluster_values, effective_max_clusters, merge_close_clusters,
};
use crate::math::Value;
use crate::refine::StateCandidate;
use crate::svm::{
    Gamma, MAX_RFF, RffConfig, SvmConfig, SvmError, TrainSet, train_linear, train_rff,
};
use crate::tree::{Children, RefineError};

use super::{Agent, ClusterPoints, ClusterValue, Kernel, PointCounts};

impl<'a, V: Value> Agent<'a, V> {
    /// J of one point (paper eq. 4, or δ̂ alone).
    fn j_value(&self, beta: f32, delta_hat: f32, v_hat: f32) -> f32 {
        match self.cfg.cluster_value {
            ClusterValue::Paper => beta * delta_hat + (1.0 - beta) * v_hat,
            ClusterValue::TdOnly => delta_hat,
        }
    }

    /// The reservoir samples of `cand`'s state taken under its action into the split's rows
    /// and values (at most `cap`); their count.
    fn gather_reservoir(&mut self, cand: &StateCandidate, cap: usize, beta: f32) -> usize {
        let mut n = 0usize;
        for smp in self.pool.samples(cand.leaf.index()) {
            if smp.action != cand.action.0 || n >= cap {
                continue;
            }
            let j = self.j_value(beta, smp.delta_hat, smp.v_hat);
            if let (Some(row), Some(v)) = (self.flex.rows.get_mut(n), self.flex.values.get_mut(n)) {
                *row = smp.state;
                *v = j;
                n += 1;
            }
        }
        n
    }

    /// Every distinct concrete state of the interval in `cand`'s state under its action, with
    /// its mean δ̂ (and V̂), into the split's rows and values; their count. When there are
    /// more than `cap`, a uniform random subset of `cap` (algorithm R, statistics stream).
    fn gather_interval_states(&mut self, cand: &StateCandidate, cap: usize, beta: f32) -> usize {
        let mut n = 0usize;
        let mut seen = 0u32;
        for p in self.points.points() {
            if p.leaf != cand.leaf.0 || p.action != cand.action.0 {
                continue;
            }
            seen = seen.saturating_add(1);
            let j = match self.cfg.cluster_value {
                ClusterValue::Paper => {
                    f64::from(beta) * p.mean_delta() + (1.0 - f64::from(beta)) * p.mean_v()
                }
                ClusterValue::TdOnly => p.mean_delta(),
            } as f32;
            let slot = if n < cap {
                n += 1;
                Some(n - 1)
            } else {
                let r = self.stats_rng.below(seen) as usize;
                (r < cap).then_some(r)
            };
            if let Some(i) = slot
                && let (Some(row), Some(v)) =
                    (self.flex.rows.get_mut(i), self.flex.values.get_mut(i))
            {
                *row = p.state;
                *v = j;
            }
        }
        if seen as usize > cap {
            self.splits_subsampled = self.splits_subsampled.saturating_add(1);
        }
        n.min(self.flex.rows.len()).min(self.flex.values.len())
    }

    /// Flexible refinement of one state (docs/algorithm.md §3.4; paper "Learning flexible
    /// refinements", eq. 4): the points of `s̄` taken under ā* ([`ClusterPoints`]), their
    /// J(s) = β·δ̂(s) + (1−β)·V̂(s) min–max normalised, Ward clustering cut exactly from the
    /// dendrogram at most `max_clusters` clusters (2 for ≤ 20 points), a linear SVM on the
    /// normalised non-constant state variables, one child per class the SVM predicts.
    pub(super) fn flexible_split(
        &mut self,
        cand: &StateCandidate,
        points: &mut PointCounts,
    ) -> Result<Children, RefineError> {
        let cap = self.flex.capacity();
        let max_clusters = usize::from(self.cfg.max_clusters.max(2));
        let beta = self.beta as f32;
        let n = match self.cfg.cluster_points {
            ClusterPoints::Reservoir => self.gather_reservoir(cand, cap, beta),
            ClusterPoints::IntervalStates => self.gather_interval_states(cand, cap, beta),
        };
        points.add(n);
        if n < max_clusters || n < 2 {
            self.flex_report.too_few_samples += 1;
            return Err(RefineError::NotRefinable);
        }
        let values = self.flex.values.get_mut(..n).unwrap_or_default();
        let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
        for &v in values.iter() {
            lo = if v < lo { v } else { lo };
            hi = if v > hi { v } else { hi };
        }
        let spread = hi - lo;
        if spread.is_nan() || spread <= 0.0 || !spread.is_finite() {
            self.flex_report.constant_values += 1;
            return Err(RefineError::NotRefinable);
        }
        for v in values.iter_mut() {
            *v = (*v - lo) / (hi - lo);
        }
        // The Ward cut, then (reference) close clusters merged. The reference merges after a
        // first SVM fit that it then discards, so merging before the only fit gives the same
        // classifier; a merge down to one cluster would make the reference's fit fail.
        let clusters = cluster_values(
            values,
            max_clusters,
            &self.cfg.threshold_schedule,
            self.flex.cluster,
            self.flex.steps,
            self.flex.labels,
        )
        .and_then(|cut| {
            if self.cfg.merge_close_clusters && cut.n_clusters >= 2 {
                let labels = self.flex.labels.get_mut(..n).unwrap_or_default();
                merge_close_clusters(
                    values,
                    labels,
                    MERGE_THRESHOLD,
                    effective_max_clusters(n, max_clusters),
                )
            } else {
                Ok(cut.n_clusters)
            }
        });
        match clusters {
            Ok(k) if k >= 2 => {}
            Ok(_) => {
                self.flex_report.one_cluster += 1;
                return Err(RefineError::NotRefinable);
            }
            Err(_) => {
                self.flex_report.failed += 1;
                return Err(RefineError::NotRefinable);
            }
        }
        let rows = self.flex.rows.get(..n).unwrap_or_default();
        let labels = self.flex.labels.get(..n).unwrap_or_default();
        let n_vars = self.abs.tree().n_vars();
        let trained = match self.cfg.kernel {
            Kernel::Linear => train_linear(
                TrainSet {
                    rows,
                    n_vars,
                    labels,
                },
                &SvmConfig::new(),
                self.flex.svm,
                self.flex.features,
                &mut self.stats_rng,
                &mut self.clf,
            ),
            Kernel::Rff => train_rff(
                TrainSet {
                    rows,
                    n_vars,
                    labels,
                },
                &SvmConfig::new(),
                &RffConfig {
                    components: MAX_RFF as u8,
                    gamma: Gamma::Scale,
                },
                self.flex.svm,
                self.flex.features,
                &mut self.stats_rng,
                &mut self.rff_clf,
            ),
        };
        match trained {
            Ok(rep) => {
                if rep.outcome == crate::svm::SolveOutcome::IterationCap {
                    self.flex_report.svm_capped += 1;
                }
            }
            Err(SvmError::OneClassPredicted) => {
                self.flex_report.one_class_predicted += 1;
                return Err(RefineError::NotRefinable);
            }
            Err(_) => {
                self.flex_report.failed += 1;
                return Err(RefineError::NotRefinable);
            }
        }
        let children = match self.cfg.kernel {
            Kernel::Linear => self.abs.split_state_classifier(cand.leaf, &self.clf)?,
            Kernel::Rff => self.abs.split_state_rff(cand.leaf, &self.rff_clf)?,
        };
        self.flex_report.split += 1;
        Ok(children)
    }
}
