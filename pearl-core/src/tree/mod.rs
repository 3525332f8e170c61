//! The SPA-CAT arena: nodes (axis split, linear-classifier split, RFF-classifier split, leaf)
//! and lookup as one walk.
//!
//! The SPA-CAT (paper, "State and Action Abstractions") is a tree over the state space whose
//! leaves are the abstract states. An internal node splits its region in one of three ways:
//!
//! - by **axis bisection** ([`Node::Axis`], uniform refinement): `m ≤` [`MAX_AXIS_VARS`] chosen
//!   variables are cut at their midpoints, giving `2^m` children stored contiguously; the child
//!   index is the bit pattern "`s[vars[i]] ≥ mids[i]`" (bit `i` for the `i`-th split variable);
//! - by a **linear classifier** ([`Node::Classifier`], flexible refinement with the linear SVM):
//!   an index into the classifier arena; the child is [`LinearClassifier::predict`];
//! - by an **RFF classifier** ([`Node::Rff`], flexible refinement with `Kernel::Rff`): an index
//!   into the RFF arena the tree is lent; the child is the prediction of the linear SVM on the
//!   state's random Fourier features.
//!
//! A classifier split's children share the parent's box.
//!
//! # Interval semantics (docs/algorithm.md §1)
//!
//! A box is `[lo, hi)` per variable — lower bound inclusive, upper exclusive — except where `hi` is
//! the space's upper bound, which is inclusive. [`SpaCat::lookup`] first **clamps** every value to
//! the space's bounds (NaN goes to the lower bound, a missing trailing variable reads as its lower
//! bound), so every `f32` vector, in range or not, reaches exactly one leaf; a value equal to the
//! space's upper bound goes to the top child.
//!
//! Integer and flag variables: a box holds the integers in it (`ceil(lo) ..= ceil(hi) − 1`, or
//! `..= floor(hi)` when the upper bound is closed). It is refinable while it holds at least two
//! integers; it is cut on an integer boundary so each child holds at least one: the integers
//! `{a..=b}` become `{a..=m}` and `{m+1..=b}` with `m = ⌊(a+b)/2⌋`, i.e. the split value is
//! `m + 1`. (The reference cuts integer variables at the real midpoint; for an even number of
//! integers the partition is the same, for an odd number the middle integer goes to the lower
//! child here and to the upper child there. Its rule can also make empty children, which cannot
//! happen here.) Continuous variables are refinable while wider than [`SplitRule::min_width`]
//! (default 0.001) and cut at the exact `f32` midpoint (computed in `f64` and rounded once); the
//! reference rounds the midpoint to 3 decimals in `float32`, available as
//! [`Midpoint::Round3`].
//!
//! # Handles and memory
//!
//! Nodes live in a caller-lent slice (`&mut [Node]`, empty slots are [`Node::EMPTY`]); a
//! [`NodeId`] is an index into it (at most 65 535 nodes are used). Children are always allocated
//! after their parent, so lookup walks strictly increasing indices: it is one loop, bounded by the
//! number of nodes, and can neither fail nor loop. A node that is split stays in the arena as an
//! internal node; a [`NodeId`] that is not a leaf (a stale handle after a split, or an index past
//! the used part) makes the leaf-only operations return [`RefineError::NotALeaf`] or `None`.
//!
//! RAM cost (checked by a unit test): one [`Node`] is **28 bytes**; one [`LinearClassifier`] is
//! 1 864 bytes (its fixed-size weight matrix), and only flexible refinement uses them (one per
//! classifier split). A uniform split of `m` variables uses `2^m` nodes and leaves the parent in
//! place, so a tree with `L` leaves built by `m`-variable splits has about `L·2^m/(2^m − 1)`
//! nodes: size the node arena at about twice the expected number of abstract states (Office:
//! ~500 states → 1 024 nodes, 28 KiB; Soccer-uniform: ~700 states → 2 048 nodes, 56 KiB).
//!
//! # Files
//!
//! - this file: the arena itself, [`SpaCat`] (building a one-leaf tree, the accessors, lookup,
//!   node depth and boxes), with the limits and the [`Arena`] / [`NewError`] types;
//! - `node`: the records the arena holds ([`NodeId`], [`Node`], [`LeafData`], [`Children`]);
//! - `region`: boxes and where they are cut ([`StateBox`], [`SplitRule`], [`Midpoint`]);
//! - `split`: the refinements that grow the tree (axis bisection, classifier and RFF splits,
//!   their plans and undo) and [`RefineError`];
//! - `restore`: rebuilding a saved tree ([`SpaCat::from_parts`], [`check_structure`]) and
//!   [`RestoreError`].

mod node;
mod region;
mod restore;
mod split;
#[cfg(test)]
mod tests;

pub use node::{Children, LeafData, Node, NodeId};
pub use region::{Midpoint, SplitRule, StateBox};
pub(crate) use region::{integer_range, split_value};
pub use restore::{RestoreError, check_structure};
pub use split::RefineError;

use crate::space::{MAX_STATE_VARS, StateSpace, VarKind};
use crate::svm::{LinearClassifier, RffClassifier};
use node::children_of;

/// Most variables one axis split can cut at once (`2^4 = 16` children). Larger requests (e.g.
/// Soccer's initial split of 9 variables) are done by [`crate::abstraction::Abstraction::initial_split`] as
/// consecutive splits of at most this many variables, which gives the same partition.
pub const MAX_AXIS_VARS: usize = 4;

/// Most nodes a SPA-CAT uses (ids are `u16`, `u16::MAX` is [`NodeId::NONE`]).
pub const MAX_NODES: usize = u16::MAX as usize;

/// Which arena an error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Arena {
    /// SPA-CAT nodes.
    Nodes,
    /// Classifiers of classifier splits.
    Classifiers,
    /// APT nodes (the usable size is the smaller of the APT and Q slices).
    Actions,
    /// Q values.
    Q,
    /// TD(λ) traces.
    Traces,
}

impl core::fmt::Display for Arena {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Arena::Nodes => "SPA-CAT node",
            Arena::Classifiers => "classifier",
            Arena::Actions => "APT node",
            Arena::Q => "Q-value",
            Arena::Traces => "trace",
        })
    }
}

/// Why a structure could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum NewError {
    /// The arena has no slot (or too few for the initial structure).
    TooSmall(Arena),
    /// The action space has no label, so no abstract action could exist.
    NoActions,
}

impl core::fmt::Display for NewError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            NewError::TooSmall(a) => write!(f, "the {a} arena is too small"),
            NewError::NoActions => f.write_str("the action space has no label"),
        }
    }
}

impl core::error::Error for NewError {}

/// The SPA-CAT: a tree over the state space in caller-lent arenas.
#[derive(Debug)]
pub struct SpaCat<'a> {
    nodes: &'a mut [Node],
    classifiers: &'a mut [LinearClassifier],
    rff: &'a mut [RffClassifier],
    n_rff: u16,
    len: u16,
    n_classifiers: u16,
    n_leaves: u16,
    n_vars: u8,
    kinds: [VarKind; MAX_STATE_VARS],
    lo: [f32; MAX_STATE_VARS],
    hi: [f32; MAX_STATE_VARS],
    rule: SplitRule,
}

impl<'a> SpaCat<'a> {
    /// A SPA-CAT over `space` with a single leaf (the root), default [`SplitRule`].
    ///
    /// `nodes` and `classifiers` are the arenas (only the first [`MAX_NODES`] node slots are
    /// used; `classifiers` may be empty when only uniform refinement is used). Bounds are stored
    /// as `f32`.
    ///
    /// # Errors
    /// [`NewError::TooSmall`]`(Nodes)` when `nodes` is empty.
    pub fn new(
        space: &StateSpace,
        nodes: &'a mut [Node],
        classifiers: &'a mut [LinearClassifier],
    ) -> Result<Self, NewError> {
        Self::with_rule(space, nodes, classifiers, SplitRule::DEFAULT)
    }

    /// As [`SpaCat::new`] with an explicit split rule.
    ///
    /// # Errors
    /// [`NewError::TooSmall`]`(Nodes)` when `nodes` is empty.
    pub fn with_rule(
        space: &StateSpace,
        nodes: &'a mut [Node],
        classifiers: &'a mut [LinearClassifier],
        rule: SplitRule,
    ) -> Result<Self, NewError> {
        let cap = nodes.len().min(MAX_NODES);
        let nodes = match nodes.get_mut(..cap) {
            Some(n) if !n.is_empty() => n,
            _ => return Err(NewError::TooSmall(Arena::Nodes)),
        };
        let ccap = classifiers.len().min(usize::from(u16::MAX));
        let classifiers = classifiers.get_mut(..ccap).unwrap_or_default();
        let mut kinds = [VarKind::Continuous; MAX_STATE_VARS];
        let mut lo = [0.0f32; MAX_STATE_VARS];
        let mut hi = [0.0f32; MAX_STATE_VARS];
        for (i, v) in space.vars().iter().enumerate().take(MAX_STATE_VARS) {
            kinds[i] = v.kind;
            lo[i] = v.low as f32;
            hi[i] = v.high as f32;
        }
        nodes[0] = Node::Leaf {
            parent: NodeId::NONE,
            data: LeafData::EMPTY,
        };
        Ok(SpaCat {
            nodes,
            classifiers,
            rff: &mut [],
            n_rff: 0,
            len: 1,
            n_classifiers: 0,
            n_leaves: 1,
            n_vars: space.len().min(MAX_STATE_VARS) as u8,
            kinds,
            lo,
            hi,
            rule,
        })
    }

    /// The split rule.
    pub fn rule(&self) -> &SplitRule {
        &self.rule
    }
    /// Number of state variables.
    pub fn n_vars(&self) -> usize {
        usize::from(self.n_vars)
    }
    /// The used nodes (index = [`NodeId`]).
    pub fn nodes(&self) -> &[Node] {
        self.nodes.get(..usize::from(self.len)).unwrap_or_default()
    }
    /// The node `id`, if used.
    pub fn node(&self, id: NodeId) -> Option<&Node> {
        self.nodes().get(id.index())
    }
    /// Number of used nodes.
    pub fn len(&self) -> usize {
        usize::from(self.len)
    }
    /// Always `false`: the root always exists.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Number of node slots.
    pub fn capacity(&self) -> usize {
        self.nodes.len()
    }
    /// Number of free node slots.
    pub fn free(&self) -> usize {
        self.capacity().saturating_sub(self.len())
    }
    /// Number of leaves (abstract states).
    pub fn num_leaves(&self) -> usize {
        usize::from(self.n_leaves)
    }
    /// Number of classifiers stored / classifier slots.
    pub fn classifiers_used(&self) -> (usize, usize) {
        (usize::from(self.n_classifiers), self.classifiers.len())
    }
    /// Lends the arena of random-Fourier-feature classifiers (for [`SpaCat::split_rff`]);
    /// ignored once an RFF split exists. Without it, RFF splits report
    /// [`RefineError::Full`]`(Classifiers)`.
    pub fn set_rff_storage(&mut self, rff: &'a mut [RffClassifier]) {
        if self.n_rff == 0 {
            let cap = rff.len().min(usize::from(u16::MAX));
            self.rff = rff.get_mut(..cap).unwrap_or_default();
        }
    }
    /// The stored RFF classifiers (index = an RFF node's `classifier` field).
    pub fn rff_classifiers(&self) -> &[RffClassifier] {
        self.rff.get(..usize::from(self.n_rff)).unwrap_or_default()
    }
    /// The stored classifiers (index = a classifier node's `classifier` field).
    pub fn classifiers(&self) -> &[LinearClassifier] {
        self.classifiers
            .get(..usize::from(self.n_classifiers))
            .unwrap_or_default()
    }
    /// The classifier of a classifier node.
    pub fn classifier(&self, id: NodeId) -> Option<&LinearClassifier> {
        match self.node(id)? {
            Node::Classifier { classifier, .. } => self.classifiers.get(usize::from(*classifier)),
            _ => None,
        }
    }
    /// Whether `id` is a current leaf.
    pub fn is_leaf(&self, id: NodeId) -> bool {
        self.node(id).is_some_and(Node::is_leaf)
    }
    /// The children of an internal node.
    pub fn children(&self, id: NodeId) -> Option<Children> {
        children_of(self.node(id)?)
    }
    /// The leaves, in id order.
    pub fn leaves(&self) -> impl Iterator<Item = NodeId> + '_ {
        self.nodes()
            .iter()
            .enumerate()
            .filter(|(_, n)| n.is_leaf())
            .map(|(i, _)| NodeId(i as u16))
    }
    /// The APT record of a leaf.
    pub fn leaf_data(&self, id: NodeId) -> Option<LeafData> {
        match self.node(id)? {
            Node::Leaf { data, .. } => Some(*data),
            _ => None,
        }
    }
    /// Sets the APT record of a leaf; `false` if `id` is not a leaf.
    pub(crate) fn set_leaf_data(&mut self, id: NodeId, new: LeafData) -> bool {
        let len = self.len();
        match self
            .nodes
            .get_mut(..len)
            .and_then(|n| n.get_mut(id.index()))
        {
            Some(Node::Leaf { data, .. }) => {
                *data = new;
                true
            }
            _ => false,
        }
    }

    /// The leaf (abstract state) of state `s` (docs/algorithm.md §1: every state maps to exactly one
    /// leaf).
    ///
    /// Each value is first clamped to the space's bounds (NaN to the lower bound; variables
    /// missing from `s` read as their lower bound; extra values are ignored). The walk is one
    /// loop over strictly increasing node ids, so it ends within [`SpaCat::len`] steps; on a
    /// well-formed tree (the only kind this type builds) it always ends at a leaf.
    pub fn lookup(&self, s: &[f32]) -> NodeId {
        let x = self.clamp_state(s);
        self.lookup_clamped(&x)
    }

    /// `s` clamped to the space (see [`SpaCat::lookup`]).
    pub fn clamp_state(&self, s: &[f32]) -> [f32; MAX_STATE_VARS] {
        let mut x = [0.0f32; MAX_STATE_VARS];
        let n = self.n_vars();
        for (v, xv) in x.iter_mut().enumerate().take(n) {
            let lo = self.lo[v];
            let raw = s.get(v).copied().unwrap_or(lo);
            *xv = crate::math::clampf(raw, lo, self.hi[v]);
        }
        x
    }

    fn lookup_clamped(&self, x: &[f32; MAX_STATE_VARS]) -> NodeId {
        let nodes = self.nodes();
        let mut id = 0usize;
        for _ in 0..nodes.len() {
            let next = match nodes.get(id) {
                Some(Node::Axis {
                    first_child,
                    n_vars,
                    vars,
                    mids,
                    ..
                }) => {
                    let mut c = 0usize;
                    for i in 0..usize::from(*n_vars).min(MAX_AXIS_VARS) {
                        let v = usize::from(vars[i]);
                        if x.get(v).copied().unwrap_or(f32::NAN) >= mids[i] {
                            c |= 1 << i;
                        }
                    }
                    first_child.index() + c
                }
                Some(Node::Classifier {
                    first_child,
                    n_children,
                    classifier,
                    ..
                }) => {
                    let c = self
                        .classifiers
                        .get(usize::from(*classifier))
                        .map_or(0, |clf| clf.predict(&x[..self.n_vars()]));
                    first_child.index() + c.min(usize::from(*n_children).saturating_sub(1))
                }
                Some(Node::Rff {
                    first_child,
                    n_children,
                    classifier,
                    ..
                }) => {
                    let c = self
                        .rff
                        .get(usize::from(*classifier))
                        .map_or(0, |clf| clf.predict(&x[..self.n_vars()]));
                    first_child.index() + c.min(usize::from(*n_children).saturating_sub(1))
                }
                _ => break,
            };
            if next <= id || next >= nodes.len() {
                break;
            }
            id = next;
        }
        NodeId(id as u16)
    }

    /// The depth of node `id` (the root has depth 0), or `None` for an unused id.
    pub fn depth(&self, id: NodeId) -> Option<usize> {
        self.node(id)?;
        let mut d = 0;
        let mut cur = id;
        while let Some(p) = self.node(cur).and_then(Node::parent) {
            if p >= cur {
                break;
            }
            d += 1;
            cur = p;
        }
        Some(d)
    }

    /// The root box: the whole state space (every upper bound closed).
    pub fn root_box(&self) -> StateBox {
        let n = self.n_vars();
        StateBox {
            n: self.n_vars,
            kinds: self.kinds,
            lo: self.lo,
            hi: self.hi,
            closed: if n >= 32 { u32::MAX } else { (1u32 << n) - 1 },
        }
    }

    /// The box of node `id` (classifier children share their parent's box), or `None` for an
    /// unused id. Computed by walking to the root, `O(depth · MAX_AXIS_VARS)`.
    pub fn state_box(&self, id: NodeId) -> Option<StateBox> {
        self.node(id)?;
        let mut b = self.root_box();
        let mut cur = id;
        while let Some(p) = self.node(cur).and_then(Node::parent) {
            if p >= cur {
                break;
            }
            if let Some(Node::Axis {
                first_child,
                n_vars,
                vars,
                mids,
                ..
            }) = self.node(p)
            {
                let c = cur.index().saturating_sub(first_child.index());
                for i in 0..usize::from(*n_vars).min(MAX_AXIS_VARS) {
                    let v = usize::from(vars[i]);
                    if v >= MAX_STATE_VARS {
                        continue;
                    }
                    if c & (1 << i) != 0 {
                        if mids[i] > b.lo[v] {
                            b.lo[v] = mids[i];
                        }
                    } else if mids[i] <= b.hi[v] {
                        b.hi[v] = mids[i];
                        b.closed &= !(1u32 << v);
                    }
                }
            }
            cur = p;
        }
        Some(b)
    }

    /// Whether variable `var` of leaf `id` can be cut (docs/algorithm.md §1); `false` for a non-leaf
    /// or an out-of-range variable.
    pub fn is_refinable_var(&self, id: NodeId, var: usize) -> bool {
        self.is_leaf(id)
            && self
                .state_box(id)
                .is_some_and(|b| b.is_refinable(var, &self.rule))
    }
}
