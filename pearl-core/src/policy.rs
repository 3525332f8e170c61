//! Deployable policies: a validated, zero-copy view of an exported policy blob, and the greedy
//! rollout that the host and the firmware share.
//!
//! A learned PEARL agent acts greedily by walking the SPA-CAT to its abstract state and drawing a
//! concrete action from the arg-max abstract action's parameter box (paper Alg. 1, "act";
//! algorithm.md §2 and §4; reference `Qtable.get_best_action` + `Abstraction.sample_action`).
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
//! following structure, followed (version 3) by a checksum trailer (host side: serde mirror
//! structs; here: a hand-written reader). `u8` and `[u8; N]` are raw bytes, `u16`/`u32` are
//! LEB128 varints, `f32` is 4 bytes little-endian, `Vec<T>` is a varint length then the
//! elements. Multi-byte indices inside records are `[u8; N]` little-endian so that every record
//! has a fixed width.
//!
//! ```text
//! magic:       [u8; 4]  = b"PRLP"
//! version:     u16      = 1, 2 or 3    1: no `rffs` section; 3: `rffs` always, then `crc`
//! domain:      u8                       opaque domain tag (interpreted by envs / host / firmware)
//! settings:    Vec<u8>  (≤ 16)          opaque domain settings
//! horizon:     u32                      step cap of one episode (the agent's `horizon`)
//! sampling:    u8                       0 = uniform draws, 1 = midpoints (the training's rule)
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
//! crc:         [u8; 4]  version 3 only: CRC-32/ISO-HDLC of every byte before it, little-endian
//!                                       ([`crate::checksum`])
//! ```
//!
//! The host writes version 3, with or without RFF splits. This reader also takes the versions
//! written before it, 1 (a policy without RFF splits) and 2 (with them), which have no checksum:
//! they are validated as before, but a flipped bit that leaves them well-formed is not detected
//! (re-export such a policy to get the checksum). A version-3 blob is refused with
//! [`DecodeError::ChecksumMismatch`] before anything else is read from it when its trailer is
//! not the CRC-32 of its bytes; a flipped bit in the version byte itself turns 3 into 1 or 2
//! (the blob then has trailing bytes) or into an unsupported version, so every single flipped bit
//! of a version-3 blob is refused.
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
//! [`Arith::Fixed`] evaluates the same blob in Q16.16 ([`Fix`]): observations, bounds,
//! thresholds and classifier values are converted to [`Fix`] as they are read (the `fixed`
//! crate converts `f32` bit patterns with integer operations only; saturating, NaN → 0), and
//! every comparison, product, sum and midpoint is integer arithmetic, for chips without an FPU.
//! It can choose a different leaf than the `f32` walk only near a threshold or a classifier
//! boundary (reported by the host's comparison over sampled states). RFF splits evaluate their
//! cosines with an integer polynomial (range reduction to `[0, π/2]`, Taylor series to `x⁸`,
//! error below `1e-4` including the Q16.16 rounding of the constants).

use crate::apt::Sampling;
use crate::checksum::{self, CRC_BYTES, TrailerError};
use crate::env::Env;
use crate::math::{self, Fix, Value};
use crate::rng::{Pcg32, fnv1a as fnv};
use crate::space::{
    Action, ActionSpace, MAX_ACTIONS, MAX_PARAMS, MAX_STATE_VARS, ParamKind, StateSpace, VarKind,
};
use crate::svm::MAX_CLASSES;
#[cfg(feature = "policy-rff")]
use crate::svm::MAX_RFF;
use crate::tree::{MAX_AXIS_VARS, MAX_NODES, integer_range};

/// The blob's first four bytes.
pub const MAGIC: [u8; 4] = *b"PRLP";
/// The newest format version this module reads and the host writes (bumped deliberately when
/// the layout changes): version 2 added RFF splits, version 3 the CRC-32 trailer.
pub const VERSION: u16 = 3;
/// The oldest format version this module reads (version 1: no RFF section, no checksum).
pub const MIN_VERSION: u16 = 1;
/// The first format version with the CRC-32 trailer ([`crate::checksum`]).
pub const CHECKSUM_VERSION: u16 = 3;
/// Most bytes of opaque domain settings.
pub const MAX_SETTINGS: usize = 16;
/// Deepest tree accepted (a leaf's depth, the root being 0).
pub const MAX_DEPTH: usize = 255;
/// Size of one node record in bytes.
pub const NODE_BYTES: usize = 8;
/// Size of one split record in bytes.
pub const SPLIT_BYTES: usize = 5;
/// Size of one classifier record in bytes.
pub const CLASSIFIER_BYTES: usize = 10;
/// Size of one RFF classifier record in bytes.
pub const RFF_BYTES: usize = 11;

/// The sections of a blob, for errors.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum Section {
    /// Magic, version, domain, horizon, sampling.
    Header,
    /// The opaque domain settings.
    Settings,
    /// The state variables.
    Vars,
    /// The action labels and their parameters.
    Actions,
    /// The SPA-CAT nodes.
    Nodes,
    /// The axis-split records.
    Splits,
    /// The leaves' parameter boxes.
    Boxes,
    /// The classifier records.
    Classifiers,
    /// The classifiers' feature variables.
    ClassifierVars,
    /// The classifiers' offsets, scales, weights and biases.
    ClassifierValues,
    /// The random-Fourier-feature classifier records (version 2).
    Rff,
    /// The CRC-32 trailer (version 3).
    Checksum,
}

impl core::fmt::Display for Section {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Section::Header => "header",
            Section::Settings => "settings",
            Section::Vars => "state variables",
            Section::Actions => "actions",
            Section::Nodes => "nodes",
            Section::Splits => "splits",
            Section::Boxes => "boxes",
            Section::Classifiers => "classifiers",
            Section::ClassifierVars => "classifier variables",
            Section::ClassifierValues => "classifier values",
            Section::Rff => "RFF classifiers",
            Section::Checksum => "checksum",
        })
    }
}

/// Why a blob was refused by [`Policy::from_bytes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum DecodeError {
    /// The first four bytes are not [`MAGIC`].
    BadMagic,
    /// A format version this build does not read.
    UnsupportedVersion(u16),
    /// The blob ends inside the given section.
    Truncated(Section),
    /// A varint is longer than its type allows or overflows it.
    BadVarint(Section),
    /// Bytes follow the last section.
    TrailingBytes,
    /// A section has more (or, for nodes, vars and actions, fewer) entries than allowed.
    BadLength(Section),
    /// Entry `index` of the section holds an invalid value: an unknown kind or tag, a label or
    /// variable out of range, a non-finite or unordered number, a box outside its bounds.
    BadValue(Section, u32),
    /// Entry `index` of the section refers outside the section it points into.
    BadIndex(Section, u32),
    /// Node `index` breaks the canonical breadth-first tree (a child not after its parent, a
    /// node without a parent, a child range that is not the next one).
    BadTree(u32),
    /// The tree is deeper than [`MAX_DEPTH`].
    TooDeep,
    /// The blob has RFF splits, which this build reads only with pearl-core's `policy-rff`
    /// feature.
    RffNotEnabled,
    /// The CRC-32 trailer (version 3) is not the checksum of the blob's bytes: the blob was
    /// damaged after it was written.
    ChecksumMismatch {
        /// The checksum stored in the blob.
        stored: u32,
        /// The checksum of the blob's bytes.
        computed: u32,
    },
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DecodeError::BadMagic => f.write_str("not a pearl policy (bad magic number)"),
            DecodeError::UnsupportedVersion(v) => {
                write!(
                    f,
                    "policy format version {v} is not supported (this build reads \
                     {MIN_VERSION} to {VERSION})"
                )
            }
            DecodeError::Truncated(s) => write!(f, "the blob ends inside the {s} section"),
            DecodeError::BadVarint(s) => write!(f, "a malformed varint in the {s} section"),
            DecodeError::TrailingBytes => f.write_str("bytes after the last section"),
            DecodeError::BadLength(s) => write!(f, "the {s} section has a bad length"),
            DecodeError::BadValue(s, i) => write!(f, "entry {i} of the {s} section is invalid"),
            DecodeError::BadIndex(s, i) => {
                write!(f, "entry {i} of the {s} section refers out of range")
            }
            DecodeError::BadTree(i) => write!(f, "node {i} breaks the breadth-first tree"),
            DecodeError::TooDeep => write!(f, "the tree is deeper than {MAX_DEPTH}"),
            DecodeError::RffNotEnabled => f.write_str(
                "the policy has RFF splits; this build reads them only with pearl-core's \
                 `policy-rff` feature",
            ),
            DecodeError::ChecksumMismatch { stored, computed } => write!(
                f,
                "checksum mismatch (stored CRC-32 {stored:08x}, the bytes give {computed:08x}): \
                 the policy is damaged; export it again from its run (`pearl export`)"
            ),
        }
    }
}

impl core::error::Error for DecodeError {}

/// Which arithmetic evaluates the policy.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Arith {
    /// `f32`, exactly as the learner's SPA-CAT lookup and APT sampling.
    F32,
    /// Q16.16 fixed point ([`Fix`]), integer operations only.
    Fixed,
}

/// A section's place in the blob: byte offset of the first element and element count.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct Span {
    start: usize,
    len: usize,
}

/// One state variable as the policy stores it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct VarRec {
    kind: VarKind,
    lo: f32,
    hi: f32,
}

/// One action parameter as the policy stores it.
#[derive(Clone, Copy, Debug, PartialEq)]
struct ParamRec {
    kind: ParamKind,
    lo: f32,
    hi: f32,
}

const NO_VAR: VarRec = VarRec {
    kind: VarKind::Continuous,
    lo: 0.0,
    hi: 0.0,
};
const NO_PARAM: ParamRec = ParamRec {
    kind: ParamKind::Real,
    lo: 0.0,
    hi: 0.0,
};

/// A node as read from its record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum NodeView {
    Leaf {
        label: u8,
        closed: u8,
        first_value: u32,
    },
    Axis {
        n: u8,
        first_child: u16,
        first_split: u32,
    },
    Classifier {
        n: u8,
        first_child: u16,
        index: u32,
    },
    #[cfg(feature = "policy-rff")]
    Rff {
        n: u8,
        first_child: u16,
        index: u32,
    },
}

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

// ------------------------------------------------------------------------------ the reader

/// A cursor over postcard bytes; every read is checked.
struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    section: Section,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], DecodeError> {
        let end = self
            .pos
            .checked_add(n)
            .ok_or(DecodeError::Truncated(self.section))?;
        let s = self
            .buf
            .get(self.pos..end)
            .ok_or(DecodeError::Truncated(self.section))?;
        self.pos = end;
        Ok(s)
    }
    fn u8(&mut self) -> Result<u8, DecodeError> {
        let s = self.take(1)?;
        s.first()
            .copied()
            .ok_or(DecodeError::Truncated(self.section))
    }
    fn f32(&mut self) -> Result<f32, DecodeError> {
        let s = self.take(4)?;
        Ok(f32_at(s, 0))
    }
    /// An unsigned LEB128 varint of at most `max_bytes` bytes whose value fits `limit`
    /// (postcard: 3 bytes for `u16`, 5 for `u32`, 10 for `usize` lengths on 64-bit hosts).
    fn varint(&mut self, max_bytes: u32, limit: u64) -> Result<u64, DecodeError> {
        let mut value = 0u64;
        for i in 0..max_bytes {
            let b = self.u8()?;
            let bits = u64::from(b & 0x7f);
            let shift = 7 * i;
            if shift >= 64 || (shift > 0 && bits > (u64::MAX >> shift)) {
                return Err(DecodeError::BadVarint(self.section));
            }
            value |= bits << shift;
            if b & 0x80 == 0 {
                return if value <= limit {
                    Ok(value)
                } else {
                    Err(DecodeError::BadVarint(self.section))
                };
            }
        }
        Err(DecodeError::BadVarint(self.section))
    }
    fn u16(&mut self) -> Result<u16, DecodeError> {
        self.varint(3, u64::from(u16::MAX)).map(|v| v as u16)
    }
    fn u32(&mut self) -> Result<u32, DecodeError> {
        self.varint(5, u64::from(u32::MAX)).map(|v| v as u32)
    }
    /// A sequence length, at most `max`.
    fn len(&mut self, max: usize) -> Result<usize, DecodeError> {
        let v = self.varint(10, u64::MAX)?;
        if v > max as u64 {
            return Err(DecodeError::BadLength(self.section));
        }
        Ok(v as usize)
    }
    /// A sequence of `len` fixed-width records: skips it and returns its span.
    fn records(&mut self, max: usize, width: usize) -> Result<Span, DecodeError> {
        let len = self.len(max)?;
        let start = self.pos;
        let bytes = len
            .checked_mul(width)
            .ok_or(DecodeError::Truncated(self.section))?;
        self.take(bytes)?;
        Ok(Span { start, len })
    }
}

/// The `f32` at byte `at` of `s` (little-endian); NaN when out of range (never happens on a
/// validated blob, and NaN fails every comparison the callers make).
#[inline]
fn f32_at(s: &[u8], at: usize) -> f32 {
    match s.get(at..at.wrapping_add(4)) {
        Some(&[a, b, c, d]) => f32::from_le_bytes([a, b, c, d]),
        _ => f32::NAN,
    }
}

#[inline]
fn u16_at(s: &[u8], at: usize) -> u16 {
    match s.get(at..at.wrapping_add(2)) {
        Some(&[a, b]) => u16::from_le_bytes([a, b]),
        _ => 0,
    }
}

#[inline]
fn u32_at(s: &[u8], at: usize) -> u32 {
    match s.get(at..at.wrapping_add(4)) {
        Some(&[a, b, c, d]) => u32::from_le_bytes([a, b, c, d]),
        _ => 0,
    }
}

fn var_kind(k: u8) -> Option<VarKind> {
    match k {
        0 => Some(VarKind::Continuous),
        1 => Some(VarKind::Integer),
        2 => Some(VarKind::Flag),
        _ => None,
    }
}

fn param_kind(k: u8) -> Option<ParamKind> {
    match k {
        0 => Some(ParamKind::Real),
        1 => Some(ParamKind::Integer),
        _ => None,
    }
}

fn ordered(lo: f32, hi: f32) -> bool {
    lo.is_finite() && hi.is_finite() && lo <= hi
}

/// `index` as the `u32` of an error.
fn ix(index: usize) -> u32 {
    u32::try_from(index).unwrap_or(u32::MAX)
}

/// Node `i`, a classifier split (linear or RFF) with `c` children, names record `index` of a
/// section of `len` records, whose class count (`classes(index)`) is `c`, in 2..=[`MAX_CLASSES`].
fn check_classifier_node(
    i: usize,
    c: u8,
    index: u32,
    len: usize,
    classes: impl Fn(u32) -> u8,
) -> Result<(), DecodeError> {
    if !(2..=MAX_CLASSES).contains(&usize::from(c)) {
        return Err(DecodeError::BadValue(Section::Nodes, ix(i)));
    }
    if index as usize >= len {
        return Err(DecodeError::BadIndex(Section::Nodes, ix(i)));
    }
    if classes(index) != c {
        return Err(DecodeError::BadValue(Section::Nodes, ix(i)));
    }
    Ok(())
}

// ------------------------------------------------------------------------------ decoding

impl<'a> Policy<'a> {
    /// Validates `bytes` as a policy blob (module documentation: format and checks) and returns
    /// a view that reads it in place.
    ///
    /// # Errors
    /// A [`DecodeError`] naming the first defect found; never panics, and runs in time linear
    /// in the blob's length.
    pub fn from_bytes(bytes: &'a [u8]) -> Result<Policy<'a>, DecodeError> {
        let mut r = Reader {
            buf: bytes,
            pos: 0,
            section: Section::Header,
        };
        if r.take(4).map_err(|_| DecodeError::BadMagic)? != MAGIC {
            return Err(DecodeError::BadMagic);
        }
        let version = r.u16()?;
        if !(MIN_VERSION..=VERSION).contains(&version) {
            return Err(DecodeError::UnsupportedVersion(version));
        }
        // Version 3: the trailer first, then the rest is read from the bytes before it.
        let bytes = if version >= CHECKSUM_VERSION {
            r.section = Section::Checksum;
            if bytes.len() < r.pos + CRC_BYTES {
                return Err(DecodeError::Truncated(Section::Checksum));
            }
            checksum::verify(bytes).map_err(|e| match e {
                TrailerError::Missing => DecodeError::Truncated(Section::Checksum),
                TrailerError::Mismatch { stored, computed } => {
                    DecodeError::ChecksumMismatch { stored, computed }
                }
            })?
        } else {
            bytes
        };
        r.buf = bytes;
        r.section = Section::Header;
        let domain = r.u8()?;
        r.section = Section::Settings;
        let settings = r.records(MAX_SETTINGS, 1)?;
        r.section = Section::Header;
        let horizon = r.u32()?;
        let sampling = match r.u8()? {
            0 => Sampling::Uniform,
            1 => Sampling::Midpoint,
            _ => return Err(DecodeError::BadValue(Section::Header, 0)),
        };

        // State space.
        r.section = Section::Vars;
        let n_vars = r.len(MAX_STATE_VARS)?;
        if n_vars == 0 {
            return Err(DecodeError::BadLength(Section::Vars));
        }
        let mut vars = [NO_VAR; MAX_STATE_VARS];
        for (i, v) in vars.iter_mut().enumerate().take(n_vars) {
            let kind = var_kind(r.u8()?).ok_or(DecodeError::BadValue(Section::Vars, ix(i)))?;
            let lo = r.f32()?;
            let hi = r.f32()?;
            if !ordered(lo, hi) {
                return Err(DecodeError::BadValue(Section::Vars, ix(i)));
            }
            *v = VarRec { kind, lo, hi };
        }

        // Action space.
        r.section = Section::Actions;
        let n_labels = r.len(MAX_ACTIONS)?;
        if n_labels == 0 {
            return Err(DecodeError::BadLength(Section::Actions));
        }
        let mut n_params = [0u8; MAX_ACTIONS];
        let mut params = [[NO_PARAM; MAX_PARAMS]; MAX_ACTIONS];
        for l in 0..n_labels {
            let k = r.len(MAX_PARAMS)?;
            if let Some(np) = n_params.get_mut(l) {
                *np = k as u8;
            }
            for j in 0..k {
                let kind =
                    param_kind(r.u8()?).ok_or(DecodeError::BadValue(Section::Actions, ix(l)))?;
                let lo = r.f32()?;
                let hi = r.f32()?;
                if !ordered(lo, hi) {
                    return Err(DecodeError::BadValue(Section::Actions, ix(l)));
                }
                if let Some(p) = params.get_mut(l).and_then(|p| p.get_mut(j)) {
                    *p = ParamRec { kind, lo, hi };
                }
            }
        }

        // Arenas: record spans first, contents checked below.
        r.section = Section::Nodes;
        let nodes = r.records(MAX_NODES, NODE_BYTES)?;
        if nodes.len == 0 {
            return Err(DecodeError::BadLength(Section::Nodes));
        }
        r.section = Section::Splits;
        let splits = r.records(u32::MAX as usize, SPLIT_BYTES)?;
        r.section = Section::Boxes;
        let boxes = r.records(u32::MAX as usize, 4)?;
        r.section = Section::Classifiers;
        let classifiers = r.records(u32::MAX as usize, CLASSIFIER_BYTES)?;
        r.section = Section::ClassifierVars;
        let cvars = r.records(u32::MAX as usize, 1)?;
        r.section = Section::ClassifierValues;
        let cvalues = r.records(u32::MAX as usize, 4)?;
        let rffs = if version >= 2 {
            r.section = Section::Rff;
            r.records(u32::MAX as usize, RFF_BYTES)?
        } else {
            Span::default()
        };
        #[cfg(not(feature = "policy-rff"))]
        if rffs.len > 0 {
            return Err(DecodeError::RffNotEnabled);
        }
        if r.pos != bytes.len() {
            return Err(DecodeError::TrailingBytes);
        }

        let mut p = Policy {
            bytes,
            version,
            domain,
            settings,
            horizon,
            sampling,
            n_vars: n_vars as u8,
            vars,
            n_labels: n_labels as u8,
            n_params,
            params,
            nodes,
            splits,
            boxes,
            classifiers,
            cvars,
            cvalues,
            rffs,
            n_leaves: 0,
            depth: 0,
        };
        p.check_values()?;
        p.check_classifiers()?;
        p.check_tree()?;
        Ok(p)
    }

    /// Every split threshold and box value finite; boxes ordered and inside their label's
    /// bounds; cvalues finite.
    fn check_values(&self) -> Result<(), DecodeError> {
        for i in 0..self.splits.len {
            let at = self.splits.start + i * SPLIT_BYTES;
            let var = self.bytes.get(at).copied().unwrap_or(u8::MAX);
            if var >= self.n_vars || !f32_at(self.bytes, at + 1).is_finite() {
                return Err(DecodeError::BadValue(Section::Splits, ix(i)));
            }
        }
        for i in 0..self.boxes.len {
            if !self.box_value(i as u32).is_finite() {
                return Err(DecodeError::BadValue(Section::Boxes, ix(i)));
            }
        }
        for i in 0..self.cvalues.len {
            if !self.cvalue(i as u32).is_finite() {
                return Err(DecodeError::BadValue(Section::ClassifierValues, ix(i)));
            }
        }
        for i in 0..self.cvars.len {
            let v = self
                .bytes
                .get(self.cvars.start + i)
                .copied()
                .unwrap_or(u8::MAX);
            if v >= self.n_vars {
                return Err(DecodeError::BadValue(Section::ClassifierVars, ix(i)));
            }
        }
        Ok(())
    }

    /// Every classifier's features and classes in range, and its value ranges inside the
    /// sections.
    fn check_classifiers(&self) -> Result<(), DecodeError> {
        for i in 0..self.classifiers.len {
            let (nf, nc, v0, c0) = self.classifier_rec(i as u32);
            if usize::from(nf) > MAX_STATE_VARS || !(2..=MAX_CLASSES).contains(&usize::from(nc)) {
                return Err(DecodeError::BadValue(Section::Classifiers, ix(i)));
            }
            let nf = u64::from(nf);
            let nc = u64::from(nc);
            let need = 2 * nf + nc * nf + nc;
            if u64::from(v0) + nf > self.cvars.len as u64
                || u64::from(c0) + need > self.cvalues.len as u64
            {
                return Err(DecodeError::BadIndex(Section::Classifiers, ix(i)));
            }
        }
        #[cfg(feature = "policy-rff")]
        for i in 0..self.rffs.len {
            let (nf, d, nc, v0, c0) = self.rff_rec(i as u32);
            if usize::from(nf) > MAX_STATE_VARS
                || !(1..=MAX_RFF).contains(&usize::from(d))
                || !(2..=MAX_CLASSES).contains(&usize::from(nc))
            {
                return Err(DecodeError::BadValue(Section::Rff, ix(i)));
            }
            let (nf, d, nc) = (u64::from(nf), u64::from(d), u64::from(nc));
            let need = 2 * nf + d * nf + d + 1 + nc * d + nc;
            if u64::from(v0) + nf > self.cvars.len as u64
                || u64::from(c0) + need > self.cvalues.len as u64
            {
                return Err(DecodeError::BadIndex(Section::Rff, ix(i)));
            }
        }
        Ok(())
    }

    /// The canonical breadth-first tree (module documentation) and each node's own fields.
    fn check_tree(&mut self) -> Result<(), DecodeError> {
        let n = self.nodes.len;
        // The next unassigned child index; the end of the current depth level.
        let mut expected = 1usize;
        let mut level_end = 1usize;
        let mut depth = 0usize;
        let mut leaves = 0u32;
        for i in 0..n {
            if i >= 1 && i >= expected {
                // Nobody's child.
                return Err(DecodeError::BadTree(ix(i)));
            }
            if i == level_end {
                depth += 1;
                level_end = expected;
                if depth > MAX_DEPTH {
                    return Err(DecodeError::TooDeep);
                }
            }
            let node = self
                .node_raw(i)
                .ok_or(DecodeError::BadValue(Section::Nodes, ix(i)))?;
            let children = match node {
                NodeView::Leaf {
                    label,
                    closed,
                    first_value,
                } => {
                    self.check_leaf(i, label, closed, first_value)?;
                    leaves += 1;
                    None
                }
                NodeView::Axis {
                    n: m,
                    first_child,
                    first_split,
                } => {
                    if m == 0 || usize::from(m) > MAX_AXIS_VARS {
                        return Err(DecodeError::BadValue(Section::Nodes, ix(i)));
                    }
                    if u64::from(first_split) + u64::from(m) > self.splits.len as u64 {
                        return Err(DecodeError::BadIndex(Section::Nodes, ix(i)));
                    }
                    Some((first_child, 1usize << m))
                }
                NodeView::Classifier {
                    n: c,
                    first_child,
                    index,
                } => {
                    check_classifier_node(i, c, index, self.classifiers.len, |k| {
                        self.classifier_rec(k).1
                    })?;
                    Some((first_child, usize::from(c)))
                }
                #[cfg(feature = "policy-rff")]
                NodeView::Rff {
                    n: c,
                    first_child,
                    index,
                } => {
                    check_classifier_node(i, c, index, self.rffs.len, |k| self.rff_rec(k).2)?;
                    Some((first_child, usize::from(c)))
                }
            };
            if let Some((first, count)) = children {
                let first = usize::from(first);
                if first != expected || first <= i || first + count > n {
                    return Err(DecodeError::BadTree(ix(i)));
                }
                expected = first + count;
            }
        }
        if expected != n {
            return Err(DecodeError::BadTree(ix(expected)));
        }
        self.n_leaves = leaves;
        self.depth = depth as u32;
        Ok(())
    }

    fn check_leaf(&self, i: usize, label: u8, closed: u8, first: u32) -> Result<(), DecodeError> {
        if label >= self.n_labels {
            return Err(DecodeError::BadValue(Section::Nodes, ix(i)));
        }
        let k = self.n_params(label);
        if u32::from(closed) >> k != 0 {
            return Err(DecodeError::BadValue(Section::Nodes, ix(i)));
        }
        if u64::from(first) + 2 * (k as u64) > self.boxes.len as u64 {
            return Err(DecodeError::BadIndex(Section::Nodes, ix(i)));
        }
        for j in 0..k {
            let lo = self.box_value(first + 2 * j as u32);
            let hi = self.box_value(first + 2 * j as u32 + 1);
            let p = self.param(label, j);
            if !(ordered(lo, hi) && lo >= p.lo && hi <= p.hi) {
                return Err(DecodeError::BadValue(Section::Boxes, first + 2 * j as u32));
            }
        }
        Ok(())
    }

    // -------------------------------------------------------------------- record access

    fn node_raw(&self, i: usize) -> Option<NodeView> {
        let at = self.nodes.start.checked_add(i.checked_mul(NODE_BYTES)?)?;
        let rec = self.bytes.get(at..at.checked_add(NODE_BYTES)?)?;
        let (tag, n) = (*rec.first()?, *rec.get(1)?);
        let a = u16_at(rec, 2);
        let b = u32_at(rec, 4);
        match tag {
            0 if rec.get(3) == Some(&0) => Some(NodeView::Leaf {
                label: n,
                closed: *rec.get(2)?,
                first_value: b,
            }),
            1 => Some(NodeView::Axis {
                n,
                first_child: a,
                first_split: b,
            }),
            2 => Some(NodeView::Classifier {
                n,
                first_child: a,
                index: b,
            }),
            #[cfg(feature = "policy-rff")]
            3 => Some(NodeView::Rff {
                n,
                first_child: a,
                index: b,
            }),
            _ => None,
        }
    }

    // Accessors of validated records. The offsets wrap instead of overflowing so that even a
    // (never produced) out-of-range index reads NaN / 0 instead of panicking.

    fn split(&self, i: u32) -> (u8, f32) {
        let at = self
            .splits
            .start
            .wrapping_add((i as usize).wrapping_mul(SPLIT_BYTES));
        (
            self.bytes.get(at).copied().unwrap_or(0),
            f32_at(self.bytes, at.wrapping_add(1)),
        )
    }

    fn box_value(&self, i: u32) -> f32 {
        f32_at(
            self.bytes,
            self.boxes.start.wrapping_add((i as usize).wrapping_mul(4)),
        )
    }

    fn cvalue(&self, i: u32) -> f32 {
        f32_at(
            self.bytes,
            self.cvalues
                .start
                .wrapping_add((i as usize).wrapping_mul(4)),
        )
    }

    fn cvar(&self, i: u32) -> usize {
        usize::from(
            self.bytes
                .get(self.cvars.start.wrapping_add(i as usize))
                .copied()
                .unwrap_or(0),
        )
    }

    /// (n_features, n_classes, first var, first value) of classifier `i`.
    fn classifier_rec(&self, i: u32) -> (u8, u8, u32, u32) {
        let at = self
            .classifiers
            .start
            .wrapping_add((i as usize).wrapping_mul(CLASSIFIER_BYTES));
        (
            self.bytes.get(at).copied().unwrap_or(0),
            self.bytes.get(at.wrapping_add(1)).copied().unwrap_or(0),
            u32_at(self.bytes, at.wrapping_add(2)),
            u32_at(self.bytes, at.wrapping_add(6)),
        )
    }

    /// (n_features, n_components, n_classes, first var, first value) of RFF classifier `i`.
    #[cfg(feature = "policy-rff")]
    fn rff_rec(&self, i: u32) -> (u8, u8, u8, u32, u32) {
        let at = self
            .rffs
            .start
            .wrapping_add((i as usize).wrapping_mul(RFF_BYTES));
        (
            self.bytes.get(at).copied().unwrap_or(0),
            self.bytes.get(at.wrapping_add(1)).copied().unwrap_or(0),
            self.bytes.get(at.wrapping_add(2)).copied().unwrap_or(0),
            u32_at(self.bytes, at.wrapping_add(3)),
            u32_at(self.bytes, at.wrapping_add(7)),
        )
    }

    fn n_params(&self, label: u8) -> usize {
        usize::from(self.n_params.get(usize::from(label)).copied().unwrap_or(0))
    }

    fn param(&self, label: u8, j: usize) -> ParamRec {
        self.params
            .get(usize::from(label))
            .and_then(|p| p.get(j))
            .copied()
            .unwrap_or(NO_PARAM)
    }

    // -------------------------------------------------------------------- accessors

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
    /// Number of state variables.
    pub fn n_vars(&self) -> usize {
        usize::from(self.n_vars)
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

    // -------------------------------------------------------------------- inference

    /// The leaf (node index) of observation `obs` under arithmetic `arith`.
    ///
    /// As [`crate::tree::SpaCat::lookup`] on the agent's path: each value is rounded to `f32`
    /// (or converted to [`Fix`]), clamped to its variable's bounds (NaN to the lower bound, a
    /// missing value reads as the lower bound), then the tree is walked from the root.
    pub fn leaf_of(&self, obs: &[f64], arith: Arith) -> usize {
        match arith {
            Arith::F32 => self.walk::<f32>(obs),
            Arith::Fixed => self.walk::<Fix>(obs),
        }
    }

    fn walk<T: Num>(&self, obs: &[f64]) -> usize {
        let mut x = [T::ZERO; MAX_STATE_VARS];
        for (v, (xv, var)) in x.iter_mut().zip(self.vars.iter()).enumerate() {
            if v >= self.n_vars() {
                break;
            }
            let lo = T::of_f32(var.lo);
            let hi = T::of_f32(var.hi);
            *xv = match obs.get(v) {
                Some(&o) => T::clamp(T::of_obs(o), lo, hi),
                None => lo,
            };
        }
        let mut id = 0usize;
        // At most depth + 1 nodes are visited; the bound only guards the unreachable.
        for _ in 0..=self.depth {
            let next = match self.node_raw(id) {
                Some(NodeView::Axis {
                    n,
                    first_child,
                    first_split,
                }) => {
                    let mut c = 0usize;
                    for i in 0..u32::from(n).min(MAX_AXIS_VARS as u32) {
                        let (var, t) = self.split(first_split.wrapping_add(i));
                        let xv = x.get(usize::from(var)).copied().unwrap_or(T::ZERO);
                        if xv >= T::of_f32(t) {
                            c |= 1 << i;
                        }
                    }
                    usize::from(first_child) + c
                }
                Some(NodeView::Classifier {
                    n,
                    first_child,
                    index,
                }) => {
                    let c = self.predict::<T>(index, &x);
                    usize::from(first_child) + c.min(usize::from(n).saturating_sub(1))
                }
                #[cfg(feature = "policy-rff")]
                Some(NodeView::Rff {
                    n,
                    first_child,
                    index,
                }) => {
                    let c = self.predict_rff::<T>(index, &x);
                    usize::from(first_child) + c.min(usize::from(n).saturating_sub(1))
                }
                _ => break,
            };
            if next <= id || next >= self.nodes.len {
                break;
            }
            id = next;
        }
        id
    }

    /// [`crate::svm::LinearClassifier::predict`] on the compact record, in `T`: features
    /// `(s[var_j] − offset_j)·scale_j`, scores `b_c + Σ_j w_cj·x_j` summed in `j` order, the
    /// first strict maximum.
    fn predict<T: Num>(&self, index: u32, s: &[T; MAX_STATE_VARS]) -> usize {
        let (nf, nc, v0, c0) = self.classifier_rec(index);
        let x = self.normalised::<T>(nf, v0, c0, s);
        let w0 = c0.wrapping_add(2 * u32::from(nf));
        let b0 = w0.wrapping_add(u32::from(nc) * u32::from(nf));
        self.best_class(nc, w0, b0, &x[..usize::from(nf).min(MAX_STATE_VARS)])
    }

    /// The normalised features `(s[var_j] − offset_j)·scale_j`, `j < nf`, of a classifier whose
    /// variables start at `v0` in `cvars` and whose offsets and scales start at `c0` in
    /// `cvalues` (the layout shared by linear and RFF records).
    fn normalised<T: Num>(
        &self,
        nf: u8,
        v0: u32,
        c0: u32,
        s: &[T; MAX_STATE_VARS],
    ) -> [T; MAX_STATE_VARS] {
        let nf32 = u32::from(nf);
        let mut x = [T::ZERO; MAX_STATE_VARS];
        for (j, xj) in x.iter_mut().enumerate().take(usize::from(nf)) {
            let v = s
                .get(self.cvar(v0.wrapping_add(j as u32)))
                .copied()
                .unwrap_or(T::ZERO);
            let off = T::of_f32(self.cvalue(c0.wrapping_add(j as u32)));
            let scale = T::of_f32(self.cvalue(c0.wrapping_add(nf32).wrapping_add(j as u32)));
            *xj = T::mul(T::sub(v, off), scale);
        }
        x
    }

    /// The first strict maximum over classes `c < nc` of `b_c + Σ_j w_cj·f_j` (summed in `j`
    /// order), with the weights row-major from `w0` (`f.len()` per class) and the biases from
    /// `b0` in `cvalues`.
    fn best_class<T: Num>(&self, nc: u8, w0: u32, b0: u32, f: &[T]) -> usize {
        let width = f.len() as u32;
        let mut best = 0usize;
        let mut best_score = T::LOWEST;
        for c in 0..u32::from(nc) {
            let mut score = T::of_f32(self.cvalue(b0.wrapping_add(c)));
            for (j, &fj) in f.iter().enumerate() {
                let w = T::of_f32(
                    self.cvalue(
                        w0.wrapping_add(c.wrapping_mul(width))
                            .wrapping_add(j as u32),
                    ),
                );
                score = T::add(score, T::mul(w, fj));
            }
            if score > best_score {
                best_score = score;
                best = c as usize;
            }
        }
        best
    }

    /// [`crate::svm::RffClassifier::predict`] on the compact record, in `T`: features
    /// `x_j = (s[var_j] − offset_j)·scale_j`, random features
    /// `z_k = amplitude · cos(phase_k + Σ_j projection_kj·x_j)` (sums in index order), scores
    /// `b_c + Σ_k w_ck·z_k`, the first strict maximum.
    #[cfg(feature = "policy-rff")]
    fn predict_rff<T: Num>(&self, index: u32, s: &[T; MAX_STATE_VARS]) -> usize {
        let (nf, d, nc, v0, c0) = self.rff_rec(index);
        let (nf32, d32) = (u32::from(nf), u32::from(d));
        let x = self.normalised::<T>(nf, v0, c0, s);
        let proj0 = c0.wrapping_add(2 * nf32);
        let phase0 = proj0.wrapping_add(d32.wrapping_mul(nf32));
        let amp_at = phase0.wrapping_add(d32);
        let amp = T::of_f32(self.cvalue(amp_at));
        let w0 = amp_at.wrapping_add(1);
        let b0 = w0.wrapping_add(u32::from(nc).wrapping_mul(d32));
        let mut z = [T::ZERO; MAX_RFF];
        for (k, zk) in z.iter_mut().enumerate().take(usize::from(d)) {
            let k = k as u32;
            let mut arg = T::of_f32(self.cvalue(phase0.wrapping_add(k)));
            for (j, &xj) in x.iter().enumerate().take(usize::from(nf)) {
                let w = T::of_f32(
                    self.cvalue(
                        proj0
                            .wrapping_add(k.wrapping_mul(nf32))
                            .wrapping_add(j as u32),
                    ),
                );
                arg = T::add(arg, T::mul(w, xj));
            }
            *zk = T::mul(amp, T::cos(arg));
        }
        self.best_class(nc, w0, b0, &z[..usize::from(d).min(MAX_RFF)])
    }

    /// The concrete action for `obs`: the midpoint of its leaf's greedy abstract action (reals
    /// `(lo + hi)/2`, integers the lower middle integer), in `f32` arithmetic. Deterministic.
    pub fn act(&self, obs: &[f64]) -> Action {
        self.act_with(obs, Arith::F32, Sampling::Midpoint, None)
    }

    /// The concrete action for `obs` under `arith` and `sampling`: [`Sampling::Midpoint`] as
    /// [`Policy::act`]; [`Sampling::Uniform`] draws from `rng` exactly as
    /// [`crate::apt::AptForest::sample`] does (reals uniform in `[lo, hi)`, integers uniform over
    /// the box's integers; without an `rng` the midpoint is used).
    pub fn act_with(
        &self,
        obs: &[f64],
        arith: Arith,
        sampling: Sampling,
        rng: Option<&mut Pcg32>,
    ) -> Action {
        let leaf = self.leaf_of(obs, arith);
        match arith {
            Arith::F32 => self.leaf_concrete::<f32>(leaf, sampling, rng),
            Arith::Fixed => self.leaf_concrete::<Fix>(leaf, sampling, rng),
        }
    }

    fn leaf_concrete<T: Num>(
        &self,
        leaf: usize,
        sampling: Sampling,
        mut rng: Option<&mut Pcg32>,
    ) -> Action {
        let Some(b) = self.leaf_action(leaf) else {
            return Action::new(0);
        };
        let mut out = Action::new(b.label);
        for j in 0..usize::from(b.n).min(MAX_PARAMS) {
            let lo = T::of_f32(b.lo[j]);
            let hi = T::of_f32(b.hi[j]);
            let integer = self.param(b.label, j).kind == ParamKind::Integer;
            out.params[j] = match (integer, rng.as_deref_mut()) {
                (true, r) => {
                    let (first, last) = T::integers(lo, hi, b.closed[j]);
                    match (sampling, r) {
                        (Sampling::Uniform, Some(r)) => {
                            let count = last
                                .saturating_sub(first)
                                .saturating_add(1)
                                .clamp(1, 1 << 31);
                            (first + i64::from(r.below(count as u32))) as f64
                        }
                        _ => first.saturating_add(last).div_euclid(2) as f64,
                    }
                }
                (false, Some(r)) if sampling == Sampling::Uniform => T::uniform(lo, hi, r),
                (false, _) => T::midpoint(lo, hi),
            };
        }
        out
    }
}

// ------------------------------------------------------------------------------ arithmetic

/// The operations of one policy evaluation, in `f32` (the learner's exact arithmetic) or in
/// Q16.16 (integer only).
trait Num: Copy + PartialOrd {
    const ZERO: Self;
    /// Below every score a classifier can produce (NaN and this value never win).
    const LOWEST: Self;
    fn of_f32(x: f32) -> Self;
    fn of_obs(x: f64) -> Self;
    fn clamp(x: Self, lo: Self, hi: Self) -> Self;
    fn add(a: Self, b: Self) -> Self;
    fn sub(a: Self, b: Self) -> Self;
    fn mul(a: Self, b: Self) -> Self;
    #[cfg(feature = "policy-rff")]
    fn cos(x: Self) -> Self;
    fn midpoint(lo: Self, hi: Self) -> f64;
    fn uniform(lo: Self, hi: Self, rng: &mut Pcg32) -> f64;
    fn integers(lo: Self, hi: Self, closed: bool) -> (i64, i64);
}

impl Num for f32 {
    const ZERO: Self = 0.0;
    const LOWEST: Self = f32::NEG_INFINITY;
    #[inline]
    fn of_f32(x: f32) -> Self {
        x
    }
    #[inline]
    fn of_obs(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn clamp(x: Self, lo: Self, hi: Self) -> Self {
        math::clampf(x, lo, hi)
    }
    #[inline]
    fn add(a: Self, b: Self) -> Self {
        a + b
    }
    #[inline]
    fn sub(a: Self, b: Self) -> Self {
        a - b
    }
    #[inline]
    fn mul(a: Self, b: Self) -> Self {
        a * b
    }
    #[cfg(feature = "policy-rff")]
    #[inline]
    fn cos(x: Self) -> Self {
        math::cosf(x)
    }
    #[inline]
    fn midpoint(lo: Self, hi: Self) -> f64 {
        (f64::from(lo) + f64::from(hi)) * 0.5
    }
    #[inline]
    fn uniform(lo: Self, hi: Self, rng: &mut Pcg32) -> f64 {
        rng.uniform(f64::from(lo), f64::from(hi))
    }
    #[inline]
    fn integers(lo: Self, hi: Self, closed: bool) -> (i64, i64) {
        integer_range(lo, hi, closed)
    }
}

impl Num for Fix {
    const ZERO: Self = Fix::ZERO;
    const LOWEST: Self = Fix::MIN;
    #[inline]
    fn of_f32(x: f32) -> Self {
        <Fix as Value>::from_f32(x)
    }
    #[inline]
    fn of_obs(x: f64) -> Self {
        <Fix as Value>::from_f64(x)
    }
    #[inline]
    fn clamp(x: Self, lo: Self, hi: Self) -> Self {
        if x >= hi {
            hi
        } else if x >= lo {
            x
        } else {
            lo
        }
    }
    #[inline]
    fn add(a: Self, b: Self) -> Self {
        a.saturating_add(b)
    }
    #[inline]
    fn sub(a: Self, b: Self) -> Self {
        a.saturating_sub(b)
    }
    #[inline]
    fn mul(a: Self, b: Self) -> Self {
        a.saturating_mul(b)
    }
    #[cfg(feature = "policy-rff")]
    #[inline]
    fn cos(x: Self) -> Self {
        fix_cos(x)
    }
    /// `⌊(lo + hi)/2⌋` in Q16.16 bits (no overflow in `i64`).
    #[inline]
    fn midpoint(lo: Self, hi: Self) -> f64 {
        let bits = (i64::from(lo.to_bits()) + i64::from(hi.to_bits())) >> 1;
        fix_bits_to_f64(bits)
    }
    /// `lo + (hi − lo)·u` with `u` the top 16 bits of one draw as a Q0.16 fraction; `lo` when
    /// the result is not below `hi` (as [`Pcg32::uniform`]).
    #[inline]
    fn uniform(lo: Self, hi: Self, rng: &mut Pcg32) -> f64 {
        let u = i64::from(rng.next_u32() >> 16);
        let lo_b = i64::from(lo.to_bits());
        let hi_b = i64::from(hi.to_bits());
        let x = lo_b + (((hi_b - lo_b) * u) >> 16);
        fix_bits_to_f64(if x < hi_b { x } else { lo_b })
    }
    #[inline]
    fn integers(lo: Self, hi: Self, closed: bool) -> (i64, i64) {
        let lo_b = i64::from(lo.to_bits());
        let hi_b = i64::from(hi.to_bits());
        let first = (lo_b + 0xffff) >> 16;
        let last = if closed {
            hi_b >> 16
        } else {
            ((hi_b + 0xffff) >> 16) - 1
        };
        (first, last)
    }
}

/// `cos(x)` in Q16.16 with integer operations only: `x` reduced modulo 2π to `[0, π]` (cos is
/// even and 2π-periodic), folded to `y ∈ [0, π/2]` (`cos(π − y) = −cos(y)`), then the Taylor
/// series to `y⁸` in Horner form (truncation error below `2.5e-6` at `π/2`).
/// (Feature `policy-rff`.)
#[cfg(feature = "policy-rff")]
#[inline]
pub fn fix_cos(x: Fix) -> Fix {
    const ONE: i64 = 1 << 16;
    // round(2π·2¹⁶), round(π·2¹⁶), round(π/2·2¹⁶).
    const TWO_PI: i64 = 411_775;
    const PI: i64 = 205_887;
    const HALF_PI: i64 = 102_944;
    let mut t = i64::from(x.to_bits()).rem_euclid(TWO_PI);
    if t > PI {
        t = TWO_PI - t;
    }
    let (y, negative) = if t > HALF_PI {
        (PI - t, true)
    } else {
        (t, false)
    };
    let y2 = (y * y) >> 16;
    let mut r = ONE - y2 / 56;
    r = ONE - ((y2 * r) >> 16) / 30;
    r = ONE - ((y2 * r) >> 16) / 12;
    r = ONE - ((y2 * r) >> 16) / 2;
    let r = if negative { -r } else { r };
    // |r| ≤ 1 + 2⁻¹⁶: always in range.
    Fix::from_bits(r.clamp(-ONE, ONE) as i32)
}

/// A Q16.16 bit pattern (widened to `i64`) as `f64`: exact, integer conversion and one scaling
/// by a power of two.
#[inline]
fn fix_bits_to_f64(bits: i64) -> f64 {
    bits as f64 * (1.0 / 65_536.0)
}

// ------------------------------------------------------------------------------ rollout

/// What [`rollout`] measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RolloutReport {
    /// Episodes run.
    pub episodes: u32,
    /// Episodes that reached the goal.
    pub successes: u32,
    /// Primitive steps over all episodes.
    pub steps: u64,
    /// FNV-1a (64-bit) over every action taken: its label byte, then the little-endian `f64`
    /// bits of each of the label's parameters.
    pub checksum: u64,
}

impl core::fmt::Display for RolloutReport {
    /// The one-line form the host and the firmware both print, e.g.
    /// `episodes=100 successes=87 success_rate=0.870 steps=20512 checksum=0123456789abcdef`
    /// (the rate is rounded down to 3 decimals with integer arithmetic).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let permille = u64::from(self.successes) * 1000 / u64::from(self.episodes.max(1));
        write!(
            f,
            "episodes={} successes={} success_rate={}.{:03} steps={} checksum={:016x}",
            self.episodes,
            self.successes,
            permille / 1000,
            permille % 1000,
            self.steps,
            self.checksum
        )
    }
}

pub use crate::rng::FNV_OFFSET;

/// Folds one action into a [`RolloutReport::checksum`]: the label, then the first `n_params`
/// parameters' `f64` bits.
pub fn checksum_action(h: u64, action: &Action, n_params: usize) -> u64 {
    let mut h = fnv(h, &[action.label]);
    for p in action.params.iter().take(n_params) {
        h = fnv(h, &p.to_bits().to_le_bytes());
    }
    h
}

/// Runs `episodes` greedy episodes of `policy` in `env` and reports successes and the action
/// checksum — the single code path of the host's `pearl rollout` and of the firmware.
///
/// Streams as the agent's greedy evaluation ([`crate::agent::Streams`]): the environment draws
/// from `Pcg32::from_seed_stream(seed, 4)`, parameter draws (uniform sampling) from stream 3.
/// Each step acts with [`Policy::act_with`] under `arith` and the blob's sampling rule; an
/// episode ends when the environment says done or after [`Policy::horizon`] steps (the agent's
/// greedy episode re-decides every step while the abstract state is unchanged too, and with a
/// per-leaf fixed greedy action that is the same thing). An episode succeeds if any step reports
/// success.
pub fn rollout<E: Env>(
    policy: &Policy<'_>,
    env: &mut E,
    episodes: u32,
    seed: u64,
    arith: Arith,
) -> RolloutReport {
    let mut env_rng = Pcg32::from_seed_stream(seed, 4);
    let mut policy_rng = Pcg32::from_seed_stream(seed, 3);
    let mut out = RolloutReport {
        episodes,
        checksum: FNV_OFFSET,
        ..RolloutReport::default()
    };
    let sampling = policy.sampling();
    for _ in 0..episodes {
        let mut obs = env.reset(&mut env_rng);
        let mut success = false;
        for _ in 0..policy.horizon() {
            let action = policy.act_with(&obs, arith, sampling, Some(&mut policy_rng));
            out.checksum = checksum_action(out.checksum, &action, policy.n_params(action.label));
            let step = env.step(&action, &mut env_rng);
            out.steps += 1;
            success |= step.info.success;
            let done = step.done();
            obs = step.obs;
            if done {
                break;
            }
        }
        out.successes += u32::from(success);
    }
    out
}
