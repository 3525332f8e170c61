//! The records of the node arena: [`NodeId`] handles, the [`Node`] variants, a leaf's
//! [`LeafData`] and a split's [`Children`] range.

use super::MAX_AXIS_VARS;
#[cfg(doc)]
use super::SpaCat;
use crate::apt::ActionId;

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

/// What a leaf records about its action parameter trees (set by [`crate::abstraction::Abstraction`]).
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

/// The children range of a split node (`None` for a leaf or an empty slot): `2^n_vars`
/// children for an axis split (`n_vars` capped at [`MAX_AXIS_VARS`]), `n_children` for a
/// classifier or RFF split.
pub(super) fn children_of(node: &Node) -> Option<Children> {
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
