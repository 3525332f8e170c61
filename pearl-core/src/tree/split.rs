//! Growing the SPA-CAT: axis bisection, linear-classifier and RFF-classifier splits of a
//! leaf, their side-effect-free plans, the undo of a split, and the [`RefineError`] a refused
//! refinement reports (the tree is then unchanged).

use super::{Arena, Children, LeafData, MAX_AXIS_VARS, Node, NodeId, SpaCat};
use crate::svm::{LinearClassifier, MAX_CLASSES, RffClassifier};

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

impl<'a> SpaCat<'a> {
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
