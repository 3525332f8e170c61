//! The policy wire format (module documentation of [`crate::policy`]): its constants, the
//! sections and errors of a refused blob, and the fixed-width record accessors that the reader
//! and the walk share.

use crate::space::{ParamKind, VarKind};

use super::Policy;

/// The blob's first four bytes.
pub const MAGIC: [u8; 4] = *b"PRLP";
/// The newest format version this module reads and the host writes (bumped deliberately when
/// the layout changes): version 2 added RFF splits, version 3 the CRC-32 trailer, version 4 the
/// `greedy` byte (written only when a greedy switch is on; [`GREEDY_VERSION`]).
pub const VERSION: u16 = 4;
/// The oldest format version this module reads (version 1: no RFF section, no checksum).
pub const MIN_VERSION: u16 = 1;
/// The first format version with the CRC-32 trailer ([`crate::checksum`]).
pub const CHECKSUM_VERSION: u16 = 3;
/// The first format version with the `greedy` byte after `sampling` ([`Policy::stuck_escape`]).
pub const GREEDY_VERSION: u16 = 4;
/// The `greedy` byte's bit of [`Policy::stuck_escape`].
pub const GREEDY_STUCK_ESCAPE: u8 = 1;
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
    /// Magic, version, domain, horizon, sampling, greedy switches.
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

/// A section's place in the blob: byte offset of the first element and element count.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Span {
    pub(super) start: usize,
    pub(super) len: usize,
}

/// One state variable as the policy stores it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct VarRec {
    pub(super) kind: VarKind,
    pub(super) lo: f32,
    pub(super) hi: f32,
}

/// One action parameter as the policy stores it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct ParamRec {
    pub(super) kind: ParamKind,
    pub(super) lo: f32,
    pub(super) hi: f32,
}

pub(super) const NO_VAR: VarRec = VarRec {
    kind: VarKind::Continuous,
    lo: 0.0,
    hi: 0.0,
};
pub(super) const NO_PARAM: ParamRec = ParamRec {
    kind: ParamKind::Real,
    lo: 0.0,
    hi: 0.0,
};

/// A node as read from its record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum NodeView {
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

/// The `f32` at byte `at` of `s` (little-endian); NaN when out of range (never happens on a
/// validated blob, and NaN fails every comparison the callers make).
#[inline]
pub(super) fn f32_at(s: &[u8], at: usize) -> f32 {
    match s.get(at..at.wrapping_add(4)) {
        Some(&[a, b, c, d]) => f32::from_le_bytes([a, b, c, d]),
        _ => f32::NAN,
    }
}

#[inline]
pub(super) fn u16_at(s: &[u8], at: usize) -> u16 {
    match s.get(at..at.wrapping_add(2)) {
        Some(&[a, b]) => u16::from_le_bytes([a, b]),
        _ => 0,
    }
}

#[inline]
pub(super) fn u32_at(s: &[u8], at: usize) -> u32 {
    match s.get(at..at.wrapping_add(4)) {
        Some(&[a, b, c, d]) => u32::from_le_bytes([a, b, c, d]),
        _ => 0,
    }
}

pub(super) fn var_kind(k: u8) -> Option<VarKind> {
    match k {
        0 => Some(VarKind::Continuous),
        1 => Some(VarKind::Integer),
        2 => Some(VarKind::Flag),
        _ => None,
    }
}

pub(super) fn param_kind(k: u8) -> Option<ParamKind> {
    match k {
        0 => Some(ParamKind::Real),
        1 => Some(ParamKind::Integer),
        _ => None,
    }
}

// Accessors of validated records. The offsets wrap instead of overflowing so that even a
// (never produced) out-of-range index reads NaN / 0 instead of panicking.
impl Policy<'_> {
    pub(super) fn node_raw(&self, i: usize) -> Option<NodeView> {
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

    pub(super) fn split(&self, i: u32) -> (u8, f32) {
        let at = self
            .splits
            .start
            .wrapping_add((i as usize).wrapping_mul(SPLIT_BYTES));
        (
            self.bytes.get(at).copied().unwrap_or(0),
            f32_at(self.bytes, at.wrapping_add(1)),
        )
    }

    pub(super) fn box_value(&self, i: u32) -> f32 {
        f32_at(
            self.bytes,
            self.boxes.start.wrapping_add((i as usize).wrapping_mul(4)),
        )
    }

    pub(super) fn cvalue(&self, i: u32) -> f32 {
        f32_at(
            self.bytes,
            self.cvalues
                .start
                .wrapping_add((i as usize).wrapping_mul(4)),
        )
    }

    pub(super) fn cvar(&self, i: u32) -> usize {
        usize::from(
            self.bytes
                .get(self.cvars.start.wrapping_add(i as usize))
                .copied()
                .unwrap_or(0),
        )
    }

    /// (n_features, n_classes, first var, first value) of classifier `i`.
    pub(super) fn classifier_rec(&self, i: u32) -> (u8, u8, u32, u32) {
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
    pub(super) fn rff_rec(&self, i: u32) -> (u8, u8, u8, u32, u32) {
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

    pub(super) fn n_params(&self, label: u8) -> usize {
        usize::from(self.n_params.get(usize::from(label)).copied().unwrap_or(0))
    }

    pub(super) fn param(&self, label: u8, j: usize) -> ParamRec {
        self.params
            .get(usize::from(label))
            .and_then(|p| p.get(j))
            .copied()
            .unwrap_or(NO_PARAM)
    }
}
