//! The Q-table over (abstract state, abstract action), with copy-on-split, and the combined
//! [`Abstraction`] (SPA-CAT + APTs + Q) that the agent uses.
//!
//! There is one Q value per APT node, indexed by [`ActionId`]: an abstract action belongs to
//! exactly one abstract state, so the id names the pair (s̄, ā). Values of internal APT nodes and
//! of the APTs of split states are kept but no longer used. All values start at 0
//! (docs/algorithm.md §1). Refinement carries values over (docs/algorithm.md §3.6, reference
//! `Abstraction.refine_abstract_state` / `refine_abstract_action`): a split state's children
//! each get a full copy of its APTs with their Q values, and every sub-action of a bisected
//! action starts with its parent's value.
//!
//! # Storage and sizing
//!
//! Everything lives in the four slices of [`Storage`], lent by the caller (`vec![X::EMPTY; n]`
//! on the host, `static` arrays on a device). Per-slot RAM: [`Node`] 28 bytes, [`AptNode`] 28
//! bytes, a Q value 4 bytes (`f32` or [`crate::math::Fix`]), a [`LinearClassifier`] 1 864 bytes.
//! The APT and Q slices should have the same length (the usable APT capacity is the shorter of
//! the two). APT slots hold, besides the abstract actions, the internal APT nodes (about one per
//! leaf for 1-parameter labels, one per three leaves for 2-parameter labels) and the APTs that
//! split states leave behind (a split into `c` children costs `c` copies while the parent's
//! stays in place: about `1/(c − 1)` extra, i.e. ~7 % for 16-child uniform splits but ~100 % for
//! 2-class flexible splits). Rules of thumb: APT slots ≈ 2.5 × abstract actions (uniform),
//! ≈ 4 × (flexible); nodes ≈ 2 × abstract states.
//!
//! | domain (reference, end of run) | states / actions | nodes | APT + Q slots | RAM |
//! |---|---|---|---|---|
//! | Office flexible | 443 / 3 873 | 1 024 | 16 384 | ≈ 540 KiB |
//! | Office uniform | 266 / 2 589 | 1 024 | 8 192 | ≈ 284 KiB |
//! | Soccer-uniform | ~700 / ~60 000 | 2 048 | 163 840 | ≈ 5.1 MiB |
//!
//! Flexible refinement also needs one [`LinearClassifier`] (1 864 bytes) per classifier split:
//! Office flexible, 16 → 443 states by 2–3-way splits, needs up to ~430 of them (≈ 780 KiB),
//! the largest item on a device. With `kernel = rff` each split takes an [`RffClassifier`]
//! (5 512 bytes: 32 random features over up to 20 variables) from the RFF arena instead.
//! These are learning-time costs; a deployed policy ([`crate::policy`]) keeps only the used
//! coefficients, in flash.
//!
//! Exhaustion is an ordinary [`RefineError::Full`]: refinement stops, learning goes on.
//!
//! # Handles
//!
//! [`NodeId`]s and [`ActionId`]s stay valid as indices forever (nothing is freed), but after a
//! split the old leaf and its actions are no longer current: leaf-only queries on them return
//! `None`/`false`/[`RefineError::NotALeaf`], and `q` of an old action still reads its last
//! value. Ids past the used part read as `None` or 0; nothing indexes out of bounds.

use crate::apt::{ActionId, ActionIter, ActionRange, AptForest, AptNode, ParamBox, Sampling};
use crate::math::Value;
use crate::rng::Pcg32;
use crate::space::{Action, ActionSpace, StateSpace};
use crate::svm::{LinearClassifier, RffClassifier};
use crate::tree::{
    Arena, Children, LeafData, MAX_AXIS_VARS, NewError, Node, NodeId, RefineError, RestoreError,
    SpaCat, SplitRule, StateBox,
};

/// How much of each abstraction arena saved state fills (see [`Abstraction::from_parts`] and
/// [`crate::agent::Agent::restore`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct UsedCounts {
    /// SPA-CAT nodes.
    pub nodes: usize,
    /// Classifiers.
    pub classifiers: usize,
    /// APT nodes (and Q values).
    pub actions: usize,
    /// RFF classifiers ([`Storage::rff`]; 0 unless the kernel is
    /// [`crate::agent::Kernel::Rff`]).
    pub rff: usize,
}

/// The caller-lent arenas of an [`Abstraction`].
#[derive(Debug)]
pub struct Storage<'a, V> {
    /// SPA-CAT nodes (`vec![Node::EMPTY; n]`).
    pub nodes: &'a mut [Node],
    /// Classifiers of flexible splits (`vec![LinearClassifier::EMPTY; n]`; may be empty).
    pub classifiers: &'a mut [LinearClassifier],
    /// APT nodes (`vec![AptNode::EMPTY; n]`).
    pub actions: &'a mut [AptNode],
    /// Q values, one per APT node (`vec![V::ZERO; n]`).
    pub q: &'a mut [V],
    /// Classifiers of RFF-kernel splits (`vec![RffClassifier::EMPTY; n]`; empty unless the
    /// kernel is [`crate::agent::Kernel::Rff`]: without slots, RFF splits report
    /// [`RefineError::Full`]`(Classifiers)`).
    pub rff: &'a mut [RffClassifier],
}

/// The state and action abstraction with its Q-table.
#[derive(Debug)]
pub struct Abstraction<'a, V: Value> {
    tree: SpaCat<'a>,
    apts: AptForest<'a>,
    q: &'a mut [V],
    n_actions: u32,
    /// Values that refinement copies along with Q ([`Abstraction::lend_carried`]; empty when
    /// none are lent).
    carried: &'a mut [V],
}

/// `values[dst] = values[src]`, when both are in `values`.
fn copy_slot<V: Value>(values: &mut [V], src: ActionId, dst: ActionId) {
    if let Some(&v) = values.get(src.index())
        && let Some(slot) = values.get_mut(dst.index())
    {
        *slot = v;
    }
}

impl<'a, V: Value> Abstraction<'a, V> {
    /// The initial abstraction: one abstract state (the whole space) whose APTs are the whole
    /// parameter boxes, all Q values 0; default [`SplitRule`].
    ///
    /// # Errors
    /// [`NewError::NoActions`], or [`NewError::TooSmall`] when the node, APT or Q slice is
    /// empty or the APT/Q slices cannot hold one root per label.
    pub fn new(
        state_space: &StateSpace,
        action_space: &ActionSpace,
        storage: Storage<'a, V>,
    ) -> Result<Self, NewError> {
        Self::with_rule(state_space, action_space, storage, SplitRule::DEFAULT)
    }

    /// As [`Abstraction::new`] with an explicit split rule (shared by states and actions).
    ///
    /// # Errors
    /// As [`Abstraction::new`].
    pub fn with_rule(
        state_space: &StateSpace,
        action_space: &ActionSpace,
        storage: Storage<'a, V>,
        rule: SplitRule,
    ) -> Result<Self, NewError> {
        let Storage {
            nodes,
            classifiers,
            actions,
            q,
            rff,
        } = storage;
        if q.is_empty() {
            return Err(NewError::TooSmall(Arena::Q));
        }
        let cap = actions.len().min(q.len());
        let actions = actions.get_mut(..cap).unwrap_or_default();
        let mut tree = SpaCat::with_rule(state_space, nodes, classifiers, rule)?;
        tree.set_rff_storage(rff);
        let mut apts = AptForest::new(action_space, actions, rule)?;
        let base = apts
            .add_roots(NodeId::ROOT)
            .map_err(|_| NewError::TooSmall(Arena::Actions))?;
        let n = apts.n_labels() as u32;
        for a in 0..n {
            if let Some(v) = q.get_mut((base.0 + a) as usize) {
                *v = V::ZERO;
            }
        }
        tree.set_leaf_data(
            NodeId::ROOT,
            LeafData {
                first_action: base,
                apt_nodes: n,
                actions: n,
            },
        );
        Ok(Abstraction {
            tree,
            apts,
            q,
            n_actions: n,
            carried: &mut [],
        })
    }

    /// An abstraction over pre-filled arenas (restoring saved learning state, e.g. a model
    /// file): the first `used.nodes` SPA-CAT nodes, `used.classifiers` classifiers,
    /// `used.actions` APT nodes and Q values and `used.rff` RFF classifiers of `storage` are the
    /// saved abstraction, built under `rule`. The counters (abstract states, abstract actions)
    /// are recomputed and everything is validated — the tree by [`SpaCat::from_parts_with_rff`],
    /// the APTs by [`AptForest::from_parts`], and here: every APT node's owner is a used
    /// SPA-CAT node; each leaf's record names `n_labels` consecutive roots owned by it with
    /// labels `0, 1, …` in order, and counts exactly the APT nodes and leaves of those trees; no
    /// two leaves share APTs; every used Q value is finite. Slots past the used parts are left
    /// as they are.
    ///
    /// # Errors
    /// A [`RestoreError`] naming the first inconsistency.
    pub fn from_parts(
        state_space: &StateSpace,
        action_space: &ActionSpace,
        storage: Storage<'a, V>,
        used: UsedCounts,
        rule: SplitRule,
    ) -> Result<Self, RestoreError> {
        let used_actions = used.actions;
        let Storage {
            nodes,
            classifiers,
            actions,
            q,
            rff,
        } = storage;
        if q.is_empty() {
            return Err(RestoreError::TooSmall(Arena::Q));
        }
        let cap = actions.len().min(q.len());
        if used_actions > cap {
            return Err(RestoreError::TooSmall(Arena::Actions));
        }
        let actions = actions.get_mut(..cap).unwrap_or_default();
        let tree = SpaCat::from_parts_with_rff(state_space, nodes, classifiers, rff, used, rule)?;
        let apts = AptForest::from_parts(action_space, actions, used_actions, rule)?;
        for (i, v) in q.iter().take(used_actions).enumerate() {
            if !v.to_f32().is_finite() {
                return Err(RestoreError::Q(i as u32));
            }
        }
        for (i, node) in apts.nodes().iter().enumerate() {
            if node.owner().index() >= tree.len() {
                return Err(RestoreError::Apt(i as u32));
            }
        }
        let n_labels = apts.n_labels() as u32;
        let mut n_actions = 0u32;
        for leaf in tree.leaves() {
            let bad = RestoreError::LeafData(leaf.0);
            let data = tree.leaf_data(leaf).ok_or(bad)?;
            let mut nodes_seen = 0u32;
            let mut leaves_seen = 0u32;
            for l in 0..n_labels {
                let root = ActionId(data.first_action.0.checked_add(l).ok_or(bad)?);
                let node = apts.node(root).ok_or(bad)?;
                if node.parent().is_some() || u32::from(node.label()) != l || node.owner() != leaf {
                    return Err(bad);
                }
                // Count the tree: nodes are owned by `leaf` and reached from the root through
                // children ranges that lie strictly after their parent, so a walk over the
                // index range from the root on visits each once.
                let (n, k) = count_tree(&apts, root).ok_or(bad)?;
                nodes_seen = nodes_seen.checked_add(n).ok_or(bad)?;
                leaves_seen = leaves_seen.checked_add(k).ok_or(bad)?;
            }
            if data.apt_nodes != nodes_seen || data.actions != leaves_seen {
                return Err(bad);
            }
            n_actions = n_actions.checked_add(leaves_seen).ok_or(bad)?;
        }
        // Each APT node owned by a leaf is in that leaf's trees: a leaf's trees hold exactly its
        // owned nodes, so the counts over owners must agree.
        let mut owned_by_leaves = 0u64;
        for node in apts.nodes() {
            if tree.is_leaf(node.owner()) {
                owned_by_leaves += 1;
            }
        }
        let mut counted = 0u64;
        for leaf in tree.leaves() {
            counted += u64::from(tree.leaf_data(leaf).map_or(0, |d| d.apt_nodes));
        }
        if owned_by_leaves != counted {
            return Err(RestoreError::LeafData(0));
        }
        Ok(Abstraction {
            tree,
            apts,
            q,
            n_actions,
            carried: &mut [],
        })
    }

    // ---------------------------------------------------------------- structure

    /// The SPA-CAT.
    pub fn tree(&self) -> &SpaCat<'a> {
        &self.tree
    }
    /// The APT arena.
    pub fn apts(&self) -> &AptForest<'a> {
        &self.apts
    }
    /// The split rule.
    pub fn rule(&self) -> &SplitRule {
        self.tree.rule()
    }
    /// Number of abstract states (SPA-CAT leaves).
    pub fn num_states(&self) -> usize {
        self.tree.num_leaves()
    }
    /// Number of abstract actions (APT leaves over all abstract states).
    pub fn num_actions(&self) -> usize {
        self.n_actions as usize
    }
    /// Number of action labels.
    pub fn num_labels(&self) -> usize {
        self.apts.n_labels()
    }
    /// The abstract states, in id order. A [`NodeId`] is `< tree().capacity()`, so per-state
    /// tables can be indexed by it.
    pub fn leaves(&self) -> impl Iterator<Item = NodeId> + '_ {
        self.tree.leaves()
    }
    /// Whether `leaf` is a current abstract state.
    pub fn is_state(&self, leaf: NodeId) -> bool {
        self.tree.is_leaf(leaf)
    }
    /// Whether `a` is a current abstract action (an APT leaf of a current abstract state).
    pub fn is_action(&self, a: ActionId) -> bool {
        self.apts
            .node(a)
            .is_some_and(|n| n.is_leaf() && self.tree.is_leaf(n.owner()))
    }
    /// The abstract state that owns APT node `a` (not necessarily a current one).
    pub fn state_of_action(&self, a: ActionId) -> Option<NodeId> {
        self.apts.node(a).map(AptNode::owner)
    }
    /// The label of APT node `a`.
    pub fn label_of(&self, a: ActionId) -> Option<u8> {
        self.apts.node(a).map(AptNode::label)
    }
    /// The box of a node (classifier children share their parent's box).
    pub fn state_box(&self, leaf: NodeId) -> Option<StateBox> {
        self.tree.state_box(leaf)
    }
    /// The parameter box of APT node `a`.
    pub fn action_box(&self, a: ActionId) -> Option<ParamBox> {
        self.apts.param_box(a)
    }
    /// Whether variable `var` of abstract state `leaf` can be cut (docs/algorithm.md §1).
    pub fn is_refinable_var(&self, leaf: NodeId, var: usize) -> bool {
        self.tree.is_refinable_var(leaf, var)
    }
    /// Whether some variable of abstract state `leaf` can be cut (reference `clean_buffer`:
    /// states with no refinable variable are skipped).
    pub fn is_refinable_state(&self, leaf: NodeId) -> bool {
        (0..self.tree.n_vars()).any(|v| self.tree.is_refinable_var(leaf, v))
    }
    /// Whether abstract action `a` is current and has a parameter that can be cut.
    pub fn is_refinable_action(&self, a: ActionId) -> bool {
        self.is_action(a) && self.apts.is_refinable(a)
    }

    // ---------------------------------------------------------------- lookup

    /// The abstract state of concrete state `s` (see [`SpaCat::lookup`]: clamped, never fails).
    pub fn state_of(&self, s: &[f32]) -> NodeId {
        self.tree.lookup(s)
    }
    /// [`Abstraction::state_of`] for an `f64` observation (each value rounded to `f32` first).
    pub fn state_of_f64(&self, s: &[f64]) -> NodeId {
        let mut x = [0.0f32; crate::space::MAX_STATE_VARS];
        let n = s.len().min(x.len());
        for (xi, si) in x.iter_mut().zip(s.iter()).take(n) {
            *xi = *si as f32;
        }
        self.tree.lookup(x.get(..n).unwrap_or_default())
    }
    /// The abstract action of `leaf` holding the concrete action `action` (reference
    /// `Abstraction.action`); parameters are clamped to their bounds first. `None` when `leaf`
    /// is not a current abstract state or the label is unknown.
    pub fn action_of(&self, leaf: NodeId, action: &Action) -> Option<ActionId> {
        let root = self.root_of(leaf, action.label)?;
        self.apts.lookup(root, &action.params)
    }
    /// The abstract action of `leaf` with the same label and box as `a` (for instance `a`'s copy
    /// in a child of `a`'s split state), found by looking up `a`'s lower corner. `None` if
    /// `leaf` is not current or has no such action.
    pub fn translate_action(&self, a: ActionId, leaf: NodeId) -> Option<ActionId> {
        let b = self.apts.param_box(a)?;
        let mut act = Action::new(b.label);
        for j in 0..usize::from(b.n).min(act.params.len()) {
            act.params[j] = f64::from(b.lo[j]);
        }
        let found = self.action_of(leaf, &act)?;
        (self.apts.param_box(found)? == b).then_some(found)
    }
    fn root_of(&self, leaf: NodeId, label: u8) -> Option<ActionId> {
        let data = self.tree.leaf_data(leaf)?;
        if usize::from(label) >= self.num_labels() {
            return None;
        }
        Some(ActionId(data.first_action.0.checked_add(u32::from(label))?))
    }
    /// The abstract actions of `leaf`, all labels in order (empty for a non-leaf). No
    /// allocation.
    pub fn actions(&self, leaf: NodeId) -> ActionIter<'_> {
        match self.tree.leaf_data(leaf) {
            Some(d) => self.apts.leaves(d.first_action, self.num_labels() as u32),
            None => ActionIter::empty(),
        }
    }
    /// The abstract actions of `leaf` with label `label` (empty for a non-leaf or an unknown
    /// label).
    pub fn actions_of_label(&self, leaf: NodeId, label: u8) -> ActionIter<'_> {
        match self.root_of(leaf, label) {
            Some(root) => self.apts.leaves(root, 1),
            None => ActionIter::empty(),
        }
    }
    /// A concrete action drawn from abstract action `a` (see [`AptForest::sample`]).
    pub fn sample(&self, a: ActionId, mode: Sampling, rng: &mut Pcg32) -> Option<Action> {
        self.apts.sample(a, mode, rng)
    }

    // ---------------------------------------------------------------- Q values

    /// Q(s̄, ā) for the abstract action `a` (0 for an unused id).
    pub fn q(&self, a: ActionId) -> V {
        self.q.get(a.index()).copied().unwrap_or(V::ZERO)
    }
    /// The Q value of `a`, mutably (`None` for an id past the arena).
    pub fn q_mut(&mut self, a: ActionId) -> Option<&mut V> {
        if a.index() >= self.apts.len() {
            return None;
        }
        self.q.get_mut(a.index())
    }
    /// Sets Q of `a`; `false` for an unused id.
    pub fn set_q(&mut self, a: ActionId, v: V) -> bool {
        match self.q_mut(a) {
            Some(slot) => {
                *slot = v;
                true
            }
            None => false,
        }
    }
    /// The used Q values, indexed by [`ActionId`] (for snapshots).
    pub fn q_values(&self) -> &[V] {
        self.q.get(..self.apts.len()).unwrap_or_default()
    }
    /// The used Q values, mutably (for [`crate::td::Traces::update`]).
    pub fn q_values_mut(&mut self) -> &mut [V] {
        let n = self.apts.len();
        self.q.get_mut(..n).unwrap_or_default()
    }
    /// max_ā Q(s̄, ā) over the abstract actions of `leaf` (0 when it has none, e.g. a
    /// non-leaf). The bootstrap of the TD target (docs/algorithm.md §2).
    pub fn max_q(&self, leaf: NodeId) -> V {
        let mut best: Option<V> = None;
        for a in self.actions(leaf) {
            let v = self.q(a);
            if best.is_none_or(|b| v > b) {
                best = Some(v);
            }
        }
        best.unwrap_or(V::ZERO)
    }
    /// The greedy abstract action of `leaf`: arg-max of Q, ties broken uniformly at random with
    /// one draw from `rng` (docs/algorithm.md §2; reference `Qtable.get_best_action`). `None` when
    /// `leaf` is not a current abstract state.
    pub fn greedy(&self, leaf: NodeId, rng: &mut Pcg32) -> Option<ActionId> {
        let (best, ties) = self.max_and_ties(leaf, None)?;
        self.nth_with_q(leaf, best, rng.below(ties))
    }
    /// The greedy abstract action of `leaf` among its tried actions: arg-max of Q over the
    /// actions whose Q is not `untried` (the value every pair starts with), ties broken
    /// uniformly at random with one draw from `rng`; when every action of `leaf` still holds
    /// `untried`, [`Abstraction::greedy`] (`AgentConfig::greedy_tried`). `None` when `leaf` is
    /// not a current abstract state.
    pub fn greedy_tried(&self, leaf: NodeId, rng: &mut Pcg32, untried: V) -> Option<ActionId> {
        match self.max_and_ties(leaf, Some(untried)) {
            Some((best, ties)) => self.nth_with_q(leaf, best, rng.below(ties)),
            None => self.greedy(leaf, rng),
        }
    }
    /// The maximum of Q over the actions of `leaf` whose Q is not `skip`, and how many of them
    /// hold it; `None` when there is no such action.
    fn max_and_ties(&self, leaf: NodeId, skip: Option<V>) -> Option<(V, u32)> {
        let mut best: Option<V> = None;
        let mut ties = 0u32;
        for a in self.actions(leaf) {
            let v = self.q(a);
            if Some(v) == skip {
                continue;
            }
            if best.is_none_or(|b| v > b) {
                best = Some(v);
                ties = 1;
            } else if best == Some(v) {
                ties += 1;
            }
        }
        best.map(|b| (b, ties))
    }
    /// The `k`-th (0-based, in [`Abstraction::actions`] order) action of `leaf` whose Q is `q`.
    fn nth_with_q(&self, leaf: NodeId, q: V, k: u32) -> Option<ActionId> {
        self.actions(leaf)
            .filter(|&a| self.q(a) == q)
            .nth(k as usize)
    }
    /// The first (in [`Abstraction::actions`] order) maximum of Q of `leaf`, over its tried
    /// actions (Q not `untried`) when `untried` is given and `leaf` has one, else over all:
    /// the deterministic choice an exported policy stores. `None` when `leaf` has no action.
    pub fn greedy_first(&self, leaf: NodeId, untried: Option<V>) -> Option<ActionId> {
        self.greedy_first_in(leaf, self.q_values(), untried)
    }
    /// [`Abstraction::greedy_first`] over the values `values` (one per APT slot, indexed by
    /// [`ActionId`], as [`Abstraction::q_values`]) instead of Q: the choice of a policy that
    /// plays other values than the learned ones (the average of
    /// [`crate::agent::AgentConfig::greedy_average`]). An action without a value in `values`
    /// is skipped.
    pub fn greedy_first_in(
        &self,
        leaf: NodeId,
        values: &[V],
        untried: Option<V>,
    ) -> Option<ActionId> {
        let pick = |skip: Option<V>| {
            let mut best: Option<(ActionId, V)> = None;
            for a in self.actions(leaf) {
                let Some(&v) = values.get(a.index()) else {
                    continue;
                };
                if Some(v) == skip {
                    continue;
                }
                if best.is_none_or(|(_, b)| v > b) {
                    best = Some((a, v));
                }
            }
            best.map(|(a, _)| a)
        };
        match untried {
            Some(u) => pick(Some(u)).or_else(|| pick(None)),
            None => pick(None),
        }
    }
    /// An exploratory abstract action of `leaf`: a label uniformly, then one of its abstract
    /// actions uniformly (docs/algorithm.md §2; reference `get_random_action`). Two draws from
    /// `rng`. `None` when `leaf` is not a current abstract state.
    pub fn random_action(&self, leaf: NodeId, rng: &mut Pcg32) -> Option<ActionId> {
        if !self.tree.is_leaf(leaf) {
            return None;
        }
        let label = rng.below(self.num_labels() as u32) as u8;
        let count = self.actions_of_label(leaf, label).count() as u32;
        let k = rng.below(count);
        self.actions_of_label(leaf, label).nth(k as usize)
    }

    // ---------------------------------------------------------------- refinement

    /// Uniform refinement of abstract state `leaf` on `vars` (see [`SpaCat::bisect`]): `2^m`
    /// children, each with a full copy of `leaf`'s APTs and Q values (docs/algorithm.md §3.3, §3.6).
    ///
    /// # Errors
    /// Those of [`SpaCat::bisect`], and [`RefineError::Full`]`(Actions)` when the copies do not
    /// fit. Capacity is checked first; on error nothing changes.
    pub fn bisect_state(&mut self, leaf: NodeId, vars: &[usize]) -> Result<Children, RefineError> {
        let (_, n) = self.tree.plan_bisect(leaf, vars)?;
        let data = self.check_copies(leaf, n)?;
        let children = self.tree.bisect(leaf, vars)?;
        self.fill_children(leaf, data, children)
    }

    /// Flexible refinement of abstract state `leaf` by classifier `clf` (see
    /// [`SpaCat::split_classifier`]); every child gets a full copy of `leaf`'s APTs and Q values.
    ///
    /// # Errors
    /// Those of [`SpaCat::split_classifier`], and [`RefineError::Full`]`(Actions)`. Capacity
    /// is checked first; on error nothing changes.
    pub fn split_state_classifier(
        &mut self,
        leaf: NodeId,
        clf: &LinearClassifier,
    ) -> Result<Children, RefineError> {
        let n = self.tree.plan_classifier(leaf, clf)?;
        let data = self.check_copies(leaf, n)?;
        let children = self.tree.split_classifier(leaf, clf)?;
        self.fill_children(leaf, data, children)
    }

    /// Flexible refinement of abstract state `leaf` by a random-Fourier-feature classifier
    /// (the RBF-kernel option; see [`SpaCat::split_rff`]); every child gets a full copy of
    /// `leaf`'s APTs and Q values.
    ///
    /// # Errors
    /// Those of [`SpaCat::split_rff`], and [`RefineError::Full`]`(Actions)`. Capacity is checked
    /// first; on error nothing changes.
    pub fn split_state_rff(
        &mut self,
        leaf: NodeId,
        clf: &RffClassifier,
    ) -> Result<Children, RefineError> {
        let n = self.tree.plan_rff(leaf, clf)?;
        let data = self.check_copies(leaf, n)?;
        let children = self.tree.split_rff(leaf, clf)?;
        self.fill_children(leaf, data, children)
    }

    fn check_copies(&self, leaf: NodeId, n: u16) -> Result<LeafData, RefineError> {
        let data = self.tree.leaf_data(leaf).ok_or(RefineError::NotALeaf)?;
        let needed = u64::from(n) * u64::from(data.apt_nodes);
        if needed > self.apts.free() as u64 {
            return Err(RefineError::Full(Arena::Actions));
        }
        Ok(data)
    }

    fn fill_children(
        &mut self,
        leaf: NodeId,
        data: LeafData,
        children: Children,
    ) -> Result<Children, RefineError> {
        let start = self.apts.len();
        let n_labels = self.num_labels() as u32;
        for child in children.iter() {
            let q = &mut *self.q;
            let carried = &mut *self.carried;
            let copied = self
                .apts
                .copy_trees(data.first_action, n_labels, child, |src, dst| {
                    copy_slot(q, src, dst);
                    copy_slot(carried, src, dst);
                });
            let base = match copied {
                Ok(b) => b,
                Err(e) => {
                    // Unreachable after the capacity check; roll back all the same.
                    self.apts.truncate(start);
                    self.tree.undo_split(leaf, data, children);
                    return Err(e);
                }
            };
            self.tree.set_leaf_data(
                child,
                LeafData {
                    first_action: base,
                    ..data
                },
            );
        }
        let extra = u32::from(children.len).saturating_sub(1);
        self.n_actions = self
            .n_actions
            .saturating_add(extra.saturating_mul(data.actions));
        Ok(children)
    }

    /// Action refinement (docs/algorithm.md §3.5): bisects abstract action `a` on every refinable
    /// parameter; every sub-action starts with `a`'s Q value (§3.6).
    ///
    /// # Errors
    /// [`RefineError::NotALeaf`] when `a` is not a current abstract action,
    /// [`RefineError::NotRefinable`], [`RefineError::Full`]`(Actions)`. On error nothing
    /// changes.
    pub fn bisect_action(&mut self, a: ActionId) -> Result<ActionRange, RefineError> {
        if !self.is_action(a) {
            return Err(RefineError::NotALeaf);
        }
        let owner = self.state_of_action(a).ok_or(RefineError::NotALeaf)?;
        let mut data = self.tree.leaf_data(owner).ok_or(RefineError::NotALeaf)?;
        let children = self.apts.bisect(a)?;
        for c in children.iter() {
            copy_slot(self.q, a, c);
            copy_slot(self.carried, a, c);
        }
        data.apt_nodes = data.apt_nodes.saturating_add(children.len);
        data.actions = data.actions.saturating_add(children.len.saturating_sub(1));
        if !self.tree.set_leaf_data(owner, data) {
            self.apts.undo_bisect(a, children);
            return Err(RefineError::NotALeaf);
        }
        self.n_actions = self
            .n_actions
            .saturating_add(children.len.saturating_sub(1));
        Ok(children)
    }

    /// Lends the abstraction values, one per APT slot (as long as the Q values), that every
    /// refinement from now on copies as it copies Q: a split's new slot takes the value of the
    /// slot it copies. The agent lends the incumbent policy's values of
    /// [`crate::agent::AgentConfig::guard_episodes`] for a refinement phase and takes them back
    /// with [`Abstraction::take_carried`].
    pub fn lend_carried(&mut self, values: &'a mut [V]) {
        self.carried = values;
    }

    /// Takes back what [`Abstraction::lend_carried`] lent (an empty slice when nothing is lent).
    pub fn take_carried(&mut self) -> &'a mut [V] {
        core::mem::take(&mut self.carried)
    }

    /// The initial abstraction (docs/algorithm.md §5; reference `initialize_abstraction`): for each
    /// round of `rounds`, every current abstract state is bisected on the round's variables that
    /// it can still cut (a round of more than [`MAX_AXIS_VARS`] variables is done as
    /// consecutive splits of at most that many, which gives the same partition); then every
    /// abstract action is bisected `action_bisections` times (Soccer: 3, i.e. 8 intervals per
    /// parameter). Call it on a fresh abstraction (it works on any, refining every leaf).
    ///
    /// Examples: Office `[[x, y], [coffee, mail]]`; Transport `[[0, 1, 2, 3], [2, 3]]` (city
    /// variables into 4); Soccer one round of its 9 variables (512 states).
    ///
    /// # Errors
    /// The first [`RefineError`] of a split (an out-of-range variable, a full arena); the
    /// abstraction is then valid but only partly initialised.
    pub fn initial_split(
        &mut self,
        rounds: &[&[usize]],
        action_bisections: u8,
    ) -> Result<(), RefineError> {
        for round in rounds {
            for chunk in round.chunks(MAX_AXIS_VARS) {
                if let Some(&v) = chunk.iter().find(|&&v| v >= self.tree.n_vars()) {
                    return Err(RefineError::BadVariable(v));
                }
                let end = self.tree.len();
                for i in 0..end {
                    let id = NodeId(i as u16);
                    if !self.tree.is_leaf(id) {
                        continue;
                    }
                    let mut vars = [0usize; MAX_AXIS_VARS];
                    let mut m = 0;
                    for &v in chunk {
                        if self.tree.is_refinable_var(id, v) && !vars[..m].contains(&v) {
                            vars[m] = v;
                            m += 1;
                        }
                    }
                    if m > 0 {
                        self.bisect_state(id, &vars[..m])?;
                    }
                }
            }
        }
        for _ in 0..action_bisections {
            let end = self.apts.len();
            for i in 0..end {
                let a = ActionId(i as u32);
                if self.is_refinable_action(a) {
                    self.bisect_action(a)?;
                }
            }
        }
        Ok(())
    }
}

/// Checks the links of a saved abstraction before anything walks it, in linear time and
/// without storage: `nodes` is a tree ([`crate::tree::check_structure`]), `apts` a forest
/// ([`crate::apt::check_structure`]) whose owners are nodes of the tree, and every SPA-CAT leaf
/// has its `n_labels` APT roots at `first_action + l`, each a root of label `l` owned by that
/// leaf (so no two leaves share an APT, and walking every leaf's APTs visits each APT node at
/// most once). Returns the number of SPA-CAT leaves.
///
/// This is the part of [`Abstraction::from_parts`]'s validation that needs neither the split
/// rule nor the spaces' bounds; readers of saved models that only draw or inspect them (the
/// host's `pearl tree`) run it on load.
///
/// # Errors
/// [`RestoreError::NoActions`] for `n_labels = 0`, those of the two structure checks, and
/// [`RestoreError::Apt`] (an owner out of range) or [`RestoreError::LeafData`] (a leaf whose
/// APT roots are missing or not its own).
pub fn check_structure(
    nodes: &[Node],
    apts: &[AptNode],
    n_labels: usize,
) -> Result<u16, RestoreError> {
    if n_labels == 0 {
        return Err(RestoreError::NoActions);
    }
    let leaves = crate::tree::check_structure(nodes)?;
    crate::apt::check_structure(apts)?;
    for (i, a) in apts.iter().enumerate() {
        if a.owner().index() >= nodes.len() {
            return Err(RestoreError::Apt(i as u32));
        }
    }
    for (i, node) in nodes.iter().enumerate() {
        let Node::Leaf { data, .. } = node else {
            continue;
        };
        let leaf = NodeId(i as u16);
        let bad = RestoreError::LeafData(leaf.0);
        for l in 0..n_labels {
            let root = u64::from(data.first_action.0) + l as u64;
            let a = usize::try_from(root)
                .ok()
                .and_then(|r| apts.get(r))
                .ok_or(bad)?;
            if a.parent().is_some() || usize::from(a.label()) != l || a.owner() != leaf {
                return Err(bad);
            }
        }
    }
    Ok(leaves)
}

/// The number of nodes and of leaves of the APT rooted at `root`, by an explicit walk (no
/// recursion, no scratch): descend to first children, climb through parent links. `None` when
/// the walk would leave the used part or exceed the arena's size (a validated forest never
/// does).
fn count_tree(apts: &AptForest<'_>, root: ActionId) -> Option<(u32, u32)> {
    let limit = apts.len() as u64 + 1;
    let mut nodes = 0u64;
    let mut leaves = 0u32;
    let mut cur = root;
    let mut steps = 0u64;
    loop {
        steps += 1;
        if steps > 4 * limit {
            return None;
        }
        let node = apts.node(cur)?;
        nodes += 1;
        if let Some(ch) = node.children() {
            cur = ch.first;
            continue;
        }
        leaves += 1;
        // Climb until a next sibling exists.
        let mut c = cur;
        loop {
            if c == root {
                return Some((u32::try_from(nodes).ok()?, leaves));
            }
            let p = apts.node(c)?.parent()?;
            let range = apts.node(p)?.children()?;
            if u64::from(c.0) + 1 < u64::from(range.first.0) + u64::from(range.len) {
                cur = ActionId(c.0 + 1);
                break;
            }
            c = p;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Fix;
    use crate::space::{ActionSpec, Param, Var};
    use std::vec;
    use std::vec::Vec;

    fn spaces() -> (StateSpace, ActionSpace) {
        (
            StateSpace::new(&[
                Var::continuous(0.0, 1.0),
                Var::continuous(-1.0, 1.0),
                Var::flag(),
            ])
            .unwrap(),
            ActionSpace::new(&[
                ActionSpec::new(&[Param::real(-0.05, 0.0)]).unwrap(),
                ActionSpec::new(&[]).unwrap(),
                ActionSpec::new(&[Param::real(0.0, 1.0), Param::integer(0.0, 3.0)]).unwrap(),
            ])
            .unwrap(),
        )
    }

    struct Bufs<V> {
        nodes: Vec<Node>,
        clfs: Vec<LinearClassifier>,
        apt: Vec<AptNode>,
        q: Vec<V>,
    }
    impl<V: Value> Bufs<V> {
        fn new(n: usize, c: usize, a: usize) -> Self {
            Bufs {
                nodes: vec![Node::EMPTY; n],
                clfs: vec![LinearClassifier::EMPTY; c],
                apt: vec![AptNode::EMPTY; a],
                q: vec![V::ZERO; a],
            }
        }
        fn storage(&mut self) -> Storage<'_, V> {
            Storage {
                nodes: &mut self.nodes,
                classifiers: &mut self.clfs,
                actions: &mut self.apt,
                q: &mut self.q,
                rff: &mut [],
            }
        }
    }

    #[test]
    fn q_entry_sizes() {
        assert_eq!(core::mem::size_of::<f32>(), 4);
        assert_eq!(core::mem::size_of::<Fix>(), 4);
    }

    #[test]
    fn new_errors() {
        let (s, a) = spaces();
        let mut b = Bufs::<f32>::new(4, 0, 0);
        assert_eq!(
            Abstraction::new(&s, &a, b.storage()).err(),
            Some(NewError::TooSmall(Arena::Q))
        );
        let mut b = Bufs::<f32>::new(0, 0, 8);
        assert_eq!(
            Abstraction::new(&s, &a, b.storage()).err(),
            Some(NewError::TooSmall(Arena::Nodes))
        );
        let mut b = Bufs::<f32>::new(4, 0, 2);
        assert_eq!(
            Abstraction::new(&s, &a, b.storage()).err(),
            Some(NewError::TooSmall(Arena::Actions))
        );
        let mut b = Bufs::<f32>::new(4, 0, 3);
        let ab = Abstraction::new(&s, &a, b.storage()).unwrap();
        assert_eq!((ab.num_states(), ab.num_actions()), (1, 3));
    }

    #[test]
    fn refinement_copies_values() {
        let (s, a) = spaces();
        let mut b = Bufs::<f32>::new(64, 2, 512);
        let mut ab = Abstraction::new(&s, &a, b.storage()).unwrap();
        let root = NodeId::ROOT;
        let kick = ab.actions_of_label(root, 2).next().unwrap();
        ab.set_q(kick, 2.5);
        let sub = ab.bisect_action(kick).unwrap();
        assert_eq!(sub.len, 4);
        assert!(sub.iter().all(|c| ab.q(c) == 2.5));
        assert_eq!(ab.num_actions(), 6);
        assert_eq!(ab.bisect_action(kick), Err(RefineError::NotALeaf));
        let one = ab.actions_of_label(root, 1).next().unwrap();
        assert_eq!(ab.bisect_action(one), Err(RefineError::NotRefinable));
        ab.set_q(ActionId(sub.first.0 + 1), 7.0);
        let ch = ab.bisect_state(root, &[0, 2]).unwrap();
        assert_eq!((ab.num_states(), ab.num_actions()), (4, 24));
        for c in ch.iter() {
            let qs: Vec<f32> = ab.actions(c).map(|x| ab.q(x)).collect();
            assert_eq!(qs, [0.0, 0.0, 2.5, 7.0, 2.5, 2.5]);
            assert_eq!(ab.max_q(c), 7.0);
            let t = ab.translate_action(ActionId(sub.first.0 + 1), c).unwrap();
            assert_eq!(ab.q(t), 7.0);
            assert_eq!(ab.state_of_action(t), Some(c));
        }
        // The old leaf and its actions are stale.
        assert!(!ab.is_action(kick) && !ab.is_action(sub.first));
        assert_eq!(ab.actions(root).count(), 0);
        assert_eq!(ab.max_q(root), 0.0);
        let mut rng = Pcg32::new(1, 1);
        assert_eq!(ab.greedy(root, &mut rng), None);
        assert_eq!(ab.bisect_action(sub.first), Err(RefineError::NotALeaf));
        // Lookup of a state and of an action.
        let leaf = ab.state_of(&[0.7, 0.0, 1.0]);
        assert_eq!(leaf, NodeId(ch.first.0 + 3));
        let x = ab.action_of(leaf, &Action::with2(2, 0.7, 1.0)).unwrap();
        assert_eq!(ab.q(x), 7.0);
        let y = ab.action_of(leaf, &Action::with2(2, 0.1, 2.0)).unwrap();
        assert_eq!(ab.q(y), 2.5);
        assert_eq!(ab.greedy(leaf, &mut rng), Some(x));
        assert_eq!(ab.action_of(leaf, &Action::new(9)), None);
    }

    #[test]
    fn greedy_tried_skips_untried_actions_and_falls_back() {
        let (s, a) = spaces();
        let mut b = Bufs::<f32>::new(8, 0, 64);
        let mut ab = Abstraction::new(&s, &a, b.storage()).unwrap();
        ab.initial_split(&[], 1).unwrap();
        let all: Vec<ActionId> = ab.actions(NodeId::ROOT).collect();
        assert_eq!(all.len(), 7);
        let mut rng = Pcg32::new(5, 5);
        // Nothing tried: the plain arg-max (every action, ties uniform) and its first maximum.
        let mut seen = [false; 7];
        for _ in 0..200 {
            let g = ab.greedy_tried(NodeId::ROOT, &mut rng, 0.0).unwrap();
            seen[all.iter().position(|&x| x == g).unwrap()] = true;
        }
        assert!(seen.iter().all(|&x| x), "{seen:?}");
        assert_eq!(ab.greedy_first(NodeId::ROOT, Some(0.0)), Some(all[0]));
        // Tried ones below the untried value: the plain arg-max takes an untried action, the
        // tried arg-max the best tried one; ties among the tried are uniform.
        ab.set_q(all[2], -5.0);
        ab.set_q(all[4], -3.0);
        ab.set_q(all[6], -3.0);
        let mut hits = [0u32; 2];
        for _ in 0..2000 {
            let g = ab.greedy_tried(NodeId::ROOT, &mut rng, 0.0).unwrap();
            assert!(g == all[4] || g == all[6], "{g:?}");
            hits[usize::from(g == all[6])] += 1;
            let plain = ab.greedy(NodeId::ROOT, &mut rng).unwrap();
            assert!(ab.q(plain) == 0.0);
        }
        assert!(hits.iter().all(|&h| (850..1150).contains(&h)), "{hits:?}");
        assert_eq!(ab.greedy_first(NodeId::ROOT, Some(0.0)), Some(all[4]));
        assert_eq!(ab.greedy_first(NodeId::ROOT, None), Some(all[0]));
        // "Untried" is whatever value the pairs started with.
        assert_eq!(ab.greedy_first(NodeId::ROOT, Some(-3.0)), Some(all[0]));
        assert_eq!(
            ab.greedy_tried(NodeId::ROOT, &mut rng, 1.0)
                .map(|g| ab.q(g)),
            Some(0.0)
        );
        // Not a current abstract state.
        assert_eq!(ab.greedy_first(NodeId(999), Some(0.0)), None);
    }

    #[test]
    fn greedy_ties_and_random_actions_are_uniform() {
        let (s, a) = spaces();
        let mut b = Bufs::<Fix>::new(8, 0, 64);
        let mut ab = Abstraction::new(&s, &a, b.storage()).unwrap();
        ab.initial_split(&[], 1).unwrap();
        // Labels: 0 → 2 actions, 1 → 1, 2 → 4.
        let counts: Vec<usize> = (0..3)
            .map(|l| ab.actions_of_label(NodeId::ROOT, l).count())
            .collect();
        assert_eq!(counts, [2, 1, 4]);
        let all: Vec<ActionId> = ab.actions(NodeId::ROOT).collect();
        ab.set_q(all[1], Fix::from_num(1));
        ab.set_q(all[5], Fix::from_num(1));
        let mut rng = Pcg32::new(3, 3);
        let mut hits = [0u32; 2];
        for _ in 0..2000 {
            let g = ab.greedy(NodeId::ROOT, &mut rng).unwrap();
            assert!(g == all[1] || g == all[5]);
            hits[usize::from(g == all[5])] += 1;
        }
        assert!(hits.iter().all(|&h| (850..1150).contains(&h)), "{hits:?}");
        let mut per_label = [0u32; 3];
        for _ in 0..3000 {
            let r = ab.random_action(NodeId::ROOT, &mut rng).unwrap();
            per_label[usize::from(ab.label_of(r).unwrap())] += 1;
        }
        assert!(
            per_label.iter().all(|&h| (850..1150).contains(&h)),
            "{per_label:?}"
        );
    }

    #[test]
    fn full_arena_during_state_split_changes_nothing() {
        let (s, a) = spaces();
        // 3 roots + 4 copies of 3 = 15 fits, a second split of a child needs 12 more.
        let mut b = Bufs::<f32>::new(64, 1, 20);
        let mut ab = Abstraction::new(&s, &a, b.storage()).unwrap();
        let ch = ab.bisect_state(NodeId::ROOT, &[0, 1]).unwrap();
        assert_eq!(ab.apts().len(), 15);
        let nodes: Vec<Node> = ab.tree().nodes().to_vec();
        let apt: Vec<AptNode> = ab.apts().nodes().to_vec();
        let (ns, na) = (ab.num_states(), ab.num_actions());
        assert_eq!(
            ab.bisect_state(ch.first, &[0, 1]),
            Err(RefineError::Full(Arena::Actions))
        );
        let mut clf = LinearClassifier::EMPTY;
        clf.n_classes = 2;
        assert_eq!(
            ab.split_state_classifier(ch.first, &clf),
            Err(RefineError::Full(Arena::Actions))
        );
        assert_eq!(ab.tree().nodes(), &nodes[..]);
        assert_eq!(ab.apts().nodes(), &apt[..]);
        assert_eq!((ab.num_states(), ab.num_actions()), (ns, na));
        // Exactly full: 5 free slots, a kick bisection needs 4, then 1 is left.
        let kick = ab.actions_of_label(ch.first, 2).next().unwrap();
        ab.bisect_action(kick).unwrap();
        let kick2 = ab
            .actions_of_label(NodeId(ch.first.0 + 1), 2)
            .next()
            .unwrap();
        assert_eq!(
            ab.bisect_action(kick2),
            Err(RefineError::Full(Arena::Actions))
        );
        let a0 = ab.actions_of_label(ch.first, 0).next().unwrap();
        assert_eq!(ab.apts().free(), 1);
        assert_eq!(ab.bisect_action(a0), Err(RefineError::Full(Arena::Actions)));
    }

    #[test]
    fn initial_split_rounds() {
        let (s, a) = spaces();
        let mut b = Bufs::<f32>::new(64, 0, 1024);
        let mut ab = Abstraction::new(&s, &a, b.storage()).unwrap();
        ab.initial_split(&[&[0, 1], &[2, 2, 0]], 2).unwrap();
        // x,y → 4; then flag and x again → 4 × 4.
        assert_eq!(ab.num_states(), 16);
        // Per state: label 0 → 4, label 1 → 1, label 2: real 4 intervals × integer 4 = 16.
        for leaf in ab.leaves() {
            assert_eq!(ab.actions(leaf).count(), 21);
        }
        assert_eq!(ab.num_actions(), 16 * 21);
        assert_eq!(
            ab.initial_split(&[&[7]], 0),
            Err(RefineError::BadVariable(7))
        );
    }
}
