//! `Policy::from_bytes`: the golden blobs of format versions 1 and 2 (RFF splits) decode and act
//! as specified; every malformed blob is an error, never a panic (fixed cases and a proptest over
//! random and mutated blobs); the fixed-point cosine of RFF splits is accurate. Version 3 (the
//! CRC-32 trailer): every flipped bit and every truncation is refused, and mutations with a
//! recomputed checksum are refused or act like any valid blob.

use pearl_core::apt::Sampling;
use pearl_core::checksum::crc32;
#[cfg(feature = "policy-rff")]
use pearl_core::math::{Fix, Value};
#[cfg(feature = "policy-rff")]
use pearl_core::policy::fix_cos;
use pearl_core::policy::{Arith, DecodeError, MAX_DEPTH, Policy, Section};
use pearl_core::rng::Pcg32;
use pearl_core::space::Action;
use proptest::prelude::*;

/// Format version 1, the same bytes as the repository's `tests/tests/policy_golden.rs` `golden_v1()` (the
/// postcard encoder's output before version 3; [`as_v3`] of it is that file's `GOLDEN`): x < 0.5
/// goes to a 2-class classifier on (flag, x), else label 2.
#[rustfmt::skip]
const GOLDEN: &[u8] = &[
    0x50, 0x52, 0x4c, 0x50, 0x01, 0x00, 0x03, 0x01, 0x00, 0x00, 0x90, 0x03, 0x01,
    0x02,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f,
    0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f,
    0x03,
    0x01, 0x00, 0x00, 0x00, 0x80, 0xbf, 0x00, 0x00, 0x80, 0x3f,
    0x02, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, 0x40,
          0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40,
    0x00,
    0x05,
    0x01, 0x01, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x02, 0x02, 0x03, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x01, 0x03, 0x00, 0x02, 0x00, 0x00, 0x00,
    0x01, 0x00, 0x00, 0x00, 0x00, 0x3f,
    0x06,
    0x00, 0x00, 0x80, 0xbf, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, 0x40,
    0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0x40,
    0x01, 0x02, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x02, 0x01, 0x00,
    0x0a,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0x40,
    0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x80, 0xbf, 0x00, 0x00, 0x80, 0x3f,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xbf,
];

/// Offsets into GOLDEN used by the corruption cases.
const NODES_AT: usize = 63; // the node count byte
const SPLIT_THRESHOLD_AT: usize = NODES_AT + 1 + 5 * 8 + 2;

#[test]
fn golden_decodes() {
    let p = Policy::from_bytes(GOLDEN).unwrap();
    assert_eq!(GOLDEN[NODES_AT], 5);
    assert_eq!(p.domain(), 0);
    assert_eq!(p.settings(), &[1, 0, 0]);
    assert_eq!(p.horizon(), 400);
    assert_eq!(p.sampling(), Sampling::Midpoint);
    assert_eq!((p.n_vars(), p.n_labels()), (2, 3));
    assert_eq!(
        (
            p.num_nodes(),
            p.num_leaves(),
            p.num_classifiers(),
            p.depth()
        ),
        (5, 3, 1, 2)
    );
    let la = p.leaf_action(4).unwrap();
    assert_eq!((la.label, la.n), (1, 2));
    assert_eq!(
        (la.lo, la.hi, la.closed),
        ([0.0, 1.0], [3.0, 2.0], [true, true])
    );
    assert!(p.leaf_action(0).is_none());
    assert!(p.leaf_action(99).is_none());
}

#[test]
fn golden_acts() {
    let p = Policy::from_bytes(GOLDEN).unwrap();
    for arith in [Arith::F32, Arith::Fixed] {
        let act = |o: &[f64]| p.act_with(o, arith, Sampling::Midpoint, None);
        // x ≥ 0.5: leaf 2 (label 2, no parameter).
        assert_eq!(act(&[0.75, 0.0]), Action::new(2));
        assert_eq!(act(&[0.5, 1.0]), Action::new(2));
        // Out of range and NaN are clamped: x = 7 → 1, NaN → 0.
        assert_eq!(act(&[7.0, 0.0]), Action::new(2));
        // x < 0.5: scores (f, −0.5 − f + 2x).
        assert_eq!(act(&[0.25, 1.0]), Action::with1(0, -0.5));
        assert_eq!(act(&[f64::NAN, 0.0]), Action::with1(0, -0.5));
        // Integer parameter {0..=3}: lower middle 1; real [1, 2]: 1.5.
        assert_eq!(act(&[0.4, 0.0]), Action::with2(1, 1.0, 1.5));
        // A missing variable reads as its lower bound.
        assert_eq!(act(&[0.4]), Action::with2(1, 1.0, 1.5));
        assert_eq!(p.leaf_of(&[0.4, 0.0], arith), 4);
    }
    assert_eq!(p.act(&[0.4, 0.0]), Action::with2(1, 1.0, 1.5));
    // Uniform draws stay in the box; integers cover all of {0..=3}.
    let mut rng = Pcg32::new(3, 3);
    let mut seen = [false; 4];
    for arith in [Arith::F32, Arith::Fixed] {
        for _ in 0..400 {
            let a = p.act_with(&[0.4, 0.0], arith, Sampling::Uniform, Some(&mut rng));
            assert_eq!(a.label, 1);
            seen[a.params[0] as usize] = true;
            assert!((1.0..2.0).contains(&a.params[1]), "{a:?}");
        }
    }
    assert!(seen.iter().all(|&s| s));
}

fn with(bytes: &[u8], at: usize, value: u8) -> Vec<u8> {
    let mut v = bytes.to_vec();
    v[at] = value;
    v
}

#[test]
fn header_errors() {
    assert_eq!(Policy::from_bytes(&[]).unwrap_err(), DecodeError::BadMagic);
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, 0, b'X')).unwrap_err(),
        DecodeError::BadMagic
    );
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, 4, 5)).unwrap_err(),
        DecodeError::UnsupportedVersion(5)
    );
    // Version 4 (the greedy byte) is read now: the version-3 golden relabelled 4 fails its
    // checksum before anything else.
    assert!(matches!(
        Policy::from_bytes(&with(GOLDEN, 4, 4)).unwrap_err(),
        DecodeError::ChecksumMismatch { .. }
    ));
    // Version 3 without a (valid) trailer.
    assert!(matches!(
        Policy::from_bytes(&with(GOLDEN, 4, 3)).unwrap_err(),
        DecodeError::ChecksumMismatch { .. }
    ));
    assert_eq!(
        Policy::from_bytes(&[0x50, 0x52, 0x4c, 0x50, 0x03, 0, 0]).unwrap_err(),
        DecodeError::Truncated(Section::Checksum)
    );
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, 4, 0)).unwrap_err(),
        DecodeError::UnsupportedVersion(0)
    );
    // Version 2 expects the RFF section after the classifier values.
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, 4, 2)).unwrap_err(),
        DecodeError::Truncated(Section::Rff)
    );
    let mut v = with(GOLDEN, 4, 2);
    v.push(0);
    assert_eq!(Policy::from_bytes(&v).unwrap().num_rff_classifiers(), 0);
    // An over-long varint version (6 continuation bytes).
    let mut v = GOLDEN[..4].to_vec();
    v.extend_from_slice(&[0x81, 0x80, 0x80, 0x80, 0x80, 0x80]);
    assert_eq!(
        Policy::from_bytes(&v).unwrap_err(),
        DecodeError::BadVarint(Section::Header)
    );
    // Sampling 7.
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, 12, 7)).unwrap_err(),
        DecodeError::BadValue(Section::Header, 0)
    );
    let mut v = GOLDEN.to_vec();
    v.push(0);
    assert_eq!(
        Policy::from_bytes(&v).unwrap_err(),
        DecodeError::TrailingBytes
    );
}

#[test]
fn every_truncation_is_an_error() {
    for n in 0..GOLDEN.len() {
        let e = Policy::from_bytes(&GOLDEN[..n]);
        assert!(e.is_err(), "{n}");
    }
}

#[test]
fn value_and_tree_errors() {
    // NaN threshold.
    let mut v = GOLDEN.to_vec();
    v[SPLIT_THRESHOLD_AT..SPLIT_THRESHOLD_AT + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    assert_eq!(
        Policy::from_bytes(&v).unwrap_err(),
        DecodeError::BadValue(Section::Splits, 0)
    );
    // Unordered state bounds (low 2 > high 1).
    let mut v = GOLDEN.to_vec();
    v[15..19].copy_from_slice(&2.0f32.to_le_bytes());
    assert_eq!(
        Policy::from_bytes(&v).unwrap_err(),
        DecodeError::BadValue(Section::Vars, 0)
    );
    let node = |i: usize| NODES_AT + 1 + 8 * i;
    // The root's child pointing at itself (a cycle) and backwards.
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, node(0) + 2, 0)).unwrap_err(),
        DecodeError::BadTree(0)
    );
    // The classifier's children overlapping the root's (1 instead of 3).
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, node(1) + 2, 1)).unwrap_err(),
        DecodeError::BadTree(1)
    );
    // Children past the end.
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, node(1) + 2, 4)).unwrap_err(),
        DecodeError::BadTree(1)
    );
    // Unknown tag, label out of range, classifier index out of range, wrong class count.
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, node(2), 9)).unwrap_err(),
        DecodeError::BadValue(Section::Nodes, 2)
    );
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, node(2) + 1, 3)).unwrap_err(),
        DecodeError::BadValue(Section::Nodes, 2)
    );
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, node(1) + 4, 1)).unwrap_err(),
        DecodeError::BadIndex(Section::Nodes, 1)
    );
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, node(1) + 1, 3)).unwrap_err(),
        DecodeError::BadValue(Section::Nodes, 1)
    );
    // A box value outside its label's bounds (lo −1 → −3 is outside [−1, 1]).
    let boxes = SPLIT_THRESHOLD_AT + 4 + 1;
    let mut v = GOLDEN.to_vec();
    v[boxes..boxes + 4].copy_from_slice(&(-3.0f32).to_le_bytes());
    assert!(matches!(
        Policy::from_bytes(&v).unwrap_err(),
        DecodeError::BadValue(Section::Boxes, _)
    ));
    // The axis split reading variable 5 of 2.
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN, SPLIT_THRESHOLD_AT - 1, 5)).unwrap_err(),
        DecodeError::BadValue(Section::Splits, 0)
    );
}

/// A minimal writer of the format (independent of the host's serde mirror): one continuous
/// variable, one label without parameters, and the given nodes and splits.
fn blob(nodes: &[[u8; 8]], splits: &[(u8, f32)]) -> Vec<u8> {
    fn varint(out: &mut Vec<u8>, mut v: u64) {
        while v >= 0x80 {
            out.push((v as u8) | 0x80);
            v >>= 7;
        }
        out.push(v as u8);
    }
    let mut out = b"PRLP".to_vec();
    out.extend_from_slice(&[1, 0, 0]); // version, domain, no settings
    varint(&mut out, 100);
    out.push(1);
    out.push(1);
    out.push(0);
    out.extend_from_slice(&0f32.to_le_bytes());
    out.extend_from_slice(&1f32.to_le_bytes());
    out.extend_from_slice(&[1, 0]); // one label, no parameter
    varint(&mut out, nodes.len() as u64);
    for n in nodes {
        out.extend_from_slice(n);
    }
    varint(&mut out, splits.len() as u64);
    for (v, t) in splits {
        out.push(*v);
        out.extend_from_slice(&t.to_le_bytes());
    }
    out.extend_from_slice(&[0, 0, 0, 0]); // no boxes, classifiers, cvars, cvalues
    out
}

fn axis(first: u16, split: u32) -> [u8; 8] {
    let f = first.to_le_bytes();
    let s = split.to_le_bytes();
    [1, 1, f[0], f[1], s[0], s[1], s[2], s[3]]
}

const LEAF: [u8; 8] = [0; 8];

/// A chain of `depth` axis splits in breadth-first order: spine node `2d` has the children
/// `2d + 1` (a leaf, below threshold `1 − 1/(d + 2)`) and `2d + 2` (the next spine node).
fn chain(depth: usize) -> Vec<u8> {
    let mut nodes = Vec::new();
    let mut splits = Vec::new();
    for d in 0..depth {
        if d > 0 {
            nodes.push(LEAF);
        }
        nodes.push(axis((2 * d + 1) as u16, d as u32));
        splits.push((0u8, 1.0 - 1.0 / (d as f32 + 2.0)));
    }
    nodes.push(LEAF);
    nodes.push(LEAF);
    blob(&nodes, &splits)
}

#[test]
fn depth_is_bounded_and_walk_is_correct() {
    let deep = chain(MAX_DEPTH);
    let p = Policy::from_bytes(&deep).unwrap();
    assert_eq!(p.depth(), MAX_DEPTH);
    // x = 0.7 passes thresholds 1/2 (goes right) and stops at threshold 2/3 < 0.7 < 3/4.
    assert_eq!(p.leaf_of(&[0.7], Arith::F32), 5);
    assert_eq!(p.leaf_of(&[0.7], Arith::Fixed), 5);
    assert_eq!(p.leaf_of(&[1.0], Arith::F32), 2 * MAX_DEPTH);
    assert_eq!(
        Policy::from_bytes(&chain(MAX_DEPTH + 1)).unwrap_err(),
        DecodeError::TooDeep
    );
    // An orphan: the root is a leaf but a second node exists.
    assert_eq!(
        Policy::from_bytes(&blob(&[LEAF, LEAF], &[])).unwrap_err(),
        DecodeError::BadTree(1)
    );
    // No node at all.
    assert_eq!(
        Policy::from_bytes(&blob(&[], &[])).unwrap_err(),
        DecodeError::BadLength(Section::Nodes)
    );
    // A split record range past the end.
    assert_eq!(
        Policy::from_bytes(&blob(&[axis(1, 1), LEAF, LEAF], &[(0, 0.5)])).unwrap_err(),
        DecodeError::BadIndex(Section::Nodes, 0)
    );
}

/// Decoding anything must return; a blob that decodes must act without panicking, with a
/// label in range, on arbitrary observations.
fn exercise(bytes: &[u8], obs: &[f64]) {
    if let Ok(p) = Policy::from_bytes(bytes) {
        let mut rng = Pcg32::new(1, 2);
        for arith in [Arith::F32, Arith::Fixed] {
            for s in [Sampling::Midpoint, Sampling::Uniform] {
                let a = p.act_with(obs, arith, s, Some(&mut rng));
                assert!(usize::from(a.label) < p.n_labels());
                assert!(a.params.iter().all(|x| x.is_finite()));
            }
            assert!(p.leaf_action(p.leaf_of(obs, arith)).is_some());
        }
    }
}

fn obs_strategy() -> impl Strategy<Value = Vec<f64>> {
    prop::collection::vec(
        prop_oneof![
            any::<f64>(),
            -2.0f64..2.0,
            Just(f64::NAN),
            Just(f64::INFINITY)
        ],
        0..4,
    )
}

// ------------------------------------------------------------------------------ version 3

/// `body` with its CRC-32 trailer.
fn seal(body: &[u8]) -> Vec<u8> {
    let mut v = body.to_vec();
    v.extend_from_slice(&crc32(body).to_le_bytes());
    v
}

/// A version 1 or 2 blob as version 3: version byte 3, the (empty) RFF section of a version 1
/// blob, the trailer (what pearl-host's writer produces for the same policy).
fn as_v3(old: &[u8]) -> Vec<u8> {
    let mut v = with(old, 4, 3);
    if old[4] == 1 {
        v.push(0);
    }
    seal(&v)
}

#[test]
fn golden_v3_decodes_and_acts_as_v1() {
    let v3 = as_v3(GOLDEN);
    // The trailer of this blob (pins the polynomial: CRC-32/ISO-HDLC; the same value as
    // Python's `zlib.crc32` of the bytes before it).
    assert_eq!(v3[v3.len() - 4..], [0xdf, 0x12, 0xe6, 0xc7]);
    let p = Policy::from_bytes(&v3).unwrap();
    let q = Policy::from_bytes(GOLDEN).unwrap();
    assert_eq!((p.version(), q.version()), (3, 1));
    assert_eq!(p.bytes().len(), v3.len() - 4);
    assert_eq!(
        (p.num_nodes(), p.num_leaves(), p.depth()),
        (q.num_nodes(), q.num_leaves(), q.depth())
    );
    let mut rng = Pcg32::new(3, 4);
    for _ in 0..200 {
        let obs = [rng.uniform(0.0, 1.0), f64::from(rng.below(2))];
        for arith in [Arith::F32, Arith::Fixed] {
            assert_eq!(
                p.act_with(&obs, arith, Sampling::Midpoint, None),
                q.act_with(&obs, arith, Sampling::Midpoint, None)
            );
        }
    }
}

#[test]
fn every_flipped_bit_and_truncation_of_v3_is_refused() {
    for old in [GOLDEN, GOLDEN_V2] {
        let v3 = as_v3(old);
        #[cfg(feature = "policy-rff")]
        Policy::from_bytes(&v3).unwrap();
        for bit in 0..v3.len() * 8 {
            let mut v = v3.clone();
            v[bit / 8] ^= 1 << (bit % 8);
            let e = Policy::from_bytes(&v);
            assert!(e.is_err(), "bit {bit} of {} bytes", v3.len());
            // Outside the magic and the version byte, the checksum is what refuses it.
            if bit >= 40 {
                assert!(
                    matches!(e, Err(DecodeError::ChecksumMismatch { .. })),
                    "bit {bit}: {e:?}"
                );
            }
        }
        for n in 0..v3.len() {
            assert!(Policy::from_bytes(&v3[..n]).is_err(), "{n}");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2_000))]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..300),
                                obs in obs_strategy()) {
        exercise(&bytes, &obs);
        // Random bytes behind a valid magic and version reach the deeper checks.
        let mut v = GOLDEN[..5].to_vec();
        v.extend_from_slice(&bytes);
        exercise(&v, &obs);
    }

    #[test]
    fn mutated_golden_never_panics(edits in prop::collection::vec((any::<usize>(), any::<u8>()), 1..6),
                                   cut in any::<usize>(),
                                   obs in obs_strategy()) {
        let mut v = GOLDEN.to_vec();
        for (at, b) in &edits {
            let i = at % v.len();
            v[i] = *b;
        }
        exercise(&v, &obs);
        v.truncate(cut % (GOLDEN.len() + 1));
        exercise(&v, &obs);
    }

    #[test]
    fn mutated_golden_v2_never_panics(edits in prop::collection::vec((any::<usize>(), any::<u8>()), 1..6),
                                      cut in any::<usize>(),
                                      obs in obs_strategy()) {
        let mut v = GOLDEN_V2.to_vec();
        for (at, b) in &edits {
            let i = at % v.len();
            v[i] = *b;
        }
        exercise(&v, &obs);
        v.truncate(cut % (GOLDEN_V2.len() + 1));
        exercise(&v, &obs);
    }

    #[cfg(feature = "policy-rff")]
    #[test]
    fn fix_cos_is_accurate(x in -200.0f64..200.0) {
        let fx = <Fix as Value>::from_f64(x);
        let exact = libm::cos(fx.to_num::<f64>());
        let got = fix_cos(fx).to_num::<f64>();
        // Range reduction by a 2π rounded to Q16.16 drifts by |x|/2π · 2.5e-6 at most.
        let tol = 1e-4 + x.abs() * 1e-6;
        prop_assert!((got - exact).abs() <= tol, "cos({x}) = {exact}, fixed {got}");
    }

    #[test]
    fn mutated_v3_is_refused_or_resealed_acts(edits in prop::collection::vec((any::<usize>(), any::<u8>()), 1..6),
                                              cut in any::<usize>(),
                                              obs in obs_strategy()) {
        for old in [GOLDEN, GOLDEN_V2] {
            let v3 = as_v3(old);
            let mut v = v3.clone();
            for (at, b) in &edits {
                let i = at % v.len();
                v[i] = *b;
            }
            // Damage is refused (a CRC-32 misses random damage with probability 2^-32)...
            if v != v3 {
                prop_assert!(Policy::from_bytes(&v).is_err());
            }
            // ...and a crafted blob with a recomputed checksum is validated as ever.
            let mut body = v3[..v3.len() - 4].to_vec();
            for (at, b) in &edits {
                let i = at % body.len();
                body[i] = *b;
            }
            body.truncate(cut % (body.len() + 1));
            exercise(&seal(&body), &obs);
        }
    }

    #[test]
    fn mutated_chain_never_panics(at in any::<usize>(), b in any::<u8>(), obs in obs_strategy()) {
        let mut v = chain(20);
        let i = at % v.len();
        v[i] = b;
        exercise(&v, &obs);
    }
}

/// The decoded view is small (the arenas stay in the blob): it fits a Cortex-M0's stack.
#[test]
fn policy_view_is_small() {
    let n = core::mem::size_of::<Policy<'static>>();
    eprintln!("size_of::<Policy>() = {n}");
    assert!(n <= 640, "{n}");
}

/// Format version 2, the same bytes as the repository's `tests/tests/policy_golden.rs` `golden_v2()`
/// ([`as_v3`] of it is that file's `GOLDEN_RFF`): one RFF split on x
/// (`z = √2·cos(π·x)`, class 0 scores `z`, class 1 `−z`), label 0 below 0.5, label 1 with the
/// box `[0, 0.5)` above.
#[rustfmt::skip]
const GOLDEN_V2: &[u8] = &[
    0x50, 0x52, 0x4c, 0x50, 0x02, 0x00, 0x03, 0x01, 0x00, 0x00, 0x0a, 0x01,
    0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f,
    0x02, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f,
    0x03,
    0x03, 0x02, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x00,
    0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x3f,
    0x00,
    0x01, 0x00,
    0x09,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f,
    0xdb, 0x0f, 0x49, 0x40, 0x00, 0x00, 0x00, 0x00, 0xf3, 0x04, 0xb5, 0x3f,
    0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x80, 0xbf,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
    0x01, 0x01, 0x01, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,
];
/// Offset of the RFF record (after its count byte).
#[cfg(feature = "policy-rff")]
const RFF_AT: usize = GOLDEN_V2.len() - 11;

/// Without the `policy-rff` feature an RFF policy is refused, by name (`cargo test -p
/// pearl-core` builds without it; the workspace build enables it through pearl-host).
#[cfg(not(feature = "policy-rff"))]
#[test]
fn golden_v2_needs_the_feature() {
    assert_eq!(
        Policy::from_bytes(GOLDEN_V2).unwrap_err(),
        DecodeError::RffNotEnabled
    );
}

#[cfg(feature = "policy-rff")]
#[test]
fn golden_v2_decodes_and_acts() {
    let p = Policy::from_bytes(GOLDEN_V2).unwrap();
    assert_eq!(
        (
            p.num_nodes(),
            p.num_leaves(),
            p.num_classifiers(),
            p.num_rff_classifiers(),
            p.depth()
        ),
        (3, 2, 0, 1, 1)
    );
    for arith in [Arith::F32, Arith::Fixed] {
        let act = |o: &[f64]| p.act_with(o, arith, Sampling::Midpoint, None);
        for x in [0.0, 0.1, 0.25, 0.45] {
            assert_eq!(act(&[x]), Action::new(0), "{x} {arith:?}");
        }
        for x in [0.55, 0.75, 0.9, 1.0, 7.0] {
            assert_eq!(act(&[x]), Action::with1(1, 0.25), "{x} {arith:?}");
        }
    }
}

#[cfg(feature = "policy-rff")]
#[test]
fn golden_v2_errors() {
    for n in 0..GOLDEN_V2.len() {
        assert!(Policy::from_bytes(&GOLDEN_V2[..n]).is_err(), "prefix {n}");
    }
    // No random feature; too many (33 > MAX_RFF); one class; 255 input features.
    for (at, b) in [(1, 0), (1, 33), (2, 1), (0, 255)] {
        assert_eq!(
            Policy::from_bytes(&with(GOLDEN_V2, RFF_AT + at, b)).unwrap_err(),
            DecodeError::BadValue(Section::Rff, 0),
            "byte {at} = {b}"
        );
    }
    // Values beyond the classifier values; variables beyond the classifier variables (from 1,
    // and 2 features from 0).
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN_V2, RFF_AT, 2)).unwrap_err(),
        DecodeError::BadIndex(Section::Rff, 0)
    );
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN_V2, RFF_AT + 7, 1)).unwrap_err(),
        DecodeError::BadIndex(Section::Rff, 0)
    );
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN_V2, RFF_AT + 3, 1)).unwrap_err(),
        DecodeError::BadIndex(Section::Rff, 0)
    );
    // Node 0 names RFF classifier 1 (there is one); names 3 children (the record has 2).
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN_V2, 35 + 4, 1)).unwrap_err(),
        DecodeError::BadIndex(Section::Nodes, 0)
    );
    assert_eq!(
        Policy::from_bytes(&with(GOLDEN_V2, 35 + 1, 3)).unwrap_err(),
        DecodeError::BadValue(Section::Nodes, 0)
    );
    // A version 1 blob cannot hold an RFF split: tag 3 in the v1 golden.
    assert!(Policy::from_bytes(&with(GOLDEN, NODES_AT + 1 + 8, 3)).is_err());
    // A non-finite projection.
    let mut v = GOLDEN_V2.to_vec();
    let proj = 35 + 24 + 1 + 9 + 1 + 2 + 1 + 8;
    v[proj..proj + 4].copy_from_slice(&f32::NAN.to_le_bytes());
    assert_eq!(
        Policy::from_bytes(&v).unwrap_err(),
        DecodeError::BadValue(Section::ClassifierValues, 2)
    );
}

#[cfg(feature = "policy-rff")]
#[test]
fn fix_cos_on_landmarks() {
    let pi = core::f64::consts::PI;
    for x in [
        0.0,
        pi / 6.0,
        pi / 3.0,
        pi / 2.0,
        pi,
        1.5 * pi,
        2.0 * pi,
        -pi / 4.0,
        100.0,
        -31.0,
    ] {
        let got = fix_cos(<Fix as Value>::from_f64(x)).to_num::<f64>();
        assert!(
            (got - libm::cos(x)).abs() < 2e-4,
            "cos({x}) = {}, fixed {got}",
            libm::cos(x)
        );
    }
}
