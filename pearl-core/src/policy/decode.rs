//! The reader and validator: a blob of hostile bytes to a [`Policy`] ([`Policy::from_bytes`];
//! the checks are listed in the module documentation of [`crate::policy`]).

use crate::apt::Sampling;
use crate::checksum::{self, CRC_BYTES, TrailerError};
use crate::space::{MAX_ACTIONS, MAX_PARAMS, MAX_STATE_VARS};
use crate::svm::MAX_CLASSES;
#[cfg(feature = "policy-rff")]
use crate::svm::MAX_RFF;
use crate::tree::{MAX_AXIS_VARS, MAX_NODES};

use super::Policy;
use super::format::*;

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
        let stuck_escape = if version >= GREEDY_VERSION {
            let greedy = r.u8()?;
            if greedy & !GREEDY_STUCK_ESCAPE != 0 {
                return Err(DecodeError::BadValue(Section::Header, 1));
            }
            greedy & GREEDY_STUCK_ESCAPE != 0
        } else {
            false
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
            stuck_escape,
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
}
