//! The policy blob written without allocation, for a device that learned its own policy: the
//! bytes pearl-host's `export::export_policy` writes for the same agent (format version 3, see
//! the module documentation), streamed to a sink piece by piece. It writes no greedy switches
//! (format version 4's `greedy` byte): a device-learned policy plays the plain greedy rollout.
//!
//! The export rules are the host's: the SPA-CAT renumbered breadth-first, and for every leaf
//! the first maximum of Q in [`Abstraction::actions`] order. The breadth-first order needs
//! one [`NodeId`] of scratch per reachable node (the caller lends it). Only axis splits are
//! written (uniform refinement's trees); a tree with classifier or RFF splits is refused with
//! [`WriteError::ClassifierSplit`]; the host writes those.

use crate::abstraction::Abstraction;
use crate::apt::Sampling;
use crate::checksum::Crc32Stream;
use crate::math::Value;
use crate::space::{ActionSpace, ParamKind, StateSpace, VarKind};
use crate::tree::{MAX_AXIS_VARS, Node, NodeId};

use super::format::{CHECKSUM_VERSION, MAGIC, MAX_SETTINGS};

/// Why [`write_policy`] could not write a blob.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum WriteError {
    /// The scratch for the breadth-first order holds fewer node ids than the tree has nodes
    /// (the number it needs).
    ScratchTooSmall(usize),
    /// The tree has a classifier or RFF split (node id), which this writer does not write.
    ClassifierSplit(u16),
    /// A leaf has no abstract action (an abstraction defect; node id).
    LeafWithoutAction(u16),
    /// More domain settings bytes than the format allows (the count).
    SettingsTooLong(usize),
}

impl core::fmt::Display for WriteError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            WriteError::ScratchTooSmall(n) => {
                write!(f, "the breadth-first scratch needs {n} node ids")
            }
            WriteError::ClassifierSplit(id) => write!(
                f,
                "node {id} is a classifier split; only axis splits are written without allocation"
            ),
            WriteError::LeafWithoutAction(id) => write!(f, "leaf {id} has no abstract action"),
            WriteError::SettingsTooLong(n) => {
                write!(f, "{n} settings bytes (at most {MAX_SETTINGS})")
            }
        }
    }
}

impl core::error::Error for WriteError {}

/// What the blob records besides the abstraction: the domain tag and settings (opaque to
/// pearl-core), the episode horizon and the training's parameter sampling.
#[derive(Clone, Copy, Debug)]
pub struct BlobHeader<'s> {
    /// The domain tag.
    pub domain: u8,
    /// The domain settings (at most [`MAX_SETTINGS`] bytes).
    pub settings: &'s [u8],
    /// Step cap of an episode.
    pub horizon: u32,
    /// The training's parameter sampling.
    pub sampling: Sampling,
}

/// The sink with the running CRC and byte count.
struct Out<'f> {
    sink: &'f mut dyn FnMut(&[u8]),
    crc: Crc32Stream,
    len: usize,
}

impl Out<'_> {
    fn bytes(&mut self, b: &[u8]) {
        self.crc.update(b);
        self.len += b.len();
        (self.sink)(b);
    }
    fn varint(&mut self, mut v: u64) {
        let mut buf = [0u8; 10];
        let mut n = 0;
        loop {
            let byte = (v & 0x7f) as u8;
            v >>= 7;
            if let Some(slot) = buf.get_mut(n) {
                *slot = if v == 0 { byte } else { byte | 0x80 };
            }
            n += 1;
            if v == 0 || n == buf.len() {
                break;
            }
        }
        self.bytes(buf.get(..n).unwrap_or_default());
    }
    fn f32(&mut self, x: f32) {
        self.bytes(&x.to_le_bytes());
    }
}

/// Writes the greedy policy of `abs` over the given spaces as a policy blob (format version
/// 3, CRC-32 trailer), handing the bytes to `sink` in order; returns the blob's length.
/// `order` is scratch for the breadth-first renumbering (at least one slot per node of the
/// tree: [`crate::tree::SpaCat::len`] is enough).
///
/// Nothing is written when an error is found before the first byte (scratch, settings,
/// classifier splits); a leaf without an action, an abstraction defect, stops the blob short.
///
/// # Errors
/// [`WriteError`].
pub fn write_policy<V: Value>(
    abs: &Abstraction<'_, V>,
    state: &StateSpace,
    actions: &ActionSpace,
    header: &BlobHeader<'_>,
    order: &mut [NodeId],
    sink: &mut dyn FnMut(&[u8]),
) -> Result<usize, WriteError> {
    if header.settings.len() > MAX_SETTINGS {
        return Err(WriteError::SettingsTooLong(header.settings.len()));
    }
    let tree = abs.tree();
    // Breadth-first order, with `order` itself as the queue.
    let (mut head, mut tail) = (0usize, 0usize);
    let Some(first) = order.get_mut(0) else {
        return Err(WriteError::ScratchTooSmall(tree.len().max(1)));
    };
    *first = NodeId::ROOT;
    tail += 1;
    while head < tail {
        let id = order.get(head).copied().unwrap_or(NodeId::NONE);
        head += 1;
        if let Some(Node::Classifier { .. } | Node::Rff { .. }) = tree.node(id) {
            return Err(WriteError::ClassifierSplit(id.0));
        }
        if let Some(ch) = tree.children(id) {
            for c in ch.iter() {
                let Some(slot) = order.get_mut(tail) else {
                    return Err(WriteError::ScratchTooSmall(tree.len()));
                };
                *slot = c;
                tail += 1;
            }
        }
    }
    let order = order.get(..tail).unwrap_or_default();
    let mut out = Out {
        sink,
        crc: Crc32Stream::new(),
        len: 0,
    };
    out.bytes(&MAGIC);
    out.varint(u64::from(CHECKSUM_VERSION));
    out.bytes(&[header.domain]);
    out.varint(header.settings.len() as u64);
    out.bytes(header.settings);
    out.varint(u64::from(header.horizon));
    out.bytes(&[match header.sampling {
        Sampling::Uniform => 0,
        Sampling::Midpoint => 1,
    }]);
    out.varint(state.vars().len() as u64);
    for v in state.vars() {
        out.bytes(&[match v.kind {
            VarKind::Continuous => 0,
            VarKind::Integer => 1,
            VarKind::Flag => 2,
        }]);
        out.f32(v.low as f32);
        out.f32(v.high as f32);
    }
    out.varint(actions.actions().len() as u64);
    for a in actions.actions() {
        out.varint(a.params.len() as u64);
        for p in &a.params {
            out.bytes(&[match p.kind {
                ParamKind::Real => 0,
                ParamKind::Integer => 1,
            }]);
            out.f32(p.low as f32);
            out.f32(p.high as f32);
        }
    }
    // Nodes: the children of the k-th internal node (in order) start right after all earlier
    // internal nodes' children; splits and boxes are numbered in the same order.
    out.varint(order.len() as u64);
    let (mut next_child, mut n_splits, mut n_boxes) = (1usize, 0usize, 0usize);
    for &id in order {
        match tree.node(id).copied().unwrap_or(Node::Empty) {
            Node::Axis { n_vars, .. } => {
                let m = usize::from(n_vars).min(MAX_AXIS_VARS);
                let mut rec = [1u8, m as u8, 0, 0, 0, 0, 0, 0];
                rec[2..4].copy_from_slice(&(next_child as u16).to_le_bytes());
                rec[4..8].copy_from_slice(&(n_splits as u32).to_le_bytes());
                out.bytes(&rec);
                next_child += 1 << m;
                n_splits += m;
            }
            _ => {
                let b = abs
                    .greedy_first(id, None)
                    .and_then(|a| abs.action_box(a))
                    .ok_or(WriteError::LeafWithoutAction(id.0))?;
                let k = usize::from(b.n);
                let mut bits = 0u8;
                for (j, &c) in b.closed.iter().take(k).enumerate() {
                    bits |= u8::from(c) << j;
                }
                let mut rec = [0u8, b.label, bits, 0, 0, 0, 0, 0];
                rec[4..8].copy_from_slice(&(n_boxes as u32).to_le_bytes());
                out.bytes(&rec);
                n_boxes += 2 * k;
            }
        }
    }
    out.varint(n_splits as u64);
    for &id in order {
        if let Some(Node::Axis {
            n_vars, vars, mids, ..
        }) = tree.node(id)
        {
            let m = usize::from(*n_vars).min(MAX_AXIS_VARS);
            for (&var, &mid) in vars.iter().zip(mids.iter()).take(m) {
                out.bytes(&[var]);
                out.f32(mid);
            }
        }
    }
    out.varint(n_boxes as u64);
    for &id in order {
        if tree
            .node(id)
            .is_some_and(|n| !matches!(n, Node::Axis { .. }))
        {
            let b = abs
                .greedy_first(id, None)
                .and_then(|a| abs.action_box(a))
                .ok_or(WriteError::LeafWithoutAction(id.0))?;
            for (&lo, &hi) in b.lo.iter().zip(b.hi.iter()).take(usize::from(b.n)) {
                out.f32(lo);
                out.f32(hi);
            }
        }
    }
    // No classifiers, classifier variables, classifier values or RFF classifiers.
    out.bytes(&[0, 0, 0, 0]);
    let crc = out.crc.clone().finish();
    (out.sink)(&crc.to_le_bytes());
    Ok(out.len + crate::checksum::CRC_BYTES)
}
