//! The action parameter trees (APTs) of the SPA-CAT's leaves: lookup and bisection.
//!
//! Every abstract state owns one APT per action label (paper, "State and Action
//! Abstractions"); an APT node is a box over the label's 0–2 parameters and the leaves of an APT
//! are the label's abstract actions in that state. Bisection cuts every refinable parameter at
//! once (docs/algorithm.md §1), giving `2^k` children stored contiguously; child `c` lies in the upper
//! half of the `t`-th cut parameter iff bit `t` of `c` is set. A label with no parameter, or a
//! box that cannot be cut, is a single abstract action.
//!
//! All APTs of all states share one caller-lent arena (`&mut [AptNode]`, empty slots are
//! [`AptNode::EMPTY`]); an [`ActionId`] is an index into it. The Q-table is indexed by the same
//! id (see [`crate::abstraction`]). Parameter boxes follow the state boxes' rules ([`crate::tree`]): real
//! boxes are `[lo, hi)`, closed at the parameter's upper bound; integer boxes hold the integers
//! in them and are cut as `{a..=b}` → `{a..=m}`, `{m+1..=b}`, `m = ⌊(a+b)/2⌋`. Lookup clamps
//! each parameter to its bounds first (NaN to the lower bound).
//!
//! RAM cost (checked by a unit test): one [`AptNode`] is **28 bytes** (plus 4 for its Q value).
//! The arena holds internal APT nodes and the APTs of states that were split (they stay in
//! place, owned by the now internal SPA-CAT node) as well as the abstract actions; see
//! [`crate::abstraction`] for sizing per domain.

use crate::rng::Pcg32;
use crate::space::{Action, ActionSpace, MAX_ACTIONS, MAX_PARAMS, ParamKind};
use crate::tree::{
    Arena, NewError, NodeId, RefineError, RestoreError, SplitRule, integer_range, split_value,
};

/// A handle to an APT node (an abstract action when it is a leaf of a current state's APT).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ActionId(pub u32);

impl ActionId {
    /// No APT node.
    pub const NONE: ActionId = ActionId(u32::MAX);
    /// The index as `usize`.
    #[inline]
    pub const fn index(self) -> usize {
        self.0 as usize
    }
}

/// Most APT nodes one arena uses (`u32::MAX` is [`ActionId::NONE`]).
pub const MAX_APT_NODES: usize = (u32::MAX - 1) as usize;

/// Bits 0–1 of [`AptNode`]'s flags: which parameters the node is cut on (0 = a leaf).
const SPLIT_MASK: u8 = 0b0011;
/// Bits 2–3: which parameters have a closed upper bound.
const CLOSED_SHIFT: u8 = 2;
/// Bit 7: the slot is used.
const USED: u8 = 0b1000_0000;

/// One slot of the APT arena: a parameter box and its place in its tree.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AptNode {
    lo: [f32; MAX_PARAMS],
    hi: [f32; MAX_PARAMS],
    parent: u32,
    first_child: u32,
    owner: NodeId,
    label: u8,
    flags: u8,
}

impl AptNode {
    /// An unused slot, for `vec![AptNode::EMPTY; n]` or a `static` array.
    pub const EMPTY: AptNode = AptNode {
        lo: [0.0; MAX_PARAMS],
        hi: [0.0; MAX_PARAMS],
        parent: u32::MAX,
        first_child: u32::MAX,
        owner: NodeId::NONE,
        label: 0,
        flags: 0,
    };

    /// Whether the slot is used.
    pub fn is_used(&self) -> bool {
        self.flags & USED != 0
    }
    /// Whether the node is a leaf of its APT.
    pub fn is_leaf(&self) -> bool {
        self.is_used() && self.flags & SPLIT_MASK == 0
    }
    /// The action label.
    pub fn label(&self) -> u8 {
        self.label
    }
    /// The SPA-CAT node that owns this APT.
    pub fn owner(&self) -> NodeId {
        self.owner
    }
    /// The parent APT node (`None` for a root).
    pub fn parent(&self) -> Option<ActionId> {
        (self.parent != u32::MAX).then_some(ActionId(self.parent))
    }
    /// The children of an internal node.
    pub fn children(&self) -> Option<ActionRange> {
        let k = (self.flags & SPLIT_MASK).count_ones();
        (k > 0 && self.is_used()).then_some(ActionRange {
            first: ActionId(self.first_child),
            len: 1 << k,
        })
    }
    fn n_children(&self) -> u32 {
        if self.is_used() {
            1 << (self.flags & SPLIT_MASK).count_ones()
        } else {
            0
        }
    }
}

/// The links of APT node `i` of `nodes` (see [`check_structure`]): a used slot; a root, or a
/// parent of smaller index whose children range holds it; a split node's children after it and
/// inside `nodes`, each naming it as its parent; a leaf without a first child. At most four
/// children are looked at.
fn structure_ok(nodes: &[AptNode], i: u32) -> bool {
    let Some(node) = nodes.get(i as usize) else {
        return false;
    };
    if !node.is_used() {
        return false;
    }
    let parent_ok = match node.parent() {
        None => true,
        Some(p) => {
            p.0 < i
                && nodes
                    .get(p.index())
                    .and_then(AptNode::children)
                    .is_some_and(|ch| ch.contains(ActionId(i)))
        }
    };
    if !parent_ok {
        return false;
    }
    match node.children() {
        Some(ch) => {
            let end = u64::from(ch.first.0) + u64::from(ch.len);
            ch.first.0 > i
                && end <= nodes.len() as u64
                && ch
                    .iter()
                    .all(|c| nodes.get(c.index()).map(|n| n.parent) == Some(i))
        }
        None => node.first_child == u32::MAX,
    }
}

/// Checks that `nodes` (an APT arena's used slots, as saved) form a forest of trees, before
/// anything walks them. Linear time and no storage.
///
/// Conditions: at most [`MAX_APT_NODES`] nodes, every slot used; a node is a root (no parent)
/// or names a parent of smaller index whose children range holds it; a split node's children
/// range lies after it, inside `nodes`, each child naming it as its parent; a leaf has no first
/// child. As for [`crate::tree::check_structure`], the children ranges are then disjoint and the
/// child relation is the parent relation, which decreases indices: every node is reached once,
/// from its own root, and every walk down a tree ends. Which SPA-CAT leaf owns which root is
/// checked by [`crate::abstraction::check_structure`]; the boxes by [`AptForest::from_parts`].
///
/// # Errors
/// [`RestoreError::TooSmall`]`(Actions)` for more than [`MAX_APT_NODES`] nodes,
/// [`RestoreError::Apt`] naming the first node whose links are wrong.
pub fn check_structure(nodes: &[AptNode]) -> Result<(), RestoreError> {
    if nodes.len() > MAX_APT_NODES {
        return Err(RestoreError::TooSmall(Arena::Actions));
    }
    for i in 0..nodes.len() {
        if !structure_ok(nodes, i as u32) {
            return Err(RestoreError::Apt(i as u32));
        }
    }
    Ok(())
}

/// How a concrete parameter is drawn from an abstract action's box (docs/algorithm.md §2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Sampling {
    /// Uniform: reals by [`Pcg32::uniform`] in `[lo, hi)`, integers uniform over the box's
    /// integers (Office, Transport). The reference draws integers as reals in `[lo, hi)` and lets
    /// the environment truncate, so it never draws the top integer; pearl does.
    Uniform,
    /// The midpoint: reals `(lo + hi)/2`, integers the lower middle integer (Pinball, Soccer).
    Midpoint,
}

/// A contiguous run of sibling APT nodes: the children of one bisection.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ActionRange {
    /// The first child.
    pub first: ActionId,
    /// How many children.
    pub len: u32,
}

impl ActionRange {
    /// The ids, in order.
    pub fn iter(&self) -> impl Iterator<Item = ActionId> + use<> {
        let first = self.first.0;
        (0..self.len).map(move |i| ActionId(first.saturating_add(i)))
    }
    /// Whether `a` is in the range.
    pub fn contains(&self, a: ActionId) -> bool {
        a.0 >= self.first.0 && u64::from(a.0) < u64::from(self.first.0) + u64::from(self.len)
    }
}

/// The box of an APT node: per parameter `[lo, hi)`, or `[lo, hi]` where `closed[j]` (the
/// parameter's own upper bound). Integer parameters hold the integers in the box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamBox {
    /// The label.
    pub label: u8,
    /// Number of parameters of the label.
    pub n: u8,
    /// Per parameter: its kind.
    pub kinds: [ParamKind; MAX_PARAMS],
    /// Per parameter: inclusive lower bound.
    pub lo: [f32; MAX_PARAMS],
    /// Per parameter: upper bound (exclusive unless closed).
    pub hi: [f32; MAX_PARAMS],
    /// Per parameter: the upper bound is inclusive.
    pub closed: [bool; MAX_PARAMS],
}

impl ParamBox {
    /// Whether the first `n` entries of `params` lie in the box.
    pub fn contains(&self, params: &[f64]) -> bool {
        (0..usize::from(self.n).min(MAX_PARAMS)).all(|j| {
            let p = params.get(j).copied().unwrap_or(f64::NAN);
            let lo = f64::from(self.lo[j]);
            let hi = f64::from(self.hi[j]);
            p >= lo && (p < hi || (self.closed[j] && p <= hi))
        })
    }
    /// The integers `(first, last)` of integer parameter `j`.
    pub fn integers(&self, j: usize) -> Option<(i64, i64)> {
        match self.kinds.get(j)? {
            ParamKind::Integer if j < usize::from(self.n) => {
                Some(integer_range(self.lo[j], self.hi[j], self.closed[j]))
            }
            _ => None,
        }
    }
}

/// The parameters of one label, as the forest stores them.
#[derive(Clone, Copy, Debug, PartialEq)]
struct LabelSpec {
    n: u8,
    kinds: [ParamKind; MAX_PARAMS],
    lo: [f32; MAX_PARAMS],
    hi: [f32; MAX_PARAMS],
    /// Bit `j` set: parameter `j` is never cut ([`AptForest::freeze_params`]).
    frozen: u8,
}

/// All APTs of all abstract states, in one caller-lent arena.
#[derive(Debug)]
pub struct AptForest<'a> {
    nodes: &'a mut [AptNode],
    len: u32,
    n_labels: u8,
    labels: [LabelSpec; MAX_ACTIONS],
    rule: SplitRule,
}

impl<'a> AptForest<'a> {
    /// An empty forest for `actions` over the arena `nodes` (at most [`MAX_APT_NODES`] used).
    ///
    /// # Errors
    /// [`NewError::NoActions`] when `actions` has no label, [`NewError::TooSmall`]`(Actions)`
    /// when `nodes` is empty.
    pub fn new(
        actions: &ActionSpace,
        nodes: &'a mut [AptNode],
        rule: SplitRule,
    ) -> Result<Self, NewError> {
        if actions.is_empty() {
            return Err(NewError::NoActions);
        }
        let cap = nodes.len().min(MAX_APT_NODES);
        let nodes = match nodes.get_mut(..cap) {
            Some(n) if !n.is_empty() => n,
            _ => return Err(NewError::TooSmall(Arena::Actions)),
        };
        let mut labels = [LabelSpec {
            n: 0,
            kinds: [ParamKind::Real; MAX_PARAMS],
            lo: [0.0; MAX_PARAMS],
            hi: [0.0; MAX_PARAMS],
            frozen: 0,
        }; MAX_ACTIONS];
        for (l, spec) in actions.actions().iter().enumerate().take(MAX_ACTIONS) {
            let ls = &mut labels[l];
            for (j, p) in spec.params.iter().enumerate().take(MAX_PARAMS) {
                ls.kinds[j] = p.kind;
                ls.lo[j] = p.low as f32;
                ls.hi[j] = p.high as f32;
                ls.n = (j + 1) as u8;
            }
        }
        let mut forest = AptForest {
            nodes,
            len: 0,
            n_labels: actions.len().min(MAX_ACTIONS) as u8,
            labels,
            rule,
        };
        forest.freeze_params(rule.frozen_params);
        Ok(forest)
    }

    /// A forest over a pre-filled arena (restoring saved learning state): the first `used`
    /// slots of `nodes` are the saved APTs. Everything is validated: every used slot is marked
    /// used, has known flag bits, a known label, split and closed bits only on the label's
    /// parameters; a root (no parent) is the label's whole box with every upper bound closed;
    /// any other node has a parent of smaller index, with the same owner and label, whose
    /// children range holds it, and its box is exactly the one [`AptForest::bisect`] gives that
    /// child; a split node's children lie after it inside the used part. Owners are checked
    /// against the SPA-CAT by [`crate::abstraction::Abstraction::from_parts`].
    ///
    /// # Errors
    /// [`RestoreError::NoActions`], [`RestoreError::TooSmall`]`(Actions)` when `used` exceeds
    /// the arena, [`RestoreError::Apt`] naming the first bad node.
    pub fn from_parts(
        actions: &ActionSpace,
        nodes: &'a mut [AptNode],
        used: usize,
        rule: SplitRule,
    ) -> Result<Self, RestoreError> {
        let mut forest = match AptForest::new(actions, nodes, rule) {
            Ok(f) => f,
            Err(NewError::NoActions) => return Err(RestoreError::NoActions),
            Err(NewError::TooSmall(a)) => return Err(RestoreError::TooSmall(a)),
        };
        if used > forest.capacity() {
            return Err(RestoreError::TooSmall(Arena::Actions));
        }
        forest.len = used as u32;
        for i in 0..used {
            forest.check_node(i as u32)?;
        }
        Ok(forest)
    }

    /// Validates used node `i` (see [`AptForest::from_parts`]).
    fn check_node(&self, i: u32) -> Result<(), RestoreError> {
        let bad = RestoreError::Apt(i);
        let node = *self.node(ActionId(i)).ok_or(bad)?;
        let spec = *self.labels.get(usize::from(node.label)).ok_or(bad)?;
        let k = usize::from(spec.n);
        let param_bits = (1u8 << k) - 1;
        if usize::from(node.label) >= self.n_labels()
            || !node.is_used()
            || node.flags & !(USED | SPLIT_MASK | (SPLIT_MASK << CLOSED_SHIFT)) != 0
            || node.flags & SPLIT_MASK & !param_bits != 0
            || (node.flags >> CLOSED_SHIFT) & SPLIT_MASK & !param_bits != 0
        {
            return Err(bad);
        }
        match node.parent() {
            None => {
                let whole = AptNode {
                    lo: spec.lo,
                    hi: spec.hi,
                    parent: u32::MAX,
                    first_child: node.first_child,
                    owner: node.owner,
                    label: node.label,
                    flags: USED | (param_bits << CLOSED_SHIFT) | (node.flags & SPLIT_MASK),
                };
                if !same_bits(&node, &whole) {
                    return Err(bad);
                }
            }
            Some(p) => {
                let pn = *self.node(p).ok_or(bad)?;
                let range = pn.children().ok_or(bad)?;
                if p.0 >= i || !range.contains(ActionId(i)) {
                    return Err(bad);
                }
                // The box `bisect` gives child `c` of `p`.
                let splits = self.split_values(p).ok_or(bad)?;
                let c = i - range.first.0;
                let mut want = AptNode {
                    parent: p.0,
                    first_child: node.first_child,
                    flags: USED | (pn.flags & !SPLIT_MASK) | (node.flags & SPLIT_MASK),
                    ..pn
                };
                let mut t = 0;
                for (j, sv) in splits.iter().enumerate() {
                    let Some(mid) = *sv else {
                        if pn.flags & (1 << j) != 0 {
                            return Err(bad);
                        }
                        continue;
                    };
                    if pn.flags & (1 << j) == 0 {
                        return Err(bad);
                    }
                    if c & (1 << t) != 0 {
                        want.lo[j] = mid;
                    } else {
                        want.hi[j] = mid;
                        want.flags &= !(1 << (CLOSED_SHIFT as usize + j));
                    }
                    t += 1;
                }
                if !same_bits(&node, &want) {
                    return Err(bad);
                }
            }
        }
        if !structure_ok(self.nodes(), i) {
            return Err(bad);
        }
        Ok(())
    }

    /// Number of labels.
    pub fn n_labels(&self) -> usize {
        usize::from(self.n_labels)
    }
    /// Number of parameters of `label` (0 for an unknown label).
    pub fn n_params(&self, label: u8) -> usize {
        self.labels
            .get(usize::from(label))
            .map_or(0, |l| usize::from(l.n))
    }
    /// The used nodes (index = [`ActionId`]).
    pub fn nodes(&self) -> &[AptNode] {
        self.nodes.get(..self.len as usize).unwrap_or_default()
    }
    /// The node `a`, if used.
    pub fn node(&self, a: ActionId) -> Option<&AptNode> {
        self.nodes().get(a.index())
    }
    /// Number of used nodes.
    pub fn len(&self) -> usize {
        self.len as usize
    }
    /// `true` when no node is used yet.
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

    /// Appends one root per label (ids `base .. base + n_labels`), owned by `owner`, each the
    /// label's whole parameter box; returns `base`.
    ///
    /// # Errors
    /// [`RefineError::Full`]`(Actions)`; nothing changes.
    pub fn add_roots(&mut self, owner: NodeId) -> Result<ActionId, RefineError> {
        let n = self.n_labels();
        if self.free() < n {
            return Err(RefineError::Full(Arena::Actions));
        }
        let base = self.len;
        for l in 0..n {
            let spec = self.labels[l];
            let k = usize::from(spec.n);
            let closed = ((1u8 << k) - 1) << CLOSED_SHIFT;
            if let Some(slot) = self.nodes.get_mut(base as usize + l) {
                *slot = AptNode {
                    lo: spec.lo,
                    hi: spec.hi,
                    parent: u32::MAX,
                    first_child: u32::MAX,
                    owner,
                    label: l as u8,
                    flags: USED | closed,
                };
            }
        }
        self.len = base + n as u32;
        Ok(ActionId(base))
    }

    /// The box of node `a`.
    pub fn param_box(&self, a: ActionId) -> Option<ParamBox> {
        let node = self.node(a)?;
        let spec = self.labels.get(usize::from(node.label))?;
        let mut closed = [false; MAX_PARAMS];
        for (j, c) in closed.iter_mut().enumerate() {
            *c = node.flags & (1 << (CLOSED_SHIFT as usize + j)) != 0;
        }
        Some(ParamBox {
            label: node.label,
            n: spec.n,
            kinds: spec.kinds,
            lo: node.lo,
            hi: node.hi,
            closed,
        })
    }

    /// Marks parameters that no bisection cuts from now on: bit `j` of `masks[l]` freezes
    /// parameter `j` of label `l` (`plus.frozen_params`; for a parameter the environment
    /// ignores, such as Soccer's kick-to `y`, so that the action tree spends its resolution
    /// on the ones that matter). A frozen parameter keeps its whole range in every node made
    /// afterwards. Bits beyond a label's parameters, and labels beyond the forest's, are
    /// ignored; all zero (the default) cuts every parameter, as the paper and the reference.
    /// [`AptForest::new`] starts from the rule's [`SplitRule::frozen_params`], so that a
    /// restored forest ([`AptForest::from_parts`]) checks its boxes against the same cuts.
    pub fn freeze_params(&mut self, masks: [u8; MAX_ACTIONS]) {
        for (spec, m) in self.labels.iter_mut().zip(masks) {
            spec.frozen = m;
        }
    }

    /// The split values of node `a` per parameter (`None` where the parameter cannot be cut,
    /// or is frozen).
    fn split_values(&self, a: ActionId) -> Option<[Option<f32>; MAX_PARAMS]> {
        let b = self.param_box(a)?;
        let frozen = self
            .labels
            .get(usize::from(b.label))
            .map_or(0, |l| l.frozen);
        let mut out = [None; MAX_PARAMS];
        for (j, o) in out.iter_mut().enumerate().take(usize::from(b.n)) {
            if frozen & (1 << j) != 0 {
                continue;
            }
            let integer = matches!(b.kinds[j], ParamKind::Integer);
            *o = split_value(integer, b.lo[j], b.hi[j], b.closed[j], &self.rule);
        }
        Some(out)
    }

    /// Whether node `a` is a leaf with at least one parameter that can be cut.
    pub fn is_refinable(&self, a: ActionId) -> bool {
        self.node(a).is_some_and(AptNode::is_leaf)
            && self
                .split_values(a)
                .is_some_and(|s| s.iter().any(Option::is_some))
    }

    /// Bisects leaf `a` on every refinable parameter (docs/algorithm.md §1; reference
    /// `CAT.refine_action`), appending `2^k` children. The children are owned by `a`'s owner.
    ///
    /// # Errors
    /// [`RefineError::NotALeaf`] (internal or unused node), [`RefineError::NotRefinable`] (no
    /// parameter can be cut, e.g. a label without parameters), [`RefineError::Full`]`(Actions)`.
    /// On error nothing changes.
    pub fn bisect(&mut self, a: ActionId) -> Result<ActionRange, RefineError> {
        let node = *self
            .node(a)
            .filter(|n| n.is_leaf())
            .ok_or(RefineError::NotALeaf)?;
        let splits = self.split_values(a).ok_or(RefineError::NotALeaf)?;
        let mut mask = 0u8;
        for (j, s) in splits.iter().enumerate() {
            if s.is_some() {
                mask |= 1 << j;
            }
        }
        if mask == 0 {
            return Err(RefineError::NotRefinable);
        }
        let n = 1u32 << mask.count_ones();
        if (self.free() as u64) < u64::from(n) {
            return Err(RefineError::Full(Arena::Actions));
        }
        let first = self.len;
        for c in 0..n {
            let mut child = AptNode {
                parent: a.0,
                first_child: u32::MAX,
                flags: USED | (node.flags & !SPLIT_MASK),
                ..node
            };
            let mut t = 0;
            for (j, s) in splits.iter().enumerate() {
                let Some(mid) = *s else { continue };
                if c & (1 << t) != 0 {
                    child.lo[j] = mid;
                } else {
                    child.hi[j] = mid;
                    child.flags &= !(1 << (CLOSED_SHIFT as usize + j));
                }
                t += 1;
            }
            if let Some(slot) = self.nodes.get_mut((first + c) as usize) {
                *slot = child;
            }
        }
        if let Some(slot) = self.nodes.get_mut(a.index()) {
            slot.first_child = first;
            slot.flags |= mask;
        }
        self.len = first + n;
        Ok(ActionRange {
            first: ActionId(first),
            len: n,
        })
    }

    /// The leaf of the APT rooted at `root` whose box holds `params` (clamped to the label's
    /// bounds first, NaN to the lower bound; missing parameters read as the lower bound).
    /// `None` when `root` is not used.
    pub fn lookup(&self, root: ActionId, params: &[f64]) -> Option<ActionId> {
        let root_node = self.node(root)?;
        let spec = self.labels.get(usize::from(root_node.label))?;
        let mut p = [0.0f64; MAX_PARAMS];
        for (j, pj) in p.iter_mut().enumerate().take(usize::from(spec.n)) {
            let lo = f64::from(spec.lo[j]);
            *pj = crate::math::clamp(
                params.get(j).copied().unwrap_or(lo),
                lo,
                f64::from(spec.hi[j]),
            );
        }
        let nodes = self.nodes();
        let mut id = root.index();
        for _ in 0..nodes.len() {
            let Some(node) = nodes.get(id) else { break };
            let mask = node.flags & SPLIT_MASK;
            if mask == 0 {
                break;
            }
            // The split values are the lower bounds of the last child (upper half everywhere).
            let last = node.first_child as usize + node.n_children() as usize - 1;
            let Some(top) = nodes.get(last) else { break };
            let mut c = 0usize;
            let mut t = 0;
            for (j, pj) in p.iter().enumerate() {
                if mask & (1 << j) != 0 {
                    if *pj >= f64::from(top.lo[j]) {
                        c |= 1 << t;
                    }
                    t += 1;
                }
            }
            let next = node.first_child as usize + c;
            if next <= id {
                break;
            }
            id = next;
        }
        Some(ActionId(id as u32))
    }

    /// A concrete action drawn from node `a`'s box (docs/algorithm.md §2, "Executing an abstract
    /// action"; reference `Abstraction.sample_action`). `None` when `a` is not used.
    pub fn sample(&self, a: ActionId, mode: Sampling, rng: &mut Pcg32) -> Option<Action> {
        let b = self.param_box(a)?;
        let mut out = Action::new(b.label);
        for j in 0..usize::from(b.n).min(MAX_PARAMS) {
            let lo = f64::from(b.lo[j]);
            let hi = f64::from(b.hi[j]);
            out.params[j] = match (b.integers(j), mode) {
                (Some((first, last)), Sampling::Uniform) => {
                    let count = last
                        .saturating_sub(first)
                        .saturating_add(1)
                        .clamp(1, 1 << 31);
                    (first + i64::from(rng.below(count as u32))) as f64
                }
                (Some((first, last)), Sampling::Midpoint) => {
                    first.saturating_add(last).div_euclid(2) as f64
                }
                (None, Sampling::Uniform) => rng.uniform(lo, hi),
                (None, Sampling::Midpoint) => (lo + hi) * 0.5,
            };
        }
        Some(out)
    }

    /// Copies the `n_roots` consecutive APTs rooted at `src_base ..` to the end of the arena,
    /// owned by `owner`, keeping every tree's shape; calls `on_copy(source, copy)` for every
    /// node (to copy Q values). Returns the new base (the copy of `src_base`).
    ///
    /// Breadth-first copying in the destination region itself (Cheney's algorithm): no recursion
    /// and no scratch memory, and children stay contiguous.
    ///
    /// # Errors
    /// [`RefineError::Full`]`(Actions)`, or [`RefineError::NotALeaf`] for an unused source; the
    /// forest is then unchanged (the partial copy is dropped).
    pub fn copy_trees(
        &mut self,
        src_base: ActionId,
        n_roots: u32,
        owner: NodeId,
        mut on_copy: impl FnMut(ActionId, ActionId),
    ) -> Result<ActionId, RefineError> {
        let base = self.len;
        let result = self.copy_inner(src_base, n_roots, owner, &mut on_copy);
        if result.is_err() {
            self.len = base;
        }
        result
    }

    fn copy_inner(
        &mut self,
        src_base: ActionId,
        n_roots: u32,
        owner: NodeId,
        on_copy: &mut impl FnMut(ActionId, ActionId),
    ) -> Result<ActionId, RefineError> {
        let base = self.len;
        let used = self.len as usize;
        for r in 0..n_roots {
            let src = src_base.0.saturating_add(r);
            if src as usize >= used {
                return Err(RefineError::NotALeaf);
            }
            self.push_copy(src, u32::MAX, owner, on_copy)?;
        }
        let mut scan = base;
        while scan < self.len {
            let node = *self.nodes.get(scan as usize).ok_or(RefineError::NotALeaf)?;
            let n = if node.flags & SPLIT_MASK != 0 {
                node.n_children()
            } else {
                0
            };
            if n > 0 {
                let new_first = self.len;
                for i in 0..n {
                    let src = node.first_child.saturating_add(i);
                    if src as usize >= used {
                        return Err(RefineError::NotALeaf);
                    }
                    self.push_copy(src, scan, owner, on_copy)?;
                }
                if let Some(slot) = self.nodes.get_mut(scan as usize) {
                    slot.first_child = new_first;
                }
            }
            scan += 1;
        }
        Ok(ActionId(base))
    }

    fn push_copy(
        &mut self,
        src: u32,
        parent: u32,
        owner: NodeId,
        on_copy: &mut impl FnMut(ActionId, ActionId),
    ) -> Result<(), RefineError> {
        let dst = self.len;
        let node = *self.nodes.get(src as usize).ok_or(RefineError::NotALeaf)?;
        let slot = self
            .nodes
            .get_mut(dst as usize)
            .ok_or(RefineError::Full(Arena::Actions))?;
        *slot = AptNode {
            parent,
            owner,
            ..node
        };
        on_copy(ActionId(src), ActionId(dst));
        self.len = dst + 1;
        Ok(())
    }

    /// Drops every node from `len` on (used to roll back a failed refinement).
    pub(crate) fn truncate(&mut self, len: usize) {
        let used = self.len();
        if len < used {
            for slot in self.nodes.iter_mut().take(used).skip(len) {
                *slot = AptNode::EMPTY;
            }
            self.len = len as u32;
        }
    }

    /// Sets the children of a split node back to a leaf (used to roll back [`AptForest::bisect`]).
    pub(crate) fn undo_bisect(&mut self, a: ActionId, children: ActionRange) {
        if u64::from(children.first.0) + u64::from(children.len) != u64::from(self.len) {
            return;
        }
        self.truncate(children.first.index());
        if let Some(slot) = self.nodes.get_mut(a.index()) {
            slot.flags &= !SPLIT_MASK;
            slot.first_child = u32::MAX;
        }
    }

    /// The leaves (abstract actions) of the `n_roots` consecutive APTs rooted at `first_root ..`,
    /// tree by tree, depth first, children in order. No allocation: a stackless walk over the
    /// parent links.
    pub fn leaves(&self, first_root: ActionId, n_roots: u32) -> ActionIter<'_> {
        ActionIter {
            nodes: self.nodes(),
            next_root: first_root.0,
            end_root: first_root.0.saturating_add(n_roots),
            root: u32::MAX,
            cur: u32::MAX,
        }
    }
}

/// Bit-for-bit equality of two APT nodes (so a NaN or a signed zero in a file is caught).
fn same_bits(a: &AptNode, b: &AptNode) -> bool {
    let f = |x: &[f32; MAX_PARAMS], y: &[f32; MAX_PARAMS]| {
        x.iter()
            .zip(y.iter())
            .all(|(p, q)| p.to_bits() == q.to_bits())
    };
    f(&a.lo, &b.lo)
        && f(&a.hi, &b.hi)
        && a.parent == b.parent
        && a.first_child == b.first_child
        && a.owner == b.owner
        && a.label == b.label
        && a.flags == b.flags
}

/// An iterator over the leaves of one or more APTs (see [`AptForest::leaves`]).
#[derive(Clone, Debug)]
pub struct ActionIter<'n> {
    nodes: &'n [AptNode],
    next_root: u32,
    end_root: u32,
    root: u32,
    cur: u32,
}

impl ActionIter<'_> {
    /// An iterator that yields nothing.
    pub fn empty() -> ActionIter<'static> {
        ActionIter {
            nodes: &[],
            next_root: 0,
            end_root: 0,
            root: u32::MAX,
            cur: u32::MAX,
        }
    }

    /// From `id`, follows first children down to a leaf.
    fn descend(&self, mut id: u32) -> Option<u32> {
        for _ in 0..=self.nodes.len() {
            let node = self.nodes.get(id as usize)?;
            if node.flags & SPLIT_MASK == 0 {
                return Some(id);
            }
            if node.first_child <= id {
                return None;
            }
            id = node.first_child;
        }
        None
    }
}

impl Iterator for ActionIter<'_> {
    type Item = ActionId;

    fn next(&mut self) -> Option<ActionId> {
        // Bounded: every step either yields or moves strictly up or right in a finite tree.
        for _ in 0..=2 * self.nodes.len() + 2 {
            if self.cur == u32::MAX {
                if self.next_root >= self.end_root {
                    return None;
                }
                self.root = self.next_root;
                self.next_root += 1;
                match self.descend(self.root) {
                    Some(leaf) => {
                        self.cur = leaf;
                        return Some(ActionId(leaf));
                    }
                    None => {
                        self.next_root = self.end_root;
                        return None;
                    }
                }
            }
            // Advance from the last leaf: the next sibling, or climb.
            let mut c = self.cur;
            loop {
                if c == self.root {
                    self.cur = u32::MAX;
                    break;
                }
                let Some(p) = self.nodes.get(c as usize).map(|n| n.parent) else {
                    self.cur = u32::MAX;
                    self.next_root = self.end_root;
                    return None;
                };
                let Some(pn) = self.nodes.get(p as usize) else {
                    self.cur = u32::MAX;
                    self.next_root = self.end_root;
                    return None;
                };
                let end = u64::from(pn.first_child) + u64::from(pn.n_children());
                if u64::from(c) + 1 < end {
                    match self.descend(c + 1) {
                        Some(leaf) => {
                            self.cur = leaf;
                            return Some(ActionId(leaf));
                        }
                        None => {
                            self.cur = u32::MAX;
                            self.next_root = self.end_root;
                            return None;
                        }
                    }
                }
                if p >= c {
                    self.cur = u32::MAX;
                    self.next_root = self.end_root;
                    return None;
                }
                c = p;
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::space::{ActionSpec, Param};
    use std::vec;
    use std::vec::Vec;

    fn space() -> ActionSpace {
        ActionSpace::new(&[
            ActionSpec::new(&[]).unwrap(),
            ActionSpec::new(&[Param::real(-1.0, 1.0)]).unwrap(),
            ActionSpec::new(&[Param::integer(0.0, 3.0), Param::real(0.0, 40.0)]).unwrap(),
        ])
        .unwrap()
    }

    #[test]
    fn size_of_node() {
        assert_eq!(core::mem::size_of::<AptNode>(), 28);
    }

    #[test]
    fn frozen_parameters_keep_their_range_and_the_others_are_cut() {
        let s = space();
        let mut nodes = vec![AptNode::EMPTY; 64];
        let mut f = AptForest::new(&s, &mut nodes, SplitRule::DEFAULT).unwrap();
        // Freeze label 2's second parameter (bit 1) and label 1's only one; bits beyond a
        // label's parameters and labels beyond the space are ignored.
        f.freeze_params([0xff, 0b1, 0b1110, 0, 0, 0, 0, 0xff]);
        let base = f.add_roots(NodeId(0)).unwrap();
        let shoot = ActionId(base.0 + 1);
        let kick = ActionId(base.0 + 2);
        assert!(!f.is_refinable(shoot));
        assert_eq!(f.bisect(shoot), Err(RefineError::NotRefinable));
        let ch = f.bisect(kick).unwrap();
        assert_eq!(ch.len, 2, "only the first parameter is cut");
        for (c, lo) in ch.iter().zip([0.0, 2.0]) {
            let b = f.param_box(c).unwrap();
            assert_eq!((b.lo[0], b.lo[1], b.hi[1]), (lo, 0.0, 40.0));
            assert!(b.closed[1], "the frozen range stays closed at its top");
        }
        // Cut again until the free parameter is down to single integers: 4 leaves, each still
        // over the whole frozen range.
        for c in ch.iter() {
            f.bisect(c).unwrap();
        }
        let leaves: Vec<_> = f.leaves(kick, 1).collect();
        assert_eq!(leaves.len(), 4);
        for a in &leaves {
            let b = f.param_box(*a).unwrap();
            assert_eq!((b.lo[1], b.hi[1]), (0.0, 40.0));
            assert_eq!(f.bisect(*a), Err(RefineError::NotRefinable));
        }
        // Unfrozen again, the same leaves cut the second parameter.
        f.freeze_params([0; MAX_ACTIONS]);
        assert_eq!(f.bisect(leaves[0]).map(|r| r.len), Ok(2));
    }

    #[test]
    fn roots_bisect_lookup_iterate() {
        let s = space();
        let mut nodes = vec![AptNode::EMPTY; 64];
        let mut f = AptForest::new(&s, &mut nodes, SplitRule::DEFAULT).unwrap();
        let base = f.add_roots(NodeId(0)).unwrap();
        assert_eq!(f.len(), 3);
        assert!(!f.is_refinable(base));
        assert_eq!(f.bisect(base), Err(RefineError::NotRefinable));
        let kick = ActionId(base.0 + 2);
        let ch = f.bisect(kick).unwrap();
        assert_eq!(ch.len, 4);
        assert_eq!(f.bisect(kick), Err(RefineError::NotALeaf));
        // Child bit 0 = city ≥ 2, bit 1 = power ≥ 20.
        assert_eq!(f.lookup(kick, &[1.0, 19.9]), Some(ch.first));
        assert_eq!(f.lookup(kick, &[2.0, 20.0]), Some(ActionId(ch.first.0 + 3)));
        assert_eq!(f.lookup(kick, &[3.0, 40.0]), Some(ActionId(ch.first.0 + 3)));
        assert_eq!(f.lookup(kick, &[-5.0, f64::NAN]), Some(ch.first));
        let b = f.param_box(ActionId(ch.first.0 + 1)).unwrap();
        assert_eq!(
            (b.lo, b.hi, b.closed),
            ([2.0, 0.0], [3.0, 20.0], [true, false])
        );
        assert_eq!(b.integers(0), Some((2, 3)));
        let leaves: Vec<_> = f.leaves(base, 3).collect();
        assert_eq!(
            leaves,
            [
                base,
                ActionId(base.0 + 1),
                ch.first,
                ActionId(ch.first.0 + 1),
                ActionId(ch.first.0 + 2),
                ActionId(ch.first.0 + 3)
            ]
        );
        // Deeper: bisect child 1 ({2,3} × [0,20)) → 4 more.
        let g = f.bisect(ActionId(ch.first.0 + 1)).unwrap();
        let leaves: Vec<_> = f.leaves(kick, 1).collect();
        assert_eq!(leaves.len(), 7);
        assert_eq!(leaves[1], g.first);
        assert_eq!(f.lookup(kick, &[3.0, 10.0]), Some(ActionId(g.first.0 + 3)));
        assert_eq!(f.lookup(kick, &[2.0, 9.99]), Some(g.first));
    }

    #[test]
    fn sampling_stays_in_box() {
        let s = space();
        let mut nodes = vec![AptNode::EMPTY; 64];
        let mut f = AptForest::new(&s, &mut nodes, SplitRule::DEFAULT).unwrap();
        let base = f.add_roots(NodeId(0)).unwrap();
        let kick = ActionId(base.0 + 2);
        let ch = f.bisect(kick).unwrap();
        let mut rng = Pcg32::new(1, 2);
        let mut seen = [false; 4];
        for a in ch.iter() {
            let b = f.param_box(a).unwrap();
            for _ in 0..200 {
                let x = f.sample(a, Sampling::Uniform, &mut rng).unwrap();
                assert!(b.contains(&x.params), "{x:?} {b:?}");
                assert_eq!(f.lookup(kick, &x.params), Some(a));
                seen[x.params[0] as usize] = true;
            }
            let m = f.sample(a, Sampling::Midpoint, &mut rng).unwrap();
            assert!(b.contains(&m.params));
        }
        assert_eq!(seen, [true; 4], "every integer, the top one included");
        let m = f.sample(ch.first, Sampling::Midpoint, &mut rng).unwrap();
        assert_eq!(m.params, [0.0, 10.0]);
        assert_eq!(f.sample(ActionId(999), Sampling::Midpoint, &mut rng), None);
    }

    #[test]
    fn copy_keeps_shape_and_full_rolls_back() {
        let s = space();
        let mut nodes = vec![AptNode::EMPTY; 30];
        let mut f = AptForest::new(&s, &mut nodes, SplitRule::DEFAULT).unwrap();
        let base = f.add_roots(NodeId(0)).unwrap();
        let kick = ActionId(base.0 + 2);
        let ch = f.bisect(kick).unwrap();
        f.bisect(ActionId(ch.first.0 + 2)).unwrap();
        let n = f.len() as u32; // 3 + 4 + 4 = 11
        let mut pairs = Vec::new();
        let nb = f
            .copy_trees(base, 3, NodeId(5), |a, b| pairs.push((a, b)))
            .unwrap();
        assert_eq!(f.len() as u32, 2 * n);
        assert_eq!(pairs.len(), n as usize);
        let old: Vec<_> = f.leaves(base, 3).map(|a| f.param_box(a).unwrap()).collect();
        let new: Vec<_> = f.leaves(nb, 3).map(|a| f.param_box(a).unwrap()).collect();
        assert_eq!(old, new);
        assert!(
            f.leaves(nb, 3)
                .all(|a| f.node(a).unwrap().owner() == NodeId(5))
        );
        // No room for a third copy: error, forest unchanged.
        let before: Vec<_> = f.nodes().to_vec();
        assert_eq!(
            f.copy_trees(base, 3, NodeId(6), |_, _| {}),
            Err(RefineError::Full(Arena::Actions))
        );
        assert_eq!(f.nodes(), &before[..]);
    }

    #[test]
    fn zero_capacity_and_no_labels() {
        let s = space();
        let mut none: [AptNode; 0] = [];
        assert_eq!(
            AptForest::new(&s, &mut none, SplitRule::DEFAULT).err(),
            Some(NewError::TooSmall(Arena::Actions))
        );
        let empty = ActionSpace::new(&[]).unwrap();
        let mut nodes = [AptNode::EMPTY; 2];
        assert_eq!(
            AptForest::new(&empty, &mut nodes, SplitRule::DEFAULT).err(),
            Some(NewError::NoActions)
        );
        let mut f = AptForest::new(&s, &mut nodes, SplitRule::DEFAULT).unwrap();
        assert_eq!(
            f.add_roots(NodeId(0)),
            Err(RefineError::Full(Arena::Actions))
        );
        assert!(f.is_empty());
    }
}
