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

use crate::apt::ActionId;
use crate::space::{MAX_STATE_VARS, StateSpace, VarKind};
use crate::svm::{LinearClassifier, MAX_CLASSES, RffClassifier};

/// Most variables one axis split can cut at once (`2^4 = 16` children). Larger requests (e.g.
/// Soccer's initial split of 9 variables) are done by [`crate::q::Abstraction::initial_split`] as
/// consecutive splits of at most this many variables, which gives the same partition.
pub const MAX_AXIS_VARS: usize = 4;

/// Most nodes a SPA-CAT uses (ids are `u16`, `u16::MAX` is [`NodeId::NONE`]).
pub const MAX_NODES: usize = u16::MAX as usize;

/// A handle to a SPA-CAT node: its index in the node arena.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct NodeId(pub u16);

impl NodeId {
    /// No node (the root's parent).
    pub const NONE: NodeId = NodeId(u16::MAX);
    /// The root of every SPA-CAT.
    pub const ROOT: NodeId = NodeId(0);
    /// The index as `usize`.
    #[inline]
    pub const fn index(self) -> usize {
        self.0 as usize
    }
}

/// What a leaf records about its action parameter trees (set by [`crate::q::Abstraction`]).
///
/// The APT roots of the leaf's labels are the consecutive ids `first_action + label`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LeafData {
    /// The APT root of label 0; label `l`'s root is `first_action + l`.
    pub first_action: ActionId,
    /// Number of APT nodes (internal and leaf) in this leaf's APTs.
    pub apt_nodes: u32,
    /// Number of abstract actions (APT leaves) of this leaf, over all labels.
    pub actions: u32,
}

impl LeafData {
    /// A leaf without APTs.
    pub const EMPTY: LeafData = LeafData {
        first_action: ActionId::NONE,
        apt_nodes: 0,
        actions: 0,
    };
}

/// One slot of the SPA-CAT node arena.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Node {
    /// An unused slot.
    Empty,
    /// An abstract state.
    Leaf {
        /// The parent node ([`NodeId::NONE`] for the root).
        parent: NodeId,
        /// The leaf's action parameter trees.
        data: LeafData,
    },
    /// Bisection of `n_vars` variables at `mids`; `2^n_vars` children from `first_child` on.
    Axis {
        /// The parent node.
        parent: NodeId,
        /// The first of the `2^n_vars` contiguous children.
        first_child: NodeId,
        /// Number of split variables, `1..=MAX_AXIS_VARS`.
        n_vars: u8,
        /// The split variables (the first `n_vars` entries are used).
        vars: [u8; MAX_AXIS_VARS],
        /// The split values: `s[vars[i]] ≥ mids[i]` sets bit `i` of the child index.
        mids: [f32; MAX_AXIS_VARS],
    },
    /// A classifier split: child `predict(s)` of the `n_children` contiguous children.
    Classifier {
        /// The parent node.
        parent: NodeId,
        /// The first of the `n_children` contiguous children.
        first_child: NodeId,
        /// Number of children (= the classifier's classes), `2..=MAX_CLASSES`.
        n_children: u8,
        /// Index into the classifier arena.
        classifier: u16,
    },
    /// A random-Fourier-feature classifier split (the RBF-kernel approximation of flexible
    /// refinement): child `predict(s)` of the `n_children` contiguous children.
    Rff {
        /// The parent node.
        parent: NodeId,
        /// The first of the `n_children` contiguous children.
        first_child: NodeId,
        /// Number of children (= the classifier's classes), `2..=MAX_CLASSES`.
        n_children: u8,
        /// Index into the RFF classifier arena ([`SpaCat::set_rff_storage`]).
        classifier: u16,
    },
}

impl Node {
    /// An empty slot, for `vec![Node::EMPTY; n]` or a `static` array.
    pub const EMPTY: Node = Node::Empty;

    /// The parent of a used node (`None` for the root and for empty slots).
    pub fn parent(&self) -> Option<NodeId> {
        let p = match self {
            Node::Empty => return None,
            Node::Leaf { parent, .. }
            | Node::Axis { parent, .. }
            | Node::Classifier { parent, .. }
            | Node::Rff { parent, .. } => *parent,
        };
        if p == NodeId::NONE { None } else { Some(p) }
    }

    /// `true` for a leaf.
    pub fn is_leaf(&self) -> bool {
        matches!(self, Node::Leaf { .. })
    }
}

/// How boxes are cut.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub struct SplitRule {
    /// A real interval is refinable while `hi − lo > min_width` (docs/algorithm.md §1: 0.001).
    pub min_width: f32,
    /// Where a real interval is cut.
    pub midpoint: Midpoint,
}

impl SplitRule {
    /// `min_width` 0.001, exact midpoints.
    pub const DEFAULT: SplitRule = SplitRule {
        min_width: 0.001,
        midpoint: Midpoint::Exact,
    };
    /// A rule with the given minimum width and midpoint.
    pub const fn new(min_width: f32, midpoint: Midpoint) -> Self {
        SplitRule {
            min_width,
            midpoint,
        }
    }
}

impl Default for SplitRule {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Where a real interval `[lo, hi)` is cut.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Midpoint {
    /// `(lo + hi) / 2` computed in `f64` and rounded once to `f32` (pearl's default).
    Exact,
    /// The reference's rule: the midpoint rounded to 3 decimals (`round(x·1000)/1000`, half away
    /// from zero), as `f32`. When that value is not strictly inside `(lo, hi)` the exact
    /// midpoint is used instead, so no child is ever empty.
    Round3,
}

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

/// Why a refinement was refused. In every case the abstraction is left exactly as it was.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum RefineError {
    /// The arena has no room for the new nodes (an ordinary outcome: refinement stops).
    Full(Arena),
    /// The handle is not a current leaf (an internal node, a stale or foreign handle).
    NotALeaf,
    /// A requested variable (or every parameter) cannot be cut any more.
    NotRefinable,
    /// A variable index is out of range or repeated; the index.
    BadVariable(usize),
    /// An empty variable list, or more than [`MAX_AXIS_VARS`] variables.
    BadVariableCount,
    /// A classifier with fewer than 2 or more than [`MAX_CLASSES`] classes.
    BadClassifier,
}

impl core::fmt::Display for RefineError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RefineError::Full(a) => write!(f, "the {a} arena is full"),
            RefineError::NotALeaf => f.write_str("not a current leaf"),
            RefineError::NotRefinable => f.write_str("not refinable"),
            RefineError::BadVariable(v) => write!(f, "variable {v} is out of range or repeated"),
            RefineError::BadVariableCount => {
                write!(f, "an axis split needs 1..={MAX_AXIS_VARS} variables")
            }
            RefineError::BadClassifier => {
                write!(f, "a classifier split needs 2..={MAX_CLASSES} classes")
            }
        }
    }
}

impl core::error::Error for RefineError {}

/// Why saved learning state could not be restored (see [`SpaCat::from_parts`],
/// [`crate::apt::AptForest::from_parts`], [`crate::q::Abstraction::from_parts`] and
/// [`crate::agent::Agent::restore`]). A corrupted or foreign file gives one of these, never a
/// panic or a tree that differs from the one saved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum RestoreError {
    /// An arena is empty or smaller than the saved part that must fit in it.
    TooSmall(Arena),
    /// The action space has no label.
    NoActions,
    /// SPA-CAT node `i` is inconsistent (kind, parent, children, split values).
    Node(u16),
    /// Classifier `i` is malformed (class count, features, non-finite numbers).
    Classifier(u16),
    /// RFF classifier `i` is malformed (class or feature counts, variables, non-finite
    /// numbers).
    RffClassifier(u16),
    /// APT node `i` is inconsistent (flags, label, box, parent, children, owner).
    Apt(u32),
    /// The APT record of SPA-CAT leaf `i` does not match its APTs.
    LeafData(u16),
    /// Q value `i` is not finite.
    Q(u32),
    /// A saved scalar of the agent is out of range (the name).
    Value(&'static str),
    /// The state was not saved at a refinement boundary (statistics not empty).
    NotAtBoundary,
}

impl core::fmt::Display for RestoreError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RestoreError::TooSmall(a) => {
                write!(f, "the {a} arena is too small for the saved state")
            }
            RestoreError::NoActions => f.write_str("the action space has no label"),
            RestoreError::Node(i) => write!(f, "SPA-CAT node {i} is inconsistent"),
            RestoreError::Classifier(i) => write!(f, "classifier {i} is malformed"),
            RestoreError::RffClassifier(i) => write!(f, "RFF classifier {i} is malformed"),
            RestoreError::Apt(i) => write!(f, "APT node {i} is inconsistent"),
            RestoreError::LeafData(i) => write!(f, "the APT record of leaf {i} is inconsistent"),
            RestoreError::Q(i) => write!(f, "Q value {i} is not finite"),
            RestoreError::Value(what) => write!(f, "saved `{what}` is out of range"),
            RestoreError::NotAtBoundary => {
                f.write_str("the state was not saved at a refinement boundary")
            }
        }
    }
}

impl core::error::Error for RestoreError {}

/// The children range of a split node (`None` for a leaf or an empty slot): `2^n_vars`
/// children for an axis split (`n_vars` capped at [`MAX_AXIS_VARS`]), `n_children` for a
/// classifier or RFF split.
fn children_of(node: &Node) -> Option<Children> {
    match node {
        Node::Axis {
            first_child,
            n_vars,
            ..
        } => Some(Children {
            first: *first_child,
            len: 1u16 << (*n_vars).min(MAX_AXIS_VARS as u8),
        }),
        Node::Classifier {
            first_child,
            n_children,
            ..
        }
        | Node::Rff {
            first_child,
            n_children,
            ..
        } => Some(Children {
            first: *first_child,
            len: u16::from(*n_children),
        }),
        Node::Leaf { .. } | Node::Empty => None,
    }
}

/// The links of node `i` of `nodes` (see [`check_structure`]): a used slot; the root (`i = 0`)
/// without a parent, any other node with a parent of smaller index whose children range holds
/// it; a split with 1..=[`MAX_AXIS_VARS`] variables or 2..=[`MAX_CLASSES`] children, its
/// children range after it and inside `nodes`, each child naming it as its parent. Constant
/// work per link: at most [`MAX_CLASSES`] children are looked at.
fn structure_ok(nodes: &[Node], i: usize) -> bool {
    let Some(node) = nodes.get(i) else {
        return false;
    };
    let parent_ok = match (i, node) {
        (_, Node::Empty) => false,
        (0, n) => n.parent().is_none(),
        (_, n) => n.parent().is_some_and(|p| {
            p.index() < i
                && nodes
                    .get(p.index())
                    .and_then(children_of)
                    .is_some_and(|ch| i < MAX_NODES && ch.contains(NodeId(i as u16)))
        }),
    };
    if !parent_ok {
        return false;
    }
    let count_ok = match node {
        Node::Axis { n_vars, .. } => (1..=MAX_AXIS_VARS).contains(&usize::from(*n_vars)),
        Node::Classifier { n_children, .. } | Node::Rff { n_children, .. } => {
            (2..=MAX_CLASSES).contains(&usize::from(*n_children))
        }
        Node::Leaf { .. } | Node::Empty => true,
    };
    if !count_ok {
        return false;
    }
    match children_of(node) {
        None => true,
        Some(ch) => {
            let end = ch.first.index() + usize::from(ch.len);
            ch.first.index() > i
                && end <= nodes.len()
                && ch
                    .iter()
                    .all(|c| nodes.get(c.index()).and_then(Node::parent) == Some(NodeId(i as u16)))
        }
    }
}

/// Checks that `nodes` (a SPA-CAT's used node slots, as saved) form one tree rooted at node 0,
/// before anything walks it, and returns its number of leaves. Linear time and no storage.
///
/// Conditions: 1..=[`MAX_NODES`] nodes, none [`Node::Empty`]; node 0 has no parent; every other
/// node `i` names a parent `p < i` whose children range holds `i`; every split has
/// 1..=[`MAX_AXIS_VARS`] variables or 2..=[`MAX_CLASSES`] children, and its children range lies
/// after it, inside `nodes`, each child naming the split as its parent.
///
/// Why that is a tree: a node has one parent field, and a range member must name its owner, so
/// the children ranges are disjoint and the child relation is exactly the parent relation; that
/// relation strictly decreases indices, so it has no cycle and, node 0 being the only node
/// without a parent, every node is reached from the root exactly once (through its parent),
/// and every walk down the tree ends after at most `nodes.len()` steps. A "tree" whose splits
/// share children (a DAG, whose walks can take exponential time) is refused. It does not check
/// the split values or classifier indices: [`SpaCat::from_parts`] does, on top of this.
///
/// # Errors
/// [`RestoreError::TooSmall`]`(Nodes)` for 0 or more than [`MAX_NODES`] nodes,
/// [`RestoreError::Node`] naming the first node whose links are wrong, [`RestoreError::Node`]`(0)`
/// for a tree without a leaf.
pub fn check_structure(nodes: &[Node]) -> Result<u16, RestoreError> {
    if nodes.is_empty() || nodes.len() > MAX_NODES {
        return Err(RestoreError::TooSmall(Arena::Nodes));
    }
    let mut leaves = 0u16;
    for (i, node) in nodes.iter().enumerate() {
        let bad = RestoreError::Node(i as u16);
        if !structure_ok(nodes, i) {
            return Err(bad);
        }
        if node.is_leaf() {
            leaves = leaves.checked_add(1).ok_or(bad)?;
        }
    }
    if leaves == 0 {
        return Err(RestoreError::Node(0));
    }
    Ok(leaves)
}

/// A contiguous run of sibling nodes: the children of one split.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Children {
    /// The first child.
    pub first: NodeId,
    /// How many children.
    pub len: u16,
}

impl Children {
    /// The children's ids, in order.
    pub fn iter(&self) -> impl Iterator<Item = NodeId> + use<> {
        let first = self.first.0;
        (0..self.len).map(move |i| NodeId(first.saturating_add(i)))
    }
    /// Whether `id` is one of these children.
    pub fn contains(&self, id: NodeId) -> bool {
        id.0 >= self.first.0 && u32::from(id.0) < u32::from(self.first.0) + u32::from(self.len)
    }
}

/// The box of a node: per variable `[lo, hi)`, or `[lo, hi]` where the bound is the space's own
/// upper bound (bit `v` of `closed`). Integer variables hold the integers in the box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StateBox {
    /// Number of variables.
    pub n: u8,
    /// Per variable: its kind.
    pub kinds: [VarKind; MAX_STATE_VARS],
    /// Per variable: the inclusive lower bound.
    pub lo: [f32; MAX_STATE_VARS],
    /// Per variable: the upper bound (exclusive unless closed).
    pub hi: [f32; MAX_STATE_VARS],
    /// Bit `v`: the upper bound of variable `v` is inclusive (it is the space's upper bound).
    pub closed: u32,
}

impl StateBox {
    /// Whether `s` lies in the box (lower inclusive, upper exclusive unless closed). `s` must
    /// have the box's length.
    pub fn contains(&self, s: &[f32]) -> bool {
        let n = usize::from(self.n);
        if s.len() != n {
            return false;
        }
        (0..n).all(|v| {
            let x = s.get(v).copied().unwrap_or(f32::NAN);
            let lo = self.lo.get(v).copied().unwrap_or(0.0);
            let hi = self.hi.get(v).copied().unwrap_or(0.0);
            x >= lo && (x < hi || (self.closed & (1 << v) != 0 && x <= hi))
        })
    }

    /// Whether variable `v` of this box can be cut under `rule`.
    pub fn is_refinable(&self, v: usize, rule: &SplitRule) -> bool {
        self.split_value(v, rule).is_some()
    }

    /// The value variable `v` would be cut at, if it is refinable.
    pub fn split_value(&self, v: usize, rule: &SplitRule) -> Option<f32> {
        if v >= usize::from(self.n) {
            return None;
        }
        let integer = !matches!(self.kinds.get(v)?, VarKind::Continuous);
        split_value(
            integer,
            *self.lo.get(v)?,
            *self.hi.get(v)?,
            self.closed & (1 << v) != 0,
            rule,
        )
    }
}

/// The integers `first ..= last` held by `[lo, hi)` (or `[lo, hi]` if `closed`); empty when
/// `first > last`. Shared by state boxes and APT parameter boxes.
pub(crate) fn integer_range(lo: f32, hi: f32, closed: bool) -> (i64, i64) {
    let first = crate::math::ceil(f64::from(lo)) as i64;
    let last = if closed {
        crate::math::floor(f64::from(hi)) as i64
    } else {
        (crate::math::ceil(f64::from(hi)) as i64).saturating_sub(1)
    };
    (first, last)
}

/// The split value of one interval, or `None` if it is not refinable (docs/algorithm.md §1).
///
/// Integer intervals `{a..=b}` (`b ≥ a + 1`) split at `⌊(a+b)/2⌋ + 1`; real intervals wider than
/// `min_width` split at the midpoint chosen by `rule` (strictly inside the interval).
pub(crate) fn split_value(
    integer: bool,
    lo: f32,
    hi: f32,
    closed: bool,
    rule: &SplitRule,
) -> Option<f32> {
    if !(lo.is_finite() && hi.is_finite()) {
        return None;
    }
    if integer {
        let (a, b) = integer_range(lo, hi, closed);
        if b.saturating_sub(a) < 1 {
            return None;
        }
        let m = a.saturating_add(b).div_euclid(2);
        let t = m.saturating_add(1) as f32;
        // Each side must keep an integer: a < t ≤ b (exact for |t| < 2^24).
        (t > lo && t <= hi).then_some(t)
    } else {
        let width = f64::from(hi) - f64::from(lo);
        if width.is_nan() || width <= f64::from(rule.min_width) {
            return None;
        }
        let exact = ((f64::from(lo) + f64::from(hi)) * 0.5) as f32;
        let mid = match rule.midpoint {
            Midpoint::Exact => exact,
            Midpoint::Round3 => {
                let r = (crate::math::round(((f64::from(lo) + f64::from(hi)) * 0.5) * 1000.0)
                    / 1000.0) as f32;
                if r > lo && r < hi { r } else { exact }
            }
        };
        (mid > lo && mid < hi).then_some(mid)
    }
}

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

    /// A SPA-CAT over pre-filled arenas (restoring saved learning state): the first
    /// `used_nodes` slots of `nodes` and the first `used_classifiers` of `classifiers` are the
    /// saved tree. The leaf count is recomputed and everything is validated: the root is a leaf
    /// or split with no parent; every other node has a parent of smaller index whose children
    /// range holds it, and every child of a split names that split as its parent (so the tree is
    /// acyclic and every node is reached exactly once); axis splits cut 1..=[`MAX_AXIS_VARS`]
    /// distinct variables at exactly the values [`SpaCat::bisect`] computes for the node's box
    /// under `rule` (finite, strictly inside it); classifier splits name a stored, well-formed classifier with as many classes as
    /// children. Leaf records ([`LeafData`]) are checked by
    /// [`crate::q::Abstraction::from_parts`].
    ///
    /// # Errors
    /// [`RestoreError::TooSmall`] when a count exceeds its arena (or `used_nodes` is 0),
    /// [`RestoreError::Node`], [`RestoreError::Classifier`]; a tree with RFF splits is
    /// [`RestoreError::Node`] here (see [`SpaCat::from_parts_with_rff`]).
    pub fn from_parts(
        space: &StateSpace,
        nodes: &'a mut [Node],
        classifiers: &'a mut [LinearClassifier],
        used_nodes: usize,
        used_classifiers: usize,
        rule: SplitRule,
    ) -> Result<Self, RestoreError> {
        Self::from_parts_with_rff(
            space,
            nodes,
            classifiers,
            &mut [],
            used_nodes,
            used_classifiers,
            0,
            rule,
        )
    }

    /// [`SpaCat::from_parts`] for a tree that may hold RFF splits: the first `used_rff` slots
    /// of `rff` are its saved RFF classifiers (the arena of [`SpaCat::set_rff_storage`]). Each
    /// must be well-formed (1..=[`crate::svm::MAX_RFF`] random features, 2..=[`MAX_CLASSES`]
    /// classes, features on existing variables, every number finite), and every RFF node must
    /// name a stored one with as many classes as children.
    ///
    /// # Errors
    /// Those of [`SpaCat::from_parts`], and [`RestoreError::RffClassifier`].
    #[allow(clippy::too_many_arguments)]
    pub fn from_parts_with_rff(
        space: &StateSpace,
        nodes: &'a mut [Node],
        classifiers: &'a mut [LinearClassifier],
        rff: &'a mut [RffClassifier],
        used_nodes: usize,
        used_classifiers: usize,
        used_rff: usize,
        rule: SplitRule,
    ) -> Result<Self, RestoreError> {
        let cap = nodes.len().min(MAX_NODES);
        if used_nodes == 0 || used_nodes > cap {
            return Err(RestoreError::TooSmall(Arena::Nodes));
        }
        let ccap = classifiers.len().min(usize::from(u16::MAX));
        if used_classifiers > ccap {
            return Err(RestoreError::TooSmall(Arena::Classifiers));
        }
        let rcap = rff.len().min(usize::from(u16::MAX));
        if used_rff > rcap {
            return Err(RestoreError::TooSmall(Arena::Classifiers));
        }
        let nodes = nodes.get_mut(..cap).unwrap_or_default();
        let classifiers = classifiers.get_mut(..ccap).unwrap_or_default();
        let rff = rff.get_mut(..rcap).unwrap_or_default();
        let mut kinds = [VarKind::Continuous; MAX_STATE_VARS];
        let mut lo = [0.0f32; MAX_STATE_VARS];
        let mut hi = [0.0f32; MAX_STATE_VARS];
        for (i, v) in space.vars().iter().enumerate().take(MAX_STATE_VARS) {
            kinds[i] = v.kind;
            lo[i] = v.low as f32;
            hi[i] = v.high as f32;
            if !(lo[i].is_finite() && hi[i].is_finite() && lo[i] <= hi[i]) {
                return Err(RestoreError::Node(0));
            }
        }
        let tree = SpaCat {
            nodes,
            classifiers,
            rff,
            n_rff: used_rff as u16,
            len: used_nodes as u16,
            n_classifiers: used_classifiers as u16,
            n_leaves: 0,
            n_vars: space.len().min(MAX_STATE_VARS) as u8,
            kinds,
            lo,
            hi,
            rule,
        };
        let n_leaves = tree.validate()?;
        Ok(SpaCat { n_leaves, ..tree })
    }

    /// Checks the used part (see [`SpaCat::from_parts`]); returns the number of leaves.
    fn validate(&self) -> Result<u16, RestoreError> {
        for (c, clf) in self.classifiers().iter().enumerate() {
            if !self.classifier_ok(clf) {
                return Err(RestoreError::Classifier(c as u16));
            }
        }
        for (c, clf) in self.rff_classifiers().iter().enumerate() {
            if !self.rff_ok(clf) {
                return Err(RestoreError::RffClassifier(c as u16));
            }
        }
        let nodes = self.nodes();
        let mut leaves = 0u16;
        for (i, node) in nodes.iter().enumerate() {
            let id = i as u16;
            let bad = RestoreError::Node(id);
            // The links first (see `check_structure`): node `i`'s parent holds it, its children
            // name it.
            if !structure_ok(nodes, i) {
                return Err(bad);
            }
            match node {
                Node::Empty => return Err(bad),
                Node::Leaf { .. } => leaves = leaves.checked_add(1).ok_or(bad)?,
                Node::Axis {
                    n_vars, vars, mids, ..
                } => {
                    let m = usize::from(*n_vars);
                    let b = self.state_box(NodeId(id)).ok_or(bad)?;
                    for k in 0..m {
                        let v = usize::from(*vars.get(k).ok_or(bad)?);
                        let mid = *mids.get(k).ok_or(bad)?;
                        // Exactly the value `bisect` cuts this box at under the same rule
                        // (finite and strictly inside the box by construction).
                        if v >= self.n_vars()
                            || vars.get(..k).is_some_and(|prev| prev.contains(&(v as u8)))
                            || b.split_value(v, &self.rule).map(f32::to_bits) != Some(mid.to_bits())
                        {
                            return Err(bad);
                        }
                    }
                }
                Node::Classifier {
                    n_children,
                    classifier,
                    ..
                } => {
                    // As many children as the stored classifier has classes.
                    let classes = self
                        .classifiers()
                        .get(usize::from(*classifier))
                        .map(|c| c.n_classes);
                    if classes != Some(*n_children) {
                        return Err(bad);
                    }
                }
                Node::Rff {
                    n_children,
                    classifier,
                    ..
                } => {
                    let classes = self
                        .rff_classifiers()
                        .get(usize::from(*classifier))
                        .map(|c| c.n_classes);
                    if classes != Some(*n_children) {
                        return Err(bad);
                    }
                }
            }
        }
        if leaves == 0 {
            return Err(RestoreError::Node(0));
        }
        Ok(leaves)
    }

    /// A stored classifier is usable: 2..=[`MAX_CLASSES`] classes, features on existing
    /// variables, every number finite.
    fn classifier_ok(&self, clf: &LinearClassifier) -> bool {
        let finite = clf
            .offset
            .iter()
            .chain(clf.scale.iter())
            .chain(clf.bias.iter())
            .chain(clf.weights.iter().flat_map(|w| w.iter()))
            .all(|x| x.is_finite());
        self.shape_ok(clf.n_features, clf.n_classes, &clf.vars) && finite
    }

    /// A stored RFF classifier is usable (see [`SpaCat::from_parts_with_rff`]).
    fn rff_ok(&self, clf: &RffClassifier) -> bool {
        let d = usize::from(clf.n_components);
        let finite = clf
            .offset
            .iter()
            .chain(clf.scale.iter())
            .chain(clf.phase.iter())
            .chain(clf.bias.iter())
            .chain(clf.projection.iter().flat_map(|w| w.iter()))
            .chain(clf.weights.iter().flat_map(|w| w.iter()))
            .all(|x| x.is_finite());
        self.shape_ok(clf.n_features, clf.n_classes, &clf.vars)
            && (1..=crate::svm::MAX_RFF).contains(&d)
            && finite
    }

    /// `nf` features on existing variables (the first `nf` of `vars`) and 2..=[`MAX_CLASSES`]
    /// classes.
    fn shape_ok(&self, nf: u8, nc: u8, vars: &[u8]) -> bool {
        let nf = usize::from(nf);
        nf <= self.n_vars()
            && (2..=MAX_CLASSES).contains(&usize::from(nc))
            && vars
                .iter()
                .take(nf)
                .all(|&v| usize::from(v) < self.n_vars())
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

    /// Validates an axis split of `leaf` on `vars` without changing anything: returns the split
    /// values (in the order of `vars`) and the number of children.
    ///
    /// # Errors
    /// As [`SpaCat::bisect`].
    pub fn plan_bisect(
        &self,
        leaf: NodeId,
        vars: &[usize],
    ) -> Result<([f32; MAX_AXIS_VARS], u16), RefineError> {
        if !self.is_leaf(leaf) {
            return Err(RefineError::NotALeaf);
        }
        if vars.is_empty() || vars.len() > MAX_AXIS_VARS {
            return Err(RefineError::BadVariableCount);
        }
        let b = self.state_box(leaf).ok_or(RefineError::NotALeaf)?;
        let mut mids = [0.0f32; MAX_AXIS_VARS];
        for (i, &v) in vars.iter().enumerate() {
            if v >= self.n_vars() || vars.get(..i).is_some_and(|prev| prev.contains(&v)) {
                return Err(RefineError::BadVariable(v));
            }
            mids[i] = b
                .split_value(v, &self.rule)
                .ok_or(RefineError::NotRefinable)?;
        }
        let n = 1u16 << vars.len();
        if self.free() < usize::from(n) {
            return Err(RefineError::Full(Arena::Nodes));
        }
        Ok((mids, n))
    }

    /// Uniform refinement (paper "Learning Abstraction Trees"): bisects leaf `leaf` on the
    /// variables `vars` (each at its midpoint), making `2^vars.len()` new leaves stored
    /// contiguously; child `c` lies in the upper half of `vars[i]` iff bit `i` of `c` is set. The
    /// children start with [`LeafData::EMPTY`].
    ///
    /// # Errors
    /// [`RefineError::NotALeaf`], [`RefineError::BadVariableCount`] (none or more than
    /// [`MAX_AXIS_VARS`]), [`RefineError::BadVariable`] (out of range or repeated),
    /// [`RefineError::NotRefinable`] (some variable cannot be cut),
    /// [`RefineError::Full`]`(Nodes)`. On error nothing changes.
    pub fn bisect(&mut self, leaf: NodeId, vars: &[usize]) -> Result<Children, RefineError> {
        let (mids, n) = self.plan_bisect(leaf, vars)?;
        let mut vs = [0u8; MAX_AXIS_VARS];
        for (i, &v) in vars.iter().enumerate().take(MAX_AXIS_VARS) {
            vs[i] = v as u8;
        }
        let node = Node::Axis {
            parent: self.parent_of(leaf),
            first_child: NodeId(self.len),
            n_vars: vars.len() as u8,
            vars: vs,
            mids,
        };
        self.attach(leaf, node, n)
    }

    /// Flexible refinement (paper "Learning flexible refinements"): splits leaf `leaf` by the
    /// classifier `clf` into `clf.n_classes` new leaves (child `c` = class `c`), which share the
    /// parent's box. The classifier is copied into the classifier arena.
    ///
    /// # Errors
    /// [`RefineError::NotALeaf`], [`RefineError::BadClassifier`] (fewer than 2 or more than
    /// [`MAX_CLASSES`] classes), [`RefineError::Full`]`(Nodes)` or `(Classifiers)`. On error
    /// nothing changes.
    pub fn split_classifier(
        &mut self,
        leaf: NodeId,
        clf: &LinearClassifier,
    ) -> Result<Children, RefineError> {
        let n = self.plan_classifier(leaf, clf)?;
        let ci = self.n_classifiers;
        let slot = self
            .classifiers
            .get_mut(usize::from(ci))
            .ok_or(RefineError::Full(Arena::Classifiers))?;
        slot.clone_from(clf);
        let node = Node::Classifier {
            parent: self.parent_of(leaf),
            first_child: NodeId(self.len),
            n_children: n as u8,
            classifier: ci,
        };
        let ch = self.attach(leaf, node, n)?;
        self.n_classifiers = ci.saturating_add(1);
        Ok(ch)
    }

    /// An RFF classifier split of `leaf` (the RBF-kernel option of flexible refinement): one
    /// child per class, child `clf.predict(s)`; the children share the parent's box.
    ///
    /// # Errors
    /// [`RefineError::NotALeaf`], [`RefineError::BadClassifier`] (fewer than 2 or more than
    /// [`MAX_CLASSES`] classes), [`RefineError::Full`] (RFF arena or nodes). On error nothing
    /// changes.
    pub fn split_rff(
        &mut self,
        leaf: NodeId,
        clf: &RffClassifier,
    ) -> Result<Children, RefineError> {
        let n = self.plan_rff(leaf, clf)?;
        let ci = self.n_rff;
        let slot = self
            .rff
            .get_mut(usize::from(ci))
            .ok_or(RefineError::Full(Arena::Classifiers))?;
        slot.clone_from(clf);
        let node = Node::Rff {
            parent: self.parent_of(leaf),
            first_child: NodeId(self.len),
            n_children: n as u8,
            classifier: ci,
        };
        let ch = self.attach(leaf, node, n)?;
        self.n_rff = ci.saturating_add(1);
        Ok(ch)
    }

    /// Validates an RFF split without changing anything; returns the number of children.
    ///
    /// # Errors
    /// As [`SpaCat::split_rff`].
    pub fn plan_rff(&self, leaf: NodeId, clf: &RffClassifier) -> Result<u16, RefineError> {
        self.plan_class_split(
            leaf,
            clf.n_classes,
            usize::from(self.n_rff) >= self.rff.len(),
        )
    }

    /// Validates a classifier split without changing anything; returns the number of children.
    ///
    /// # Errors
    /// As [`SpaCat::split_classifier`].
    pub fn plan_classifier(
        &self,
        leaf: NodeId,
        clf: &LinearClassifier,
    ) -> Result<u16, RefineError> {
        self.plan_class_split(
            leaf,
            clf.n_classes,
            usize::from(self.n_classifiers) >= self.classifiers.len(),
        )
    }

    /// The checks shared by linear and RFF classifier splits of `leaf` into `n_classes`
    /// children, in order: a leaf, 2..=[`MAX_CLASSES`] classes, a free slot in the split's
    /// classifier arena (`arena_full` says there is none), free nodes. Returns the child count.
    fn plan_class_split(
        &self,
        leaf: NodeId,
        n_classes: u8,
        arena_full: bool,
    ) -> Result<u16, RefineError> {
        if !self.is_leaf(leaf) {
            return Err(RefineError::NotALeaf);
        }
        let n = usize::from(n_classes);
        if !(2..=MAX_CLASSES).contains(&n) {
            return Err(RefineError::BadClassifier);
        }
        if arena_full {
            return Err(RefineError::Full(Arena::Classifiers));
        }
        if self.free() < n {
            return Err(RefineError::Full(Arena::Nodes));
        }
        Ok(n as u16)
    }

    /// The parent of `leaf`, or [`NodeId::NONE`] for the root (what a node replacing it keeps).
    fn parent_of(&self, leaf: NodeId) -> NodeId {
        self.node(leaf)
            .and_then(Node::parent)
            .unwrap_or(NodeId::NONE)
    }

    /// Turns `leaf` into the internal node `node` and appends `n` leaf children.
    fn attach(&mut self, leaf: NodeId, node: Node, n: u16) -> Result<Children, RefineError> {
        let first = self.len;
        let end = usize::from(first) + usize::from(n);
        if end > self.nodes.len() {
            return Err(RefineError::Full(Arena::Nodes));
        }
        let slot = self
            .nodes
            .get_mut(leaf.index())
            .ok_or(RefineError::NotALeaf)?;
        *slot = node;
        for child in self.nodes.iter_mut().take(end).skip(usize::from(first)) {
            *child = Node::Leaf {
                parent: leaf,
                data: LeafData::EMPTY,
            };
        }
        self.len = end as u16;
        self.n_leaves = self.n_leaves.saturating_add(n).saturating_sub(1);
        Ok(Children {
            first: NodeId(first),
            len: n,
        })
    }

    /// Undoes the last split, which must have produced `children` from `leaf` with record
    /// `data`: used to roll back a refinement whose APT copy failed.
    pub(crate) fn undo_split(&mut self, leaf: NodeId, data: LeafData, children: Children) {
        if u32::from(children.first.0) + u32::from(children.len) != u32::from(self.len) {
            return;
        }
        let parent = self
            .node(leaf)
            .and_then(Node::parent)
            .unwrap_or(NodeId::NONE);
        match self.node(leaf) {
            Some(Node::Classifier { .. }) => {
                self.n_classifiers = self.n_classifiers.saturating_sub(1);
            }
            Some(Node::Rff { .. }) => self.n_rff = self.n_rff.saturating_sub(1),
            _ => {}
        }
        for c in children.iter() {
            if let Some(slot) = self.nodes.get_mut(c.index()) {
                *slot = Node::EMPTY;
            }
        }
        if let Some(slot) = self.nodes.get_mut(leaf.index()) {
            *slot = Node::Leaf { parent, data };
        }
        self.len = children.first.0;
        self.n_leaves = self.n_leaves.saturating_add(1).saturating_sub(children.len);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::Var;
    use std::vec;

    fn space() -> StateSpace {
        StateSpace::new(&[
            Var::continuous(0.0, 1.0),
            Var::integer(0.0, 3.0),
            Var::flag(),
        ])
        .unwrap()
    }

    /// A 50-node "tree" whose splits share children: nodes `2k+1` and `2k+2` both split into
    /// `2k+3, 2k+4` (24 levels, 2^24 root-to-leaf paths), each child naming the first of its
    /// two parents. A walk that trusts the child ranges takes exponential time.
    fn dag_nodes() -> vec::Vec<Node> {
        let axis = |parent: u16, first: u16| Node::Axis {
            parent: NodeId(parent),
            first_child: NodeId(first),
            n_vars: 1,
            vars: [0; MAX_AXIS_VARS],
            mids: [0.5; MAX_AXIS_VARS],
        };
        let mut nodes = vec![axis(u16::MAX, 1)];
        for k in 0..24u16 {
            // Both children of level k (ids 2k+1, 2k+2) have parent 2k-1 (or the root).
            let parent = if k == 0 { 0 } else { 2 * k - 1 };
            if k < 23 {
                nodes.push(axis(parent, 2 * k + 3));
                nodes.push(axis(parent, 2 * k + 3));
            } else {
                for _ in 0..2 {
                    nodes.push(Node::Leaf {
                        parent: NodeId(parent),
                        data: LeafData::EMPTY,
                    });
                }
            }
        }
        nodes.push(Node::Leaf {
            parent: NodeId(0),
            data: LeafData::EMPTY,
        });
        nodes
    }

    #[test]
    fn a_dag_is_refused_before_any_walk() {
        let mut nodes = dag_nodes();
        assert_eq!(nodes.len(), 50);
        // Node 2 (the second parent of nodes 3 and 4) is the first whose links are wrong: its
        // children name node 1, and node 2's own parent 0 holds it.
        assert_eq!(check_structure(&nodes), Err(RestoreError::Node(2)));
        let s = StateSpace::new(&[Var::continuous(0.0, 1.0)]).unwrap();
        let used = nodes.len();
        // The restore path refuses it too (here already at node 1, whose split value is not
        // the one `bisect` computes; a walk up the parents, linear).
        assert!(matches!(
            SpaCat::from_parts(&s, &mut nodes, &mut [], used, 0, SplitRule::DEFAULT).err(),
            Some(RestoreError::Node(_))
        ));
    }

    #[test]
    fn structure_check_accepts_real_trees_and_names_each_defect() {
        let s = space();
        let mut nodes = vec![Node::EMPTY; 32];
        let mut t = SpaCat::new(&s, &mut nodes, &mut []).unwrap();
        let ch = t.bisect(NodeId::ROOT, &[0, 1]).unwrap();
        t.bisect(ch.first, &[0]).unwrap();
        t.bisect(NodeId(ch.first.0 + 2), &[1, 2]).unwrap();
        let saved: vec::Vec<Node> = t.nodes().to_vec();
        assert_eq!(check_structure(&saved), Ok(t.num_leaves() as u16));
        assert_eq!(
            check_structure(&[]),
            Err(RestoreError::TooSmall(Arena::Nodes))
        );

        let with = |i: usize, f: &dyn Fn(&mut Node)| {
            let mut v = saved.clone();
            f(&mut v[i]);
            check_structure(&v)
        };
        let set_parent = |p: u16| {
            move |n: &mut Node| {
                if let Node::Leaf { parent, .. } | Node::Axis { parent, .. } = n {
                    *parent = NodeId(p);
                }
            }
        };
        // A root with a parent; a child pointing at itself (a cycle) or at a later node: found
        // at its parent (the root), whose child no longer names it, the first bad link.
        assert_eq!(with(0, &set_parent(3)), Err(RestoreError::Node(0)));
        assert_eq!(with(3, &set_parent(3)), Err(RestoreError::Node(0)));
        assert_eq!(with(3, &set_parent(7)), Err(RestoreError::Node(0)));
        // A child of node 1 (nodes 5, 6) naming the root, which does not hold it.
        assert_eq!(with(5, &set_parent(0)), Err(RestoreError::Node(1)));
        // Two splits owning the same children: node 1's range moved onto the root's.
        let first = |c: u16| {
            move |n: &mut Node| {
                if let Node::Axis { first_child, .. } = n {
                    *first_child = NodeId(c);
                }
            }
        };
        assert_eq!(with(1, &first(1)), Err(RestoreError::Node(1)));
        assert_eq!(with(1, &first(2)), Err(RestoreError::Node(1)));
        // A range past the end; an empty slot; an axis split with 0 or 5 variables.
        assert_eq!(with(1, &first(u16::MAX - 1)), Err(RestoreError::Node(1)));
        assert_eq!(with(2, &|n| *n = Node::Empty), Err(RestoreError::Node(0)));
        for bad in [0u8, 5] {
            let nv = move |n: &mut Node| {
                if let Node::Axis { n_vars, .. } = n {
                    *n_vars = bad;
                }
            };
            assert!(with(0, &nv).is_err());
        }
        // Unreachable nodes: a second root.
        assert_eq!(with(3, &set_parent(u16::MAX)), Err(RestoreError::Node(0)));
    }

    #[test]
    fn sizes() {
        assert_eq!(core::mem::size_of::<Node>(), 28);
        assert_eq!(core::mem::size_of::<LinearClassifier>(), 1864);
        assert_eq!(core::mem::size_of::<RffClassifier>(), 5512);
    }

    #[test]
    fn zero_capacity_is_an_error() {
        let s = space();
        let mut nodes: [Node; 0] = [];
        assert_eq!(
            SpaCat::new(&s, &mut nodes, &mut []).err(),
            Some(NewError::TooSmall(Arena::Nodes))
        );
    }

    #[test]
    fn bisect_and_lookup_with_boundaries() {
        let s = space();
        let mut nodes = vec![Node::EMPTY; 16];
        let mut t = SpaCat::new(&s, &mut nodes, &mut []).unwrap();
        let ch = t.bisect(NodeId::ROOT, &[0, 1]).unwrap();
        assert_eq!(ch.len, 4);
        assert_eq!(t.num_leaves(), 4);
        // x at the midpoint goes up; city 2 = split value m+1 with m = 1.
        assert_eq!(t.lookup(&[0.5, 2.0, 0.0]), NodeId(ch.first.0 + 3));
        assert_eq!(t.lookup(&[0.4999, 1.0, 0.0]), ch.first);
        // Upper bound of the space is inclusive; outside values are clamped.
        assert_eq!(t.lookup(&[1.0, 3.0, 1.0]), NodeId(ch.first.0 + 3));
        assert_eq!(t.lookup(&[7.0, -3.0, 1.0]), NodeId(ch.first.0 + 1));
        assert_eq!(t.lookup(&[f32::NAN, f32::NAN, 1.0]), ch.first);
        let b = t.state_box(NodeId(ch.first.0 + 1)).unwrap();
        assert_eq!((b.lo[0], b.hi[0]), (0.5, 1.0));
        assert_eq!((b.lo[1], b.hi[1]), (0.0, 2.0));
        assert_eq!(b.closed & 0b11, 0b01);
        // City box {0,1}: refinable once more; then {0} is not.
        let lower = NodeId(ch.first.0);
        assert!(t.is_refinable_var(lower, 1));
        let ch2 = t.bisect(lower, &[1]).unwrap();
        assert!(!t.is_refinable_var(ch2.first, 1));
        assert_eq!(t.bisect(ch2.first, &[1]), Err(RefineError::NotRefinable));
        assert_eq!(t.bisect(lower, &[0]), Err(RefineError::NotALeaf));
        assert_eq!(
            t.bisect(ch2.first, &[0, 0]),
            Err(RefineError::BadVariable(0))
        );
        assert_eq!(t.bisect(ch2.first, &[5]), Err(RefineError::BadVariable(5)));
    }

    #[test]
    fn odd_integer_box_and_degenerate_top() {
        // {2, 3} closed at 3: split at 3 gives [2,3) = {2} and [3,3] = {3}.
        let s = StateSpace::new(&[Var::integer(2.0, 3.0)]).unwrap();
        let mut nodes = vec![Node::EMPTY; 8];
        let mut t = SpaCat::new(&s, &mut nodes, &mut []).unwrap();
        let ch = t.bisect(NodeId::ROOT, &[0]).unwrap();
        assert_eq!(t.lookup(&[2.0]), ch.first);
        assert_eq!(t.lookup(&[3.0]), NodeId(ch.first.0 + 1));
        let lo = t.state_box(ch.first).unwrap();
        assert_eq!((lo.lo[0], lo.hi[0], lo.closed), (2.0, 3.0, 0));
        assert!(!t.is_refinable_var(ch.first, 0));
        assert!(!t.is_refinable_var(NodeId(ch.first.0 + 1), 0));
        // {0,1,2}: lower child {0,1}.
        assert_eq!(
            split_value(true, 0.0, 2.0, true, &SplitRule::DEFAULT),
            Some(2.0)
        );
        assert_eq!(
            split_value(true, 0.0, 2.0, false, &SplitRule::DEFAULT),
            Some(1.0)
        );
        assert_eq!(
            split_value(true, 0.0, 1.0, false, &SplitRule::DEFAULT),
            None
        );
    }

    #[test]
    fn midpoint_rules() {
        let exact = SplitRule::DEFAULT;
        let r3 = SplitRule::new(0.001, Midpoint::Round3);
        assert_eq!(
            split_value(false, 0.0, 0.3337, false, &exact),
            Some(0.16685)
        );
        assert_eq!(split_value(false, 0.0, 0.3337, false, &r3), Some(0.167));
        // Too narrow.
        assert_eq!(split_value(false, 0.0, 0.001, false, &exact), None);
        assert_eq!(
            split_value(false, 0.0, 0.0011, false, &exact),
            Some(0.00055)
        );
        assert_eq!(split_value(false, 0.0, 0.0011, false, &r3), Some(0.001));
        // Round3 would give 0.0 (= lo): the exact midpoint is used.
        let fine = SplitRule::new(0.0001, Midpoint::Round3);
        assert_eq!(split_value(false, 0.0, 0.0009, false, &fine), Some(0.00045));
    }

    #[test]
    fn full_arena_leaves_tree_unchanged() {
        let s = space();
        let mut nodes = vec![Node::EMPTY; 5];
        let mut t = SpaCat::new(&s, &mut nodes, &mut []).unwrap();
        t.bisect(NodeId::ROOT, &[0, 1]).unwrap();
        assert_eq!(t.free(), 0);
        let before: std::vec::Vec<Node> = t.nodes().to_vec();
        assert_eq!(
            t.bisect(NodeId(1), &[0]),
            Err(RefineError::Full(Arena::Nodes))
        );
        let mut clf = LinearClassifier::EMPTY;
        clf.n_classes = 2;
        assert_eq!(
            t.split_classifier(NodeId(1), &clf),
            Err(RefineError::Full(Arena::Classifiers))
        );
        assert_eq!(t.nodes(), &before[..]);
    }

    #[test]
    fn classifier_split() {
        let s = space();
        let mut nodes = vec![Node::EMPTY; 8];
        let mut clfs = vec![LinearClassifier::EMPTY; 1];
        let mut t = SpaCat::new(&s, &mut nodes, &mut clfs).unwrap();
        let mut clf = LinearClassifier::EMPTY;
        clf.n_features = 1;
        clf.n_classes = 2;
        clf.vars[0] = 0;
        clf.scale[0] = 1.0;
        clf.weights[1][0] = 1.0;
        clf.bias[1] = -0.25; // class 1 iff x > 0.25
        let mut bad = clf.clone();
        bad.n_classes = 1;
        assert_eq!(
            t.split_classifier(NodeId::ROOT, &bad),
            Err(RefineError::BadClassifier)
        );
        let ch = t.split_classifier(NodeId::ROOT, &clf).unwrap();
        assert_eq!(t.lookup(&[0.1, 0.0, 0.0]), ch.first);
        assert_eq!(t.lookup(&[0.9, 0.0, 0.0]), NodeId(ch.first.0 + 1));
        assert_eq!(t.lookup(&[9.0, 0.0, 0.0]), NodeId(ch.first.0 + 1));
        assert_eq!(t.state_box(ch.first), Some(t.root_box()));
        assert_eq!(t.depth(ch.first), Some(1));
        assert_eq!(
            t.split_classifier(ch.first, &clf),
            Err(RefineError::Full(Arena::Classifiers))
        );
    }

    #[test]
    fn rff_split_routes_every_state_to_one_child() {
        use crate::rng::Pcg32;
        use crate::svm::{Gamma, RffConfig, SvmConfig, SvmScratch, train_rff};
        let s = space();
        let mut nodes = vec![Node::EMPTY; 16];
        let mut clfs: [LinearClassifier; 0] = [];
        let mut t = SpaCat::new(&s, &mut nodes, &mut clfs).unwrap();
        // Without an RFF arena the split is refused and nothing changes.
        let mut rng = Pcg32::new(1, 1);
        // Train on a ring: class 1 iff |x − 0.5| < 0.2 (not linearly separable in x).
        let rows: std::vec::Vec<[f32; 3]> = (0..200)
            .map(|i| [i as f32 / 199.0, (i % 4) as f32, (i % 2) as f32])
            .collect();
        let labels: std::vec::Vec<u32> = rows
            .iter()
            .map(|r| u32::from((r[0] - 0.5).abs() < 0.2))
            .collect();
        let mut scratch = vec![SvmScratch::EMPTY; 200];
        let mut features = vec![0.0f32; 200 * crate::svm::MAX_RFF];
        let mut clf = RffClassifier::EMPTY;
        let cfg = RffConfig {
            components: 32,
            gamma: Gamma::Value(20.0),
        };
        train_rff(
            &rows,
            3,
            &labels,
            &SvmConfig::new(),
            &cfg,
            &mut scratch,
            &mut features,
            &mut rng,
            &mut clf,
        )
        .unwrap();
        assert_eq!(
            t.split_rff(NodeId::ROOT, &clf),
            Err(RefineError::Full(Arena::Classifiers))
        );
        assert_eq!(t.len(), 1);
        let mut arena = vec![RffClassifier::EMPTY; 2];
        t.set_rff_storage(&mut arena);
        let ch = t.split_rff(NodeId::ROOT, &clf).unwrap();
        assert_eq!(ch.len, 2);
        assert_eq!(t.num_leaves(), 2);
        assert_eq!(t.rff_classifiers().len(), 1);
        // Every state reaches exactly one child, the one the classifier predicts, and both
        // children receive states.
        let mut hits = [0usize; 2];
        for i in 0..=1000 {
            let x = [i as f32 / 1000.0, 1.0, 0.0];
            let leaf = t.lookup(&x);
            assert!(ch.contains(leaf));
            assert_eq!(leaf.0 - ch.first.0, clf.predict(&x) as u16);
            hits[usize::from(leaf.0 - ch.first.0)] += 1;
        }
        assert!(hits[0] > 0 && hits[1] > 0, "{hits:?}");
        // A state outside the space still reaches a leaf.
        assert!(ch.contains(t.lookup(&[f32::NAN, 9.0, -1.0])));
    }
}
