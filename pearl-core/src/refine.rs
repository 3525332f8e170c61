//! Heterogeneity, selection of what to refine, and uniform (bisection) refinement
//! (docs/algorithm.md §3; paper "Learning Abstraction Trees", eq. 3, and Alg. 1 lines 12–20).
//!
//! - [`heterogeneity`] H(s̄, ā) = β·SD\[δ(s̄, ā)\] + (1−β)·SD\[V̂(s_i)\]_{s_i ∈ s̄} (paper eq. 3);
//!   H(s̄) = max_ā H(s̄, ā).
//! - [`refinement_fraction`]: how much of the candidates to refine (reference
//!   `PEARL.refinement_fraction`).
//! - [`select`]: the top states by H(s̄) and the top abstract actions by SD\[δ\].
//! - [`uniform_vars`]: which variables a uniform refinement bisects.
//!
//! Everything here reads the statistics of [`crate::stats`] and the abstraction; it writes
//! nothing but the caller's selection buffers, whose capacity bounds the selection.

use crate::abstraction::Abstraction;
use crate::apt::ActionId;
use crate::math::Value;
use crate::stats::{LeafStats, PairStats, Welford};
use crate::tree::{MAX_AXIS_VARS, NodeId};

/// How the dispersion of a set of values is measured.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Dispersion {
    /// The population standard deviation (the paper's SD; default).
    Sd,
    /// The reference code's ratio: for TD errors `std / max(mean, 1)`; for values the signed
    /// `std / mean` (which can be negative).
    Reference,
}

/// TD-error dispersion of one abstract action.
pub fn td_dispersion(w: &Welford, d: Dispersion) -> f64 {
    match d {
        Dispersion::Sd => w.sd(),
        Dispersion::Reference => {
            let m = w.mean();
            w.sd() / if m > 1.0 { m } else { 1.0 }
        }
    }
}

/// Value dispersion of one abstract state.
pub fn value_dispersion(w: &Welford, d: Dispersion) -> f64 {
    match d {
        Dispersion::Sd => w.sd(),
        Dispersion::Reference => {
            let m = w.mean();
            if m == 0.0 { 0.0 } else { w.sd() / m }
        }
    }
}

/// H(s̄, ā) of paper eq. 3 from its two dispersions.
#[inline]
pub fn heterogeneity(beta: f64, td_sd: f64, v_sd: f64) -> f64 {
    beta * td_sd + (1.0 - beta) * v_sd
}

/// The share of candidates refined in one phase: 0.1 once the last greedy evaluation succeeded
/// at least 90 % of the time, else `1.6421053/(2 − ε) − 0.6421053` (1 at ε = 1, 0.2 at ε = 0.05),
/// the reciprocal the reference fits through those two points.
pub fn refinement_fraction(epsilon: f64, last_success: f64) -> f64 {
    if last_success >= 0.9 {
        return 0.1;
    }
    // a/(1 + 1) + d = ... solved through (x = 1 − ε, y) = (0, 1) and (0.95, 0.2): the curve
    // y = a/(x + 1) + d.
    let a = 0.8 / (1.0 - 1.0 / 1.95);
    let d = 1.0 - a;
    a / (2.0 - epsilon) + d
}

/// One candidate abstract state with its heterogeneity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateCandidate {
    /// The abstract state.
    pub leaf: NodeId,
    /// H(s̄).
    pub h: f64,
    /// ā* = argmax_ā H(s̄, ā): the action whose samples a flexible split clusters.
    pub action: ActionId,
}

impl StateCandidate {
    /// An empty slot.
    pub const EMPTY: StateCandidate = StateCandidate {
        leaf: NodeId::NONE,
        h: 0.0,
        action: ActionId::NONE,
    };
}

/// One candidate abstract action with its TD-error dispersion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionCandidate {
    /// The abstract action (it names its state).
    pub action: ActionId,
    /// SD\[δ(s̄, ā)\] (or the reference's ratio).
    pub sd: f64,
}

impl ActionCandidate {
    /// An empty slot.
    pub const EMPTY: ActionCandidate = ActionCandidate {
        action: ActionId::NONE,
        sd: 0.0,
    };
}

/// Settings of [`select`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelectConfig {
    /// The current β.
    pub beta: f64,
    /// The refinement fraction f.
    pub fraction: f64,
    /// Most states refined in one phase.
    pub k_cap: usize,
    /// Most actions refined in one phase.
    pub k_cap_actions: usize,
    /// TD-error dispersion measure.
    pub td_dispersion: Dispersion,
    /// Value dispersion measure.
    pub value_dispersion: Dispersion,
}

/// What [`select`] chose: the first `states` entries of the state buffer and the first
/// `actions` entries of the action buffer, each sorted by decreasing score (ties by index).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Selection {
    /// Number of selected states.
    pub states: usize,
    /// Number of selected actions.
    pub actions: usize,
    /// States with H > 0 (the pool the fraction applies to).
    pub state_candidates: usize,
    /// Actions above the mean positive dispersion.
    pub action_candidates: usize,
    /// Candidates that did not fit the caller's buffers (the selection is then made among
    /// those that did).
    pub overflow: usize,
}

/// Ranks the abstract states and actions for refinement (docs/algorithm.md §3.1–3.2).
///
/// States: every current abstract state with a refinable variable gets H(s̄) =
/// max_ā H(s̄, ā); those with H > 0 are candidates; the top min(⌊f·count⌋, k_cap) are selected.
/// Actions: every refinable abstract action with SD\[δ\] > 0; those above the mean of these
/// positive values are counted; the top min(⌊f·count⌋, k_cap_actions) are selected.
/// Selected states come out in `states[..sel.states]`, actions in `actions[..sel.actions]`,
/// best first. The buffers bound the work: size them at least `k_cap` and `k_cap_actions`.
pub fn select<V: Value>(
    abs: &Abstraction<'_, V>,
    pairs: &PairStats<'_>,
    leaves: &LeafStats<'_>,
    cfg: &SelectConfig,
    states: &mut [StateCandidate],
    actions: &mut [ActionCandidate],
) -> Selection {
    let mut sel = Selection::default();
    // ---- states: keep the best `states.len()` by H, count all candidates.
    let mut n_states = 0usize;
    let mut sum_pos = 0.0f64;
    let mut n_pos = 0usize;
    for leaf in abs.leaves() {
        let mut best_sd = -1.0f64;
        let mut best_a = ActionId::NONE;
        let mut best_n = 0u32;
        for a in abs.actions(leaf) {
            let w = pairs.get(a.index());
            let sd = td_dispersion(&w, cfg.td_dispersion);
            if sd > 0.0 && abs.is_refinable_action(a) {
                sum_pos += sd;
                n_pos += 1;
            }
            // argmax SD\[δ\]; ties to the action with more samples, then the lower id.
            if sd > best_sd || (sd == best_sd && w.count() > best_n) {
                best_sd = sd;
                best_a = a;
                best_n = w.count();
            }
        }
        if !abs.is_refinable_state(leaf) || best_a == ActionId::NONE {
            continue;
        }
        let v_sd = value_dispersion(&leaves.get(leaf.index()).v_hat, cfg.value_dispersion);
        let h = heterogeneity(cfg.beta, best_sd.max(0.0), v_sd);
        if h > 1e-10 {
            sel.state_candidates += 1;
            let c = StateCandidate {
                leaf,
                h,
                action: best_a,
            };
            insert_best(
                states,
                &mut n_states,
                c,
                |x, y| x.h > y.h || (x.h == y.h && x.leaf.0 < y.leaf.0),
                &mut sel.overflow,
            );
        }
    }
    let k = ((cfg.fraction * sel.state_candidates as f64) as usize)
        .min(cfg.k_cap)
        .min(n_states);
    sel.states = k;

    // ---- actions: above the mean positive dispersion.
    let threshold = if n_pos > 0 {
        sum_pos / n_pos as f64
    } else {
        0.0
    };
    let mut n_actions = 0usize;
    for leaf in abs.leaves() {
        for a in abs.actions(leaf) {
            if !abs.is_refinable_action(a) {
                continue;
            }
            let sd = td_dispersion(&pairs.get(a.index()), cfg.td_dispersion);
            if sd > 0.0 {
                if sd > threshold {
                    sel.action_candidates += 1;
                }
                let c = ActionCandidate { action: a, sd };
                insert_best(
                    actions,
                    &mut n_actions,
                    c,
                    |x, y| x.sd > y.sd || (x.sd == y.sd && x.action.0 < y.action.0),
                    &mut sel.overflow,
                );
            }
        }
    }
    let k = ((cfg.fraction * sel.action_candidates as f64) as usize)
        .min(cfg.k_cap_actions)
        .min(n_actions);
    sel.actions = k;
    sel
}

/// Inserts `item` into the best-first list `buf[..*len]`, dropping the worst when full.
fn insert_best<T: Copy>(
    buf: &mut [T],
    len: &mut usize,
    item: T,
    better: impl Fn(&T, &T) -> bool,
    overflow: &mut usize,
) {
    let cap = buf.len();
    if cap == 0 {
        *overflow += 1;
        return;
    }
    let n = *len;
    let pos = if n < cap {
        *len = n + 1;
        n
    } else {
        match buf.last() {
            Some(last) if better(&item, last) => {
                *overflow += 1;
                cap - 1
            }
            _ => {
                *overflow += 1;
                return;
            }
        }
    };
    if let Some(slot) = buf.get_mut(pos) {
        *slot = item;
    }
    let mut i = pos;
    while i > 0 {
        let (Some(a), Some(b)) = (buf.get(i - 1), buf.get(i)) else {
            break;
        };
        if better(b, a) {
            buf.swap(i - 1, i);
            i -= 1;
        } else {
            break;
        }
    }
}

/// The variables a uniform refinement of `leaf` bisects (docs/algorithm.md §3.3): the
/// `variables_to_split` refinable variables with the largest spread (SD of the visited
/// concrete states), ties to the higher index, spread 0 excluded. Writes them into `out` in
/// increasing index order and returns how many (0: nothing to split).
pub fn uniform_vars<V: Value>(
    abs: &Abstraction<'_, V>,
    leaves: &LeafStats<'_>,
    leaf: NodeId,
    variables_to_split: usize,
    out: &mut [usize; MAX_AXIS_VARS],
) -> usize {
    let stat = leaves.get(leaf.index());
    let n_vars = abs.tree().n_vars();
    let want = variables_to_split.min(MAX_AXIS_VARS);
    let mut chosen = [usize::MAX; MAX_AXIS_VARS];
    let mut spreads = [0.0f64; MAX_AXIS_VARS];
    let mut m = 0usize;
    for v in 0..n_vars {
        if !abs.is_refinable_var(leaf, v) {
            continue;
        }
        let sd = stat.vars.get(v).map_or(0.0, Welford::sd);
        if sd <= 0.0 {
            continue;
        }
        // Insert by decreasing spread; a later (higher) index wins ties, so it goes first.
        let mut pos = m;
        while pos > 0 && spreads.get(pos - 1).is_some_and(|&p| sd >= p) {
            pos -= 1;
        }
        if pos >= want {
            continue;
        }
        let end = (m + 1).min(want);
        let mut i = end - 1;
        while i > pos {
            chosen[i] = chosen[i - 1];
            spreads[i] = spreads[i - 1];
            i -= 1;
        }
        chosen[pos] = v;
        spreads[pos] = sd;
        m = end;
    }
    let mut vars = chosen;
    let sel = vars.get_mut(..m).unwrap_or_default();
    sel.sort_unstable();
    for (o, &v) in out.iter_mut().zip(sel.iter()) {
        *o = v;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::abstraction::Storage;
    use crate::apt::AptNode;
    use crate::space::{ActionSpace, ActionSpec, Param, StateSpace, Var};
    use crate::stats::LeafStat;
    use crate::svm::LinearClassifier;
    use crate::tree::Node;
    use std::vec;

    #[test]
    fn fraction_schedule() {
        assert!((refinement_fraction(1.0, 0.0) - 1.0).abs() < 1e-6);
        assert!((refinement_fraction(0.05, 0.0) - 0.2).abs() < 1e-6);
        assert_eq!(refinement_fraction(0.5, 0.9), 0.1);
        let mid = refinement_fraction(0.5, 0.5);
        assert!(mid > 0.2 && mid < 1.0);
    }

    #[test]
    fn dispersions() {
        let mut w = Welford::EMPTY;
        for x in [10.0, 20.0, 30.0] {
            w.push(x);
        }
        let sd = w.sd();
        assert!((td_dispersion(&w, Dispersion::Sd) - sd).abs() < 1e-12);
        assert!((td_dispersion(&w, Dispersion::Reference) - sd / 20.0).abs() < 1e-12);
        assert!((value_dispersion(&w, Dispersion::Reference) - sd / 20.0).abs() < 1e-12);
        let mut n = Welford::EMPTY;
        for x in [-1.0, -3.0] {
            n.push(x);
        }
        // TD: max(mean, 1) = 1; value: signed std/mean.
        assert!((td_dispersion(&n, Dispersion::Reference) - 1.0).abs() < 1e-12);
        assert!((value_dispersion(&n, Dispersion::Reference) + 0.5).abs() < 1e-12);
        assert_eq!(heterogeneity(0.25, 4.0, 8.0), 7.0);
    }

    fn spaces() -> (StateSpace, ActionSpace) {
        let s = StateSpace::new(&[
            Var::continuous(0.0, 1.0),
            Var::continuous(0.0, 1.0),
            Var::flag(),
        ])
        .unwrap();
        let a = ActionSpace::new(&[
            ActionSpec::new(&[Param::real(0.0, 1.0)]).unwrap(),
            ActionSpec::new(&[]).unwrap(),
        ])
        .unwrap();
        (s, a)
    }

    #[test]
    fn selection_ranks_and_caps() {
        let (ss, aspace) = spaces();
        let mut nodes = vec![Node::EMPTY; 64];
        let mut clfs: [LinearClassifier; 0] = [];
        let mut apt = vec![AptNode::EMPTY; 512];
        let mut q = vec![0.0f32; 512];
        let storage = Storage {
            nodes: &mut nodes,
            classifiers: &mut clfs,
            actions: &mut apt,
            q: &mut q,
            rff: &mut [],
        };
        let mut abs = Abstraction::new(&ss, &aspace, storage).unwrap();
        abs.initial_split(&[&[0, 1]], 0).unwrap(); // 4 states, 2 actions each
        let leaves: std::vec::Vec<NodeId> = abs.leaves().collect();
        assert_eq!(leaves.len(), 4);
        let mut pair_slots = vec![Welford::EMPTY; 512];
        let mut pairs = PairStats::new(&mut pair_slots);
        let mut leaf_slots = vec![LeafStat::EMPTY; 64];
        let mut lstats = LeafStats::new(&mut leaf_slots);
        // TD-error spreads: leaf i's refinable action gets SD = i+1 (for i < 3), leaf 3 none.
        for (i, &leaf) in leaves.iter().enumerate().take(3) {
            let a = abs.actions_of_label(leaf, 0).next().unwrap();
            pairs.record(a.index(), -(i as f64 + 1.0));
            pairs.record(a.index(), i as f64 + 1.0);
        }
        // Values: only leaf 3 disperses.
        lstats.record_v_hat(leaves[3].index(), 0.0);
        lstats.record_v_hat(leaves[3].index(), 20.0);
        let cfg = SelectConfig {
            beta: 0.5,
            fraction: 1.0,
            k_cap: 2,
            k_cap_actions: 10,
            td_dispersion: Dispersion::Sd,
            value_dispersion: Dispersion::Sd,
        };
        let mut sbuf = [StateCandidate::EMPTY; 8];
        let mut abuf = [ActionCandidate::EMPTY; 8];
        let sel = select(&abs, &pairs, &lstats, &cfg, &mut sbuf, &mut abuf);
        // H: leaf0 0.5, leaf1 1.0, leaf2 1.5, leaf3 5.0 → all four candidates, top 2 = leaf3, leaf2.
        assert_eq!(sel.state_candidates, 4);
        assert_eq!(sel.states, 2);
        assert_eq!(sbuf[0].leaf, leaves[3]);
        assert!((sbuf[0].h - 5.0).abs() < 1e-12);
        assert_eq!(sbuf[1].leaf, leaves[2]);
        // Actions: SDs 1, 2, 3 (mean 2): one above the mean → 1 selected, the largest.
        assert_eq!(sel.action_candidates, 1);
        assert_eq!(sel.actions, 1);
        assert!((abuf[0].sd - 3.0).abs() < 1e-12);
        // A fraction of 0.5 halves the states (⌊0.5·4⌋ = 2, capped by k_cap 2) and drops the action.
        let half = SelectConfig {
            fraction: 0.3,
            ..cfg
        };
        let sel = select(&abs, &pairs, &lstats, &half, &mut sbuf, &mut abuf);
        assert_eq!(sel.states, 1);
        assert_eq!(sel.actions, 0);
        // A one-slot buffer still yields the best state.
        let mut tiny = [StateCandidate::EMPTY; 1];
        let sel = select(&abs, &pairs, &lstats, &cfg, &mut tiny, &mut abuf);
        assert_eq!(sel.states, 1);
        assert_eq!(tiny[0].leaf, leaves[3]);
        assert!(sel.overflow > 0);
    }

    #[test]
    fn uniform_vars_by_spread_ties_to_higher_index() {
        let (ss, aspace) = spaces();
        let mut nodes = vec![Node::EMPTY; 16];
        let mut clfs: [LinearClassifier; 0] = [];
        let mut apt = vec![AptNode::EMPTY; 64];
        let mut q = vec![0.0f32; 64];
        let storage = Storage {
            nodes: &mut nodes,
            classifiers: &mut clfs,
            actions: &mut apt,
            q: &mut q,
            rff: &mut [],
        };
        let abs = Abstraction::new(&ss, &aspace, storage).unwrap();
        let root = abs.leaves().next().unwrap();
        let mut leaf_slots = vec![LeafStat::EMPTY; 16];
        let mut lstats = LeafStats::new(&mut leaf_slots);
        // Same spread on x and y, flag spread larger but unrefinable? (flag {0,1} is refinable.)
        lstats.record_state(root.index(), &[0.0, 0.0, 0.0]);
        lstats.record_state(root.index(), &[0.5, 0.5, 0.0]);
        let mut out = [0usize; MAX_AXIS_VARS];
        assert_eq!(uniform_vars(&abs, &lstats, root, 1, &mut out), 1);
        assert_eq!(out[0], 1, "tie between x and y goes to the higher index");
        assert_eq!(uniform_vars(&abs, &lstats, root, 4, &mut out), 2);
        assert_eq!(&out[..2], &[0, 1], "flag has spread 0: excluded");
        lstats.record_state(root.index(), &[0.5, 0.5, 1.0]);
        assert_eq!(uniform_vars(&abs, &lstats, root, 1, &mut out), 1);
        assert_eq!(out[0], 2, "the flag now spreads most");
        let mut empty_slots = vec![LeafStat::EMPTY; 16];
        let empty = LeafStats::new(&mut empty_slots);
        assert_eq!(uniform_vars(&abs, &empty, root, 4, &mut out), 0);
    }
}
