//! Golden bytes: the host's postcard writer produces exactly the bytes of format version 3 for
//! a small hand-built policy and for one with an RFF split (pearl-core's
//! `tests/policy_decode.rs` decodes the same bytes). The format is a contract: a change here is
//! a deliberate version bump.
//!
//! Version 3 is version 2 (the writer's format for RFF policies before) with the RFF section
//! always present and a CRC-32/ISO-HDLC trailer; the bytes below are the earlier goldens (version
//! 1, written for policies without RFF splits, and version 2) with the version byte set to 3, an
//! empty RFF section for the former, and the trailer, whose value was checked against Python's
//! `zlib.crc32` of the bytes before it. The earlier goldens are kept as [`golden_v1`] and
//! [`golden_v2`]: the reader still takes them, and [`upgrade_policy`] turns them into these.
//! Version 4 (a policy with the stuck escape on) is version 3 with one `greedy` byte after
//! `sampling`: [`golden_v4_escape`].

use envs::any::{Domain, DomainOptions};
use pearl_core::apt::Sampling;
use pearl_core::policy::{Arith, DecodeError, Policy, Section};
use pearl_core::space::{Action, ParamKind, VarKind};
use pearl_host::export::{DraftClassifier, DraftNode, DraftRff, PolicyDraft, upgrade_policy};

/// The hand-built policy: x < 0.5 goes to a 2-class classifier on (flag, x), else label 2.
pub fn small_policy() -> PolicyDraft {
    PolicyDraft {
        // Office, default options: tag 0, settings [1, 0, 0] (the envs' encoding, pinned by
        // the golden bytes).
        domain: Domain::Office.tag(),
        settings: DomainOptions::default().settings_bytes().to_vec(),
        horizon: 400,
        sampling: Sampling::Midpoint,
        vars: vec![(VarKind::Continuous, 0.0, 1.0), (VarKind::Flag, 0.0, 1.0)],
        actions: vec![
            vec![(ParamKind::Real, -1.0, 1.0)],
            vec![(ParamKind::Integer, 0.0, 3.0), (ParamKind::Real, 0.0, 2.0)],
            vec![],
        ],
        nodes: vec![
            DraftNode::Axis {
                vars: vec![0],
                thresholds: vec![0.5],
                first_child: 1,
            },
            DraftNode::Classifier {
                classifier: 0,
                first_child: 3,
                n_children: 2,
            },
            DraftNode::Leaf {
                label: 2,
                lo: vec![],
                hi: vec![],
                closed: vec![],
            },
            DraftNode::Leaf {
                label: 0,
                lo: vec![-1.0],
                hi: vec![0.0],
                closed: vec![false],
            },
            DraftNode::Leaf {
                label: 1,
                lo: vec![0.0, 1.0],
                hi: vec![3.0, 2.0],
                closed: vec![true, true],
            },
        ],
        classifiers: vec![DraftClassifier {
            vars: vec![1, 0],
            offset: vec![0.0, 0.0],
            scale: vec![1.0, 2.0],
            weights: vec![vec![1.0, 0.0], vec![-1.0, 1.0]],
            bias: vec![0.0, -0.5],
        }],
        rff: vec![],
        stuck_escape: false,
    }
}

/// Format version 3 of [`small_policy`].
#[rustfmt::skip]
pub const GOLDEN: &[u8] = &[
    0x50, 0x52, 0x4c, 0x50,             // magic "PRLP"
    0x03,                               // version 3
    0x00,                               // domain tag 0
    0x03, 0x01, 0x00, 0x00,             // settings: 3 bytes
    0x90, 0x03,                         // horizon 400 (varint)
    0x01,                               // sampling: midpoint
    0x02,                               // 2 state variables:
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f, //   continuous [0, 1]
    0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f, //   flag [0, 1]
    0x03,                               // 3 labels:
    0x01, 0x00, 0x00, 0x00, 0x80, 0xbf, 0x00, 0x00, 0x80, 0x3f, //   0: real [-1, 1]
    0x02, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, 0x40, //   1: integer [0, 3],
          0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, //      real [0, 2]
    0x00,                               //   2: no parameter
    0x05,                               // 5 nodes:
    0x01, 0x01, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, //   axis, 1 var, first child 1, split 0
    0x02, 0x02, 0x03, 0x00, 0x00, 0x00, 0x00, 0x00, //   classifier, 2 children from 3, clf 0
    0x00, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, //   leaf, label 2
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, //   leaf, label 0, box 0
    0x00, 0x01, 0x03, 0x00, 0x02, 0x00, 0x00, 0x00, //   leaf, label 1, both closed, box 2
    0x01, 0x00, 0x00, 0x00, 0x00, 0x3f, // 1 split: var 0 at 0.5
    0x06,                               // 6 box values: -1, 0 | 0, 3, 1, 2
    0x00, 0x00, 0x80, 0xbf, 0x00, 0x00, 0x00, 0x00,
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x40, 0x40,
    0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0x40,
    0x01, 0x02, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // 1 classifier: 2 features,
                                        //   2 classes, vars from 0, values from 0
    0x02, 0x01, 0x00,                   // 2 classifier vars: 1, 0
    0x0a,                               // 10 classifier values:
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, //   offsets 0, 0
    0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0x40, //   scales 1, 2
    0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x00, 0x00, //   class 0 weights 1, 0
    0x00, 0x00, 0x80, 0xbf, 0x00, 0x00, 0x80, 0x3f, //   class 1 weights -1, 1
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xbf, //   biases 0, -0.5
    0x00,                               // no RFF classifier
    0xdf, 0x12, 0xe6, 0xc7,             // CRC-32 of the bytes above, little-endian
];

/// [`GOLDEN`] as format version 1 (what the writer produced for it before version 3): version
/// byte 1, no RFF section, no trailer.
pub fn golden_v1() -> Vec<u8> {
    let mut v = GOLDEN[..GOLDEN.len() - 5].to_vec();
    v[4] = 1;
    v
}

#[test]
fn writer_matches_golden_bytes() {
    let bytes = small_policy().to_bytes().unwrap();
    assert_eq!(bytes, GOLDEN);
}

/// [`GOLDEN`] as format version 4 with the stuck escape on: version byte 4, the `greedy`
/// byte 1 after `sampling` (byte 12), the rest as version 3 and the CRC-32 of the new bytes.
pub fn golden_v4_escape() -> Vec<u8> {
    let mut v = GOLDEN[..GOLDEN.len() - 4].to_vec();
    v[4] = 4;
    v.insert(13, 0x01);
    let crc = pearl_core::checksum::trailer(&v);
    v.extend_from_slice(&crc);
    v
}

#[test]
fn stuck_escape_writes_version_4_with_the_greedy_byte() {
    let mut draft = small_policy();
    draft.stuck_escape = true;
    let bytes = draft.to_bytes().unwrap();
    assert_eq!(bytes, golden_v4_escape());
    let p = Policy::from_bytes(&bytes).unwrap();
    assert_eq!(p.version(), 4);
    assert!(p.stuck_escape());
    assert!(!Policy::from_bytes(GOLDEN).unwrap().stuck_escape());
    // The same tree acts the same way: the switch is a rollout's, not a decision's.
    let v3 = Policy::from_bytes(GOLDEN).unwrap();
    for o in [[0.75, 0.0], [0.25, 1.0], [0.4, 0.0]] {
        assert_eq!(p.act(&o), v3.act(&o));
    }
    // Unknown greedy bits are refused, as is a version-4 blob without its byte.
    let mut bad = golden_v4_escape();
    bad[13] = 0x03;
    let n = bad.len() - 4;
    bad.truncate(n);
    bad.extend_from_slice(&pearl_core::checksum::trailer(&bad));
    assert_eq!(
        Policy::from_bytes(&bad).unwrap_err(),
        DecodeError::BadValue(Section::Header, 1)
    );
    let mut short = GOLDEN[..GOLDEN.len() - 4].to_vec();
    short[4] = 4;
    short.extend_from_slice(&pearl_core::checksum::trailer(&short));
    assert!(Policy::from_bytes(&short).is_err());
    // upgrade_policy leaves version 4 alone.
    assert_eq!(pearl_host::export::upgrade_policy(&bytes).unwrap(), bytes);
}

#[test]
fn golden_bytes_decode_and_act() {
    let p = Policy::from_bytes(GOLDEN).unwrap();
    assert_eq!(
        (
            p.num_nodes(),
            p.num_leaves(),
            p.num_classifiers(),
            p.depth()
        ),
        (5, 3, 1, 2)
    );
    for arith in [Arith::F32, Arith::Fixed] {
        let act = |o: &[f64]| p.act_with(o, arith, Sampling::Midpoint, None);
        assert_eq!(act(&[0.75, 0.0]), Action::new(2));
        assert_eq!(act(&[0.25, 1.0]), Action::with1(0, -0.5));
        assert_eq!(act(&[0.4, 0.0]), Action::with2(1, 1.0, 1.5));
    }
}

/// A policy with one RFF split on x: `z = √2·cos(π·x)`, class 0 scores `z` (label 0), class 1
/// `−z` (label 1, box `[0, 0.5)`).
pub fn small_rff_policy() -> PolicyDraft {
    PolicyDraft {
        // Office, default options: tag 0, settings [1, 0, 0] (the envs' encoding, pinned by
        // the golden bytes).
        domain: Domain::Office.tag(),
        settings: DomainOptions::default().settings_bytes().to_vec(),
        horizon: 10,
        sampling: Sampling::Midpoint,
        vars: vec![(VarKind::Continuous, 0.0, 1.0)],
        actions: vec![vec![], vec![(ParamKind::Real, 0.0, 1.0)]],
        nodes: vec![
            DraftNode::Rff {
                classifier: 0,
                first_child: 1,
                n_children: 2,
            },
            DraftNode::Leaf {
                label: 0,
                lo: vec![],
                hi: vec![],
                closed: vec![],
            },
            DraftNode::Leaf {
                label: 1,
                lo: vec![0.0],
                hi: vec![0.5],
                closed: vec![false],
            },
        ],
        classifiers: vec![],
        rff: vec![DraftRff {
            vars: vec![0],
            offset: vec![0.0],
            scale: vec![1.0],
            projection: vec![vec![std::f32::consts::PI]],
            phase: vec![0.0],
            amplitude: std::f32::consts::SQRT_2,
            weights: vec![vec![1.0], vec![-1.0]],
            bias: vec![0.0, 0.0],
        }],
        stuck_escape: false,
    }
}

/// Format version 3 of [`small_rff_policy`].
#[rustfmt::skip]
pub const GOLDEN_RFF: &[u8] = &[
    0x50, 0x52, 0x4c, 0x50,             // magic "PRLP"
    0x03,                               // version 3
    0x00,                               // domain tag 0
    0x03, 0x01, 0x00, 0x00,             // settings: 3 bytes
    0x0a,                               // horizon 10
    0x01,                               // sampling: midpoint
    0x01,                               // 1 state variable:
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f, //   continuous [0, 1]
    0x02,                               // 2 labels:
    0x00,                               //   0: no parameter
    0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f, //   1: real [0, 1]
    0x03,                               // 3 nodes:
    0x03, 0x02, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, //   RFF split, 2 children from 1, rff 0
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, //   leaf, label 0
    0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, //   leaf, label 1, box 0
    0x00,                               // no split
    0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x3f, // 2 box values: 0, 0.5
    0x00,                               // no linear classifier
    0x01, 0x00,                         // 1 classifier var: 0
    0x09,                               // 9 classifier values:
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x80, 0x3f, //   offset 0, scale 1
    0xdb, 0x0f, 0x49, 0x40,             //   projection π
    0x00, 0x00, 0x00, 0x00,             //   phase 0
    0xf3, 0x04, 0xb5, 0x3f,             //   amplitude √2
    0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x80, 0xbf, //   weights 1 | -1
    0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, //   biases 0, 0
    0x01,                               // 1 RFF classifier:
    0x01, 0x01, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // 1 feature, 1 random
                                        //   feature, 2 classes, vars from 0, values from 0
    0x2d, 0xd5, 0xc4, 0x27,             // CRC-32 of the bytes above, little-endian
];

/// [`GOLDEN_RFF`] as format version 2 (what the writer produced for it before version 3).
pub fn golden_v2() -> Vec<u8> {
    let mut v = GOLDEN_RFF[..GOLDEN_RFF.len() - 4].to_vec();
    v[4] = 2;
    v
}

#[test]
fn old_versions_decode_alike_and_upgrade_to_the_goldens() {
    for (old, new) in [(golden_v1(), GOLDEN), (golden_v2(), GOLDEN_RFF)] {
        let p = Policy::from_bytes(&old).unwrap();
        let q = Policy::from_bytes(new).unwrap();
        assert_eq!((p.version(), q.version()), (old[4].into(), 3));
        assert_eq!(p.num_nodes(), q.num_nodes());
        for x in [0.1, 0.3, 0.49, 0.5, 0.8] {
            for flag in [0.0, 1.0] {
                let obs = [x, flag];
                assert_eq!(p.act(&obs), q.act(&obs));
            }
        }
        assert_eq!(upgrade_policy(&old).unwrap(), new);
        assert_eq!(upgrade_policy(new).unwrap(), new);
    }
    assert!(upgrade_policy(&golden_v1()[..20]).is_err());
}

#[test]
fn writer_matches_golden_rff_bytes() {
    let bytes = small_rff_policy().to_bytes().unwrap();
    assert_eq!(bytes, GOLDEN_RFF);
    let p = Policy::from_bytes(&bytes).unwrap();
    for arith in [Arith::F32, Arith::Fixed] {
        let act = |o: &[f64]| p.act_with(o, arith, Sampling::Midpoint, None);
        assert_eq!(act(&[0.2]), Action::new(0));
        assert_eq!(act(&[0.8]), Action::with1(1, 0.25));
    }
}

/// The domain tag and settings bytes of a policy blob, read from its header by the format's
/// layout (`pearl_core::policy`: the magic, the version as a one-byte varint, the domain
/// byte, the settings' length as a one-byte varint, the settings), independently of the
/// reader.
fn header(blob: &[u8]) -> (u8, &[u8]) {
    let magic = pearl_core::policy::MAGIC;
    assert_eq!(
        blob.get(..magic.len()),
        Some(&magic[..]),
        "not a policy blob"
    );
    assert_eq!(
        blob.get(magic.len()).copied(),
        Some(pearl_core::policy::CHECKSUM_VERSION as u8)
    );
    let domain = blob[magic.len() + 1];
    let n = usize::from(blob[magic.len() + 2]);
    assert!(n < 0x80, "one-byte varint");
    let start = magic.len() + 3;
    (domain, &blob[start..start + n])
}

/// The domain tag and settings bytes of the goldens and of the committed firmware blobs, as
/// the header holds them and as the reader returns them, read back through the envs' decoding (`Domain::from_tag`, `DomainOptions::from_settings`) and
/// re-encoded to the same bytes.
#[test]
fn golden_and_firmware_blobs_name_their_domain_through_the_envs_encoding() {
    let office = DomainOptions::default();
    for (name, blob, domain) in [
        ("GOLDEN", GOLDEN, Domain::Office),
        ("GOLDEN_RFF", GOLDEN_RFF, Domain::Office),
        (
            "office.bin",
            &include_bytes!("../../firmware/policies/office.bin")[..],
            Domain::Office,
        ),
        (
            "office_rff.bin",
            &include_bytes!("../../firmware/policies/office_rff.bin")[..],
            Domain::Office,
        ),
        (
            "pinball.bin",
            &include_bytes!("../../firmware/policies/pinball.bin")[..],
            Domain::Pinball,
        ),
    ] {
        let p = Policy::from_bytes(blob).unwrap();
        assert_eq!(header(blob), (p.domain(), p.settings()), "{name}");
        assert_eq!(Domain::from_tag(p.domain()), Some(domain), "{name}");
        assert_eq!(p.domain(), domain.tag(), "{name}");
        let opts = DomainOptions::from_settings(p.settings());
        assert_eq!(opts, Some(office), "{name}");
        assert_eq!(p.settings(), &office.settings_bytes()[..], "{name}");
    }
}
