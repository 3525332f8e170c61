//! Deployable policies: a validated, zero-copy view of an exported policy blob, and the greedy
//! rollout that the host and the firmware share.
//!
//! A learned PEARL agent acts greedily by walking the SPA-CAT to its abstract state and drawing a
//! concrete action from the arg-max abstract action's parameter box (paper Alg. 1, "act";
//! docs/algorithm.md §2 and §4; reference `Qtable.get_best_action` + `Abstraction.sample_action`).
//! Only that is needed on a device: the SPA-CAT's splits and, per leaf, the label and parameter
//! box of its greedy abstract action. The host exports exactly that (pearl-host's `export`
//! module) in the blob format below; [`Policy::from_bytes`] checks every byte of it and then
//! answers [`Policy::act`] by reading the blob in place.
//!
//! # Storage
//!
//! The caller's blob *is* the storage: a [`Policy`] borrows it and keeps only the section offsets
//! and the (small) state and action spaces, 600 bytes on a 64-bit host. The Office policy of `firmware/`
//! (251 abstract states, 491 nodes) is a 7.3 KB blob; an Office policy of ~500–750 states decoded
//! into RAM arenas would not fit the 8 KiB of RAM of a Cortex-M0 target, read in place from
//! flash it costs no RAM at all. Every record of the arenas is therefore fixed-width, so node
//! `i` is at a computed offset.
//!
//! # Wire format (versions [`MIN_VERSION`] ..= [`VERSION`])
//!
//! The blob is the [postcard](https://postcard.jamesmunns.com/wire-format) encoding of the
//! following structure, followed (versions 3 and 4) by a checksum trailer (host side: serde mirror
//! structs; here: a hand-written reader). `u8` and `[u8; N]` are raw bytes, `u16`/`u32` are
//! LEB128 varints, `f32` is 4 bytes little-endian, `Vec<T>` is a varint length then the
//! elements. Multi-byte indices inside records are `[u8; N]` little-endian so that every record
//! has a fixed width.
//!
//! ```text
//! magic:       [u8; 4]  = b"PRLP"
//! version:     u16      = 1, 2, 3 or 4 1: no `rffs` section; 3, 4: `rffs` always, then `crc`
//! domain:      u8                       opaque domain tag (interpreted by envs / host / firmware)
//! settings:    Vec<u8>  (≤ 16)          opaque domain settings
//! horizon:     u32                      step cap of one episode (the agent's `horizon`)
//! sampling:    u8                       0 = uniform draws, 1 = midpoints (the training's rule)
//! greedy:      u8       version 4 only: the greedy episode's switches, bit 0 = stuck escape
//!                                       (the other bits 0; [`Policy::stuck_escape`])
//! vars:        Vec<{ kind: u8, low: f32, high: f32 }>              the state space (kind 0/1/2 =
//!                                                                  continuous/integer/flag)
//! actions:     Vec<Vec<{ kind: u8, low: f32, high: f32 }>>         per label its parameters
//!                                                                  (kind 0/1 = real/integer)
//! nodes:       Vec<{ tag: u8, n: u8, a: [u8; 2], b: [u8; 4] }>     8 bytes, breadth-first order
//!     tag 0 leaf:       n = label, a[0] = closed-upper-bound bits, a[1] = 0, b = first box value
//!     tag 1 axis:       n = split variables (1..=4), a = first child, b = first split record
//!     tag 2 classifier: n = children (2..=20), a = first child, b = classifier index
//!     tag 3 RFF split:  n = children (2..=20), a = first child, b = RFF classifier index
//!                       (version 2 only)
//! splits:      Vec<{ var: u8, threshold: f32 }>                    axis splits, bit i of the child
//!                                                                  index is `s[var_i] ≥ threshold_i`
//! boxes:       Vec<f32>                 per leaf `lo_0, hi_0, lo_1, hi_1, …` of its label's params
//! classifiers: Vec<{ n_features: u8, n_classes: u8, vars: [u8; 4], values: [u8; 4] }>
//! cvars:       Vec<u8>                  the features' state variables
//! cvalues:     Vec<f32>                 per classifier offset[nf], scale[nf], weights[nc][nf]
//!                                       (row-major), bias[nc]
//! rffs:        Vec<{ n_features: u8, n_components: u8, n_classes: u8, vars: [u8; 4],
//!                    values: [u8; 4] }>  version 2 only: random-Fourier-feature classifiers,
//!                                       their variables in `cvars`, their values in `cvalues`:
//!                                       offset[nf], scale[nf], projection[D][nf], phase[D],
//!                                       amplitude (√(2/D)), weights[nc][D], bias[nc]
//!                                       (versions 2 and 3; empty when the tree has no RFF split)
//! crc:         [u8; 4]  versions 3, 4: CRC-32/ISO-HDLC of every byte before it, little-endian
//!                                       ([`crate::checksum`])
//! ```
//!
//! The host writes version 3, with or without RFF splits, and version 4 (version 3 plus the
//! `greedy` byte) only for a policy trained with a greedy-episode switch that the rollout must
//! play too (pearl-host's `plus.stuck_escape`), so a policy without one is the same bytes as
//! before version 4 existed; pearl-core's own writer ([`write_policy`]) writes version 3.
//! This reader also takes the versions
//! written before it, 1 (a policy without RFF splits) and 2 (with them), which have no checksum:
//! they are validated as before, but a flipped bit that leaves them well-formed is not detected
//! (re-export such a policy to get the checksum). A version-3 blob is refused with
//! [`DecodeError::ChecksumMismatch`] before anything else is read from it when its trailer is
//! not the CRC-32 of its bytes, and so is a version-4 blob; a flipped bit in the version byte
//! itself turns 3 into 1 or 2 (the blob then has trailing bytes) or into an unsupported version,
//! and 4 into an unsupported version, so every single flipped bit of a version-3 or version-4
//! blob is refused.
//! RFF splits are read only with the `policy-rff` feature (about 1.2 KB of flash on a
//! Cortex-M0); without it a blob with RFF classifiers is refused with
//! [`DecodeError::RffNotEnabled`].
//!
//! # Validation
//!
//! [`Policy::from_bytes`] rejects, with a [`DecodeError`] and never a panic: a wrong magic or
//! version; a version-3 blob whose checksum does not match; a truncated blob, an over-long or
//! overflowing varint, trailing bytes; counts above their limits; a kind, label or variable out
//! of range; non-finite or unordered bounds, thresholds or weights; a box outside its label's
//! bounds; any index out of its section. The
//! tree must be in canonical breadth-first form: the internal nodes, in index order, own the
//! consecutive child ranges `1..`, so every node but the root has exactly one parent with a
//! smaller index (acyclic, every node reachable, the walk strictly increasing), and the depth is
//! at most [`MAX_DEPTH`]. After that, [`Policy::act`] is a loop of at most `depth` steps.
//!
//! # Fixed point
//!
//! [`Arith::Fixed`] evaluates the same blob in Q16.16 ([`Fix`](crate::math::Fix)): observations, bounds,
//! thresholds and classifier values are converted to [`Fix`](crate::math::Fix) as they are read (an `f32` by
//! [`fix_of_f32`], 32-bit integer operations on its bit pattern, the same value as the `fixed`
//! crate's conversion; an `f64` observation by the `fixed` crate; rounding to nearest,
//! saturating, NaN → 0), and every comparison, product, sum and midpoint is integer
//! arithmetic, for chips without an FPU. It can choose a different leaf than the `f32` walk
//! only near a threshold or a classifier boundary (reported by the host's comparison over
//! sampled states). RFF splits evaluate their cosines with an integer polynomial (range
//! reduction to `[0, π/2]`, Taylor series to `x⁸`, error below `1e-4` including the Q16.16
//! rounding of the constants).
//!
//! # Observations in `f32`
//!
//! [`Policy::act`], [`Policy::act_with`] and [`rollout`] take `f64` observations (the host's
//! and the simulated environments' type). [`Policy::act_f32`], [`Policy::act_with_f32`],
//! [`Policy::leaf_of_f32`] and [`rollout_f32`] take `f32`, for a device whose sensors give
//! `f32` and whose FPU (Cortex-M4F) is single precision or absent (Cortex-M0): nothing on
//! their way to the leaf is `f64` arithmetic. The concrete action's parameters are still
//! `f64` ([`crate::space::Action`]), built without `f64` arithmetic where that is exact.
//!
//! - Under [`Arith::F32`] the `f32` path decides exactly as the `f64` path: the `f64` walk's
//!   first step is rounding each value to `f32`, so `act_with_f32(&[x as f32, …])` and
//!   `act_with(&[x, …])` are the same action, bit for bit, for every observation.
//! - Under [`Arith::Fixed`] the `f64` path rounds each value to Q16.16 once, the `f32` path
//!   rounds it to `f32` first. The two Q16.16 values differ (by one unit, 2⁻¹⁶) only when the
//!   `f32` rounding moves `x` onto a Q16.16 rounding boundary and the tie goes the other way
//!   (a fraction 2^(k−8) of the values in `[2^k, 2^(k+1))` for `k < 7`: about 1 in 500 on
//!   `[0.5, 1)`, fewer closer to zero; none on `[128, 256)`, where the two grids coincide) or
//!   drops a bit that Q16.16 keeps (`|x| ≥ 256`); a decision changes only if such a value sits
//!   on one of the leaf's thresholds or classifier boundaries. The firmware checks its
//!   `f32`-observation rollouts against the host's `f64` ones line for line
//!   (`firmware/README.md`).
//!
//! # Layout of this module
//!
//! - `format`: the wire format's constants (magic, versions, record widths), [`Section`] and
//!   [`DecodeError`], and the fixed-width record accessors shared by the reader and the walk.
//! - `decode`: the reader and validator, hostile bytes to a [`Policy`] ([`Policy::from_bytes`]).
//! - `arith`: [`Arith`] and the private number trait of one evaluation, built on
//!   [`crate::math::Value`] (`f32` or Q16.16), with the fixed-point cosine.
//! - `act`: the walk to a leaf, the concrete action ([`Policy::act`] and its `f32`
//!   observation twin [`Policy::act_f32`]) and the greedy [`rollout`].
//! - `write`: [`write_policy`], the blob of a learned abstraction with axis splits written
//!   without allocation (a device that learned its own policy; the host's export writes the
//!   same bytes).

mod act;
mod arith;
mod decode;
mod format;
#[cfg(test)]
mod tests;
mod write;

pub use crate::rng::FNV_OFFSET;
pub use act::{RolloutReport, RolloutStep, checksum_action, rollout, rollout_f32, rollout_traced};
pub use arith::Arith;
#[cfg(feature = "policy-rff")]
pub use arith::fix_cos;
pub use arith::fix_of_f32;
pub use format::{
    CHECKSUM_VERSION, CLASSIFIER_BYTES, DecodeError, GREEDY_STUCK_ESCAPE, GREEDY_VERSION, MAGIC,
    MAX_DEPTH, MAX_SETTINGS, MIN_VERSION, NODE_BYTES, RFF_BYTES, SPLIT_BYTES, Section, VERSION,
};
pub use write::{BlobHeader, WriteError, write_policy};

use crate::apt::Sampling;
use crate::space::{ActionSpace, MAX_ACTIONS, MAX_PARAMS, MAX_STATE_VARS, StateSpace};
use format::{NodeView, ParamRec, Span, VarRec};

/// A leaf's greedy abstract action: its label and parameter box (see [`Policy::leaf_action`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LeafAction {
    /// The action label.
    pub label: u8,
    /// Number of parameters of the label.
    pub n: u8,
    /// Per parameter: inclusive lower bound.
    pub lo: [f32; MAX_PARAMS],
    /// Per parameter: upper bound, exclusive unless `closed`.
    pub hi: [f32; MAX_PARAMS],
    /// Per parameter: the upper bound is inclusive (it is the parameter's own bound).
    pub closed: [bool; MAX_PARAMS],
}

/// A validated policy blob (see the module documentation for the format and the checks).
#[derive(Clone, Debug)]
pub struct Policy<'a> {
    bytes: &'a [u8],
    version: u16,
    domain: u8,
    settings: Span,
    horizon: u32,
    sampling: Sampling,
    stuck_escape: bool,
    n_vars: u8,
    vars: [VarRec; MAX_STATE_VARS],
    n_labels: u8,
    n_params: [u8; MAX_ACTIONS],
    params: [[ParamRec; MAX_PARAMS]; MAX_ACTIONS],
    nodes: Span,
    splits: Span,
    boxes: Span,
    classifiers: Span,
    cvars: Span,
    cvalues: Span,
    rffs: Span,
    n_leaves: u32,
    depth: u32,
}

impl<'a> Policy<'a> {
    /// The opaque domain tag.
    pub fn domain(&self) -> u8 {
        self.domain
    }
    /// The opaque domain settings bytes.
    pub fn settings(&self) -> &'a [u8] {
        self.bytes
            .get(self.settings.start..self.settings.start + self.settings.len)
            .unwrap_or_default()
    }
    /// The step cap of one episode.
    pub fn horizon(&self) -> u32 {
        self.horizon
    }
    /// How the training drew concrete parameters (what [`rollout`] uses).
    pub fn sampling(&self) -> Sampling {
        self.sampling
    }
    /// Whether a greedy episode escapes a stuck step (format version 4's `greedy` bit 0; false
    /// before version 4): after a step that left the observation unchanged (the same
    /// [`crate::stats::state_key`] of its `f32` values), the next step is one uniformly random
    /// primitive action ([`crate::agent::uniform_action`]) instead of the policy's, as the
    /// learner's evaluation does with [`crate::agent::AgentConfig::stuck_escape`]. [`rollout`]
    /// plays it; [`Policy::act`], which sees one observation, cannot.
    pub fn stuck_escape(&self) -> bool {
        self.stuck_escape
    }
    /// Number of state variables.
    pub fn n_vars(&self) -> usize {
        usize::from(self.n_vars)
    }
    /// The bounds `(low, high)` of state variable `v` as the blob stores them (`None` past
    /// [`Policy::n_vars`]).
    pub fn var_bounds(&self, v: usize) -> Option<(f32, f32)> {
        if v < self.n_vars() {
            self.vars.get(v).map(|r| (r.lo, r.hi))
        } else {
            None
        }
    }
    /// Number of action labels.
    pub fn n_labels(&self) -> usize {
        usize::from(self.n_labels)
    }
    /// Number of SPA-CAT nodes.
    pub fn num_nodes(&self) -> usize {
        self.nodes.len
    }
    /// Number of leaves (abstract states).
    pub fn num_leaves(&self) -> usize {
        self.n_leaves as usize
    }
    /// Number of classifier nodes' (linear) classifiers.
    pub fn num_classifiers(&self) -> usize {
        self.classifiers.len
    }
    /// Number of RFF splits' classifiers (0 in a version 1 blob).
    pub fn num_rff_classifiers(&self) -> usize {
        self.rffs.len
    }
    /// Depth of the deepest leaf (the root is 0).
    pub fn depth(&self) -> usize {
        self.depth as usize
    }
    /// The blob this policy reads, without its checksum trailer (version 3).
    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }
    /// The blob's format version ([`MIN_VERSION`]..=[`VERSION`]; only version
    /// [`CHECKSUM_VERSION`] and later carry a checksum).
    pub fn version(&self) -> u16 {
        self.version
    }

    /// Whether the blob's state and action spaces are those of `state` and `actions` (same
    /// kinds, same bounds rounded to `f32`), i.e. whether the policy fits an environment.
    pub fn matches(&self, state: &StateSpace, actions: &ActionSpace) -> bool {
        state.len() == self.n_vars()
            && state
                .vars()
                .iter()
                .zip(self.vars.iter())
                .all(|(v, r)| v.kind == r.kind && v.low as f32 == r.lo && v.high as f32 == r.hi)
            && actions.len() == self.n_labels()
            && actions.actions().iter().enumerate().all(|(l, spec)| {
                spec.params.len() == self.n_params(l as u8)
                    && spec.params.iter().enumerate().all(|(j, p)| {
                        let r = self.param(l as u8, j);
                        p.kind == r.kind && p.low as f32 == r.lo && p.high as f32 == r.hi
                    })
            })
    }

    /// The greedy abstract action of leaf `leaf` (a node index), `None` if it is not a leaf.
    pub fn leaf_action(&self, leaf: usize) -> Option<LeafAction> {
        let NodeView::Leaf {
            label,
            closed,
            first_value,
        } = self.node_raw(leaf).filter(|_| leaf < self.nodes.len)?
        else {
            return None;
        };
        let k = self.n_params(label).min(MAX_PARAMS);
        let mut out = LeafAction {
            label,
            n: k as u8,
            lo: [0.0; MAX_PARAMS],
            hi: [0.0; MAX_PARAMS],
            closed: [false; MAX_PARAMS],
        };
        for j in 0..k {
            out.lo[j] = self.box_value(first_value.wrapping_add(2 * j as u32));
            out.hi[j] = self.box_value(first_value.wrapping_add(2 * j as u32 + 1));
            out.closed[j] = closed & (1 << j) != 0;
        }
        Some(out)
    }
}
