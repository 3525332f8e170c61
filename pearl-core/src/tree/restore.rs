//! Restoring a saved SPA-CAT: [`check_structure`] (the node links form one tree, checked
//! before anything walks it), [`SpaCat::from_parts`] / [`SpaCat::from_parts_with_rff`] (the
//! split values and classifiers on top of that) and the [`RestoreError`] they report.

#[cfg(doc)]
use super::LeafData;
use super::node::children_of;
use super::{Arena, MAX_AXIS_VARS, MAX_NODES, Node, NodeId, SpaCat, SplitRule};
use crate::abstraction::UsedCounts;
use crate::space::{MAX_STATE_VARS, StateSpace, VarKind};
use crate::svm::{LinearClassifier, MAX_CLASSES, RffClassifier};

/// Why saved learning state could not be restored (see [`SpaCat::from_parts`],
/// [`crate::apt::AptForest::from_parts`], [`crate::abstraction::Abstraction::from_parts`] and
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

impl<'a> SpaCat<'a> {
    /// A SPA-CAT over pre-filled arenas (restoring saved learning state): the first
    /// `used_nodes` slots of `nodes` and the first `used_classifiers` of `classifiers` are the
    /// saved tree. The leaf count is recomputed and everything is validated: the root is a leaf
    /// or split with no parent; every other node has a parent of smaller index whose children
    /// range holds it, and every child of a split names that split as its parent (so the tree is
    /// acyclic and every node is reached exactly once); axis splits cut 1..=[`MAX_AXIS_VARS`]
    /// distinct variables at exactly the values [`SpaCat::bisect`] computes for the node's box
    /// under `rule` (finite, strictly inside it); classifier splits name a stored, well-formed classifier with as many classes as
    /// children. Leaf records ([`LeafData`]) are checked by
    /// [`crate::abstraction::Abstraction::from_parts`].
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
        let used = UsedCounts {
            nodes: used_nodes,
            classifiers: used_classifiers,
            actions: 0,
            rff: 0,
        };
        Self::from_parts_with_rff(space, nodes, classifiers, &mut [], used, rule)
    }

    /// [`SpaCat::from_parts`] for a tree that may hold RFF splits, with the counts in `used`
    /// (its `actions` is not the tree's and is ignored): the first `used.rff` slots
    /// of `rff` are its saved RFF classifiers (the arena of [`SpaCat::set_rff_storage`]). Each
    /// must be well-formed (1..=[`crate::svm::MAX_RFF`] random features, 2..=[`MAX_CLASSES`]
    /// classes, features on existing variables, every number finite), and every RFF node must
    /// name a stored one with as many classes as children.
    ///
    /// # Errors
    /// Those of [`SpaCat::from_parts`], and [`RestoreError::RffClassifier`].
    pub fn from_parts_with_rff(
        space: &StateSpace,
        nodes: &'a mut [Node],
        classifiers: &'a mut [LinearClassifier],
        rff: &'a mut [RffClassifier],
        used: UsedCounts,
        rule: SplitRule,
    ) -> Result<Self, RestoreError> {
        let UsedCounts {
            nodes: used_nodes,
            classifiers: used_classifiers,
            rff: used_rff,
            actions: _,
        } = used;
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
}
