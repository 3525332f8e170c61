//! Integrity of every blob pearl writes, and loaders that hostile files cannot fool (issue #12,
//! items 1–3), on real blobs of a short Office trial:
//!
//! - a flipped bit is refused with a checksum error, for each blob kind: the policy
//!   (`policy.bin`), the end-of-trial model (`model.bin`) and the resumable checkpoint (a model
//!   at a refinement boundary), through the library and through the `pearl` binary, whose message
//!   names the file and says to write it again;
//! - a crafted 50-node model whose splits share children (a DAG: 2^24 root-to-leaf paths) with a
//!   valid checksum is refused quickly, with a message naming the node, through the path `pearl
//!   tree` uses;
//! - proptests over the real model and checkpoint: bit flips, truncations and random bytes are
//!   refused; structural mutations with a recomputed checksum (bytes or fields) are refused
//!   or load into a model whose walks (`pearl tree`'s DOT, restore) end, without a panic;
//! - this file is built with integer overflow checks (the workspace's release profile turns them
//!   on for pearl-core and pearl-host), checked by the first test.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use pearl_core::checksum::crc32;
use pearl_core::policy::{DecodeError, Policy};
use pearl_core::tree::{MAX_AXIS_VARS, Node, NodeId};
use pearl_host::config::{Config, Domain, Variant};
use pearl_host::learner::OwnedStorage;
use pearl_host::model::ModelDump;
use pearl_host::presets::{self, Family};
use pearl_host::tree_dot::{self, DotOptions};
use pearl_host::trial::{
    MODEL_FILE, POLICY_FILE, TrialOutput, make_env, run_trial, run_trial_until, storage_sizes,
};
use proptest::prelude::*;

/// Office uniform, 300 episodes, refinement every 100: small blobs, a few refinements.
fn config() -> Config {
    let mut cfg = presets::find(Family::PaperTables, Domain::Office, Variant::Uniform)
        .expect("preset")
        .resolve(&[])
        .expect("valid preset");
    cfg.episodes = 300;
    cfg.n_refine = 100;
    cfg.eval_every = 100;
    cfg.eval_episodes = 5;
    cfg
}

fn artifact(out: &TrialOutput, name: &str) -> Vec<u8> {
    out.artifacts
        .iter()
        .find(|(n, _)| n == name)
        .expect("artifact")
        .1
        .clone()
}

/// The blobs of trial 5: its policy and end model, and its checkpoint after episode 200.
struct Blobs {
    cfg: Config,
    policy: Vec<u8>,
    model: Vec<u8>,
    checkpoint: Vec<u8>,
}

fn blobs() -> &'static Blobs {
    static B: OnceLock<Blobs> = OnceLock::new();
    B.get_or_init(|| {
        let cfg = config();
        let full = run_trial(&cfg, 5, &mut |_| {}).expect("trial");
        let part = run_trial_until(&cfg, 5, 200, &mut |_| {}).expect("first part");
        Blobs {
            policy: artifact(&full, POLICY_FILE),
            model: artifact(&full, MODEL_FILE),
            checkpoint: artifact(&part, MODEL_FILE),
            cfg,
        }
    })
}

/// `body` with its CRC-32 trailer (what a hostile writer does).
fn seal(body: &[u8]) -> Vec<u8> {
    let mut v = body.to_vec();
    v.extend_from_slice(&crc32(body).to_le_bytes());
    v
}

/// Decodes and restores (no learning) as `pearl resume` does.
fn restore(cfg: &Config, bytes: &[u8]) -> Result<u32, String> {
    let model = ModelDump::from_bytes(bytes)?;
    let env = make_env(cfg).map_err(|e| e.message)?;
    let mut storage = OwnedStorage::<f32>::new(&storage_sizes(cfg));
    let (agent, _) = model.restore(cfg, &env, &mut storage)?;
    Ok(agent.episodes())
}

/// What `pearl tree` does with a model that loaded: its DOT graph, whose walks must end (and
/// draw no more than the model holds).
fn walk(m: &ModelDump) {
    let dot = tree_dot::to_dot(m, &DotOptions::default());
    assert!(dot.shown_leaves <= m.nodes.len());
    assert!(dot.shown_actions <= m.apt.len());
    for leaf in tree_dot::leaves(m) {
        assert!(tree_dot::leaf_actions(m, leaf).len() <= m.apt.len());
    }
}

/// Bits to flip in a blob: every bit of its first and last 16 bytes, and `n` more spread over it
/// by a fixed stride.
fn some_bits(len: usize, n: usize) -> Vec<usize> {
    let mut bits: Vec<usize> = (0..128.min(len * 8)).collect();
    bits.extend((len * 8).saturating_sub(128)..len * 8);
    let stride = (len * 8 / n.max(1)).max(1) | 1;
    bits.extend((0..len * 8).step_by(stride));
    bits
}

fn flip(bytes: &[u8], bit: usize) -> Vec<u8> {
    let mut v = bytes.to_vec();
    v[bit / 8] ^= 1 << (bit % 8);
    v
}

#[test]
fn this_file_runs_with_overflow_checks() {
    let x = std::hint::black_box(i64::MIN);
    assert!(
        std::panic::catch_unwind(|| x - 1).is_err(),
        "integer overflow checks are off: the loader tests must run with them"
    );
}

#[test]
fn every_flipped_bit_of_the_policy_is_refused() {
    let b = blobs();
    let p = Policy::from_bytes(&b.policy).expect("the policy decodes");
    assert_eq!(p.version(), 3);
    // Every bit (a few KB).
    for bit in 0..b.policy.len() * 8 {
        let v = flip(&b.policy, bit);
        let e = Policy::from_bytes(&v);
        assert!(e.is_err(), "bit {bit} accepted");
        if bit >= 40 {
            assert!(
                matches!(e, Err(DecodeError::ChecksumMismatch { .. })),
                "bit {bit}: {e:?}"
            );
        }
    }
}

#[test]
fn flipped_bits_of_model_and_checkpoint_are_refused() {
    let b = blobs();
    for (what, bytes) in [("model", &b.model), ("checkpoint", &b.checkpoint)] {
        let good = ModelDump::from_bytes(bytes).expect("decodes");
        if what == "checkpoint" {
            assert!(good.agent.at_boundary && !good.memo.is_empty());
            assert_eq!(restore(&b.cfg, bytes), Ok(200));
        }
        let bits = some_bits(bytes.len(), 400);
        for &bit in &bits {
            let e = ModelDump::from_bytes(&flip(bytes, bit)).err();
            let e = e.unwrap_or_else(|| panic!("{what}: bit {bit} accepted"));
            // Outside the magic and the version, the checksum refuses it.
            if bit >= 40 {
                assert!(e.contains("checksum mismatch"), "{what}, bit {bit}: {e}");
            }
        }
        eprintln!(
            "{what}: {} bytes, {} single-bit flips refused",
            bytes.len(),
            bits.len()
        );
    }
    // Through the resume path.
    let e = restore(&b.cfg, &flip(&b.checkpoint, 8 * 100 + 3)).unwrap_err();
    assert!(e.contains("checksum mismatch"), "{e}");
}

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("integrity-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("trial_0")).expect("scratch dir");
    dir
}

fn pearl(args: &[&str]) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_pearl"))
        .args(args)
        .output()
        .expect("run pearl");
    (
        o.status.success(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        ),
    )
}

#[test]
fn the_binary_names_the_damaged_file_and_what_to_do() {
    let b = blobs();
    let dir = scratch("cli");
    let policy = dir.join("trial_0").join(POLICY_FILE);
    let model = dir.join("trial_0").join(MODEL_FILE);
    std::fs::write(&policy, flip(&b.policy, 8 * 60 + 1)).unwrap();
    std::fs::write(&model, flip(&b.model, 8 * 300 + 6)).unwrap();
    let s = |p: &Path| p.to_str().unwrap().to_string();

    let (ok, text) = pearl(&["rollout", &s(&policy), "--episodes", "1"]);
    assert!(!ok);
    assert!(text.contains(&s(&policy)), "{text}");
    assert!(
        text.contains("checksum mismatch") && text.contains("export it again"),
        "{text}"
    );

    let out = dir.join("tree.dot");
    let (ok, text) = pearl(&["tree", &s(&dir), "--out", &s(&out)]);
    assert!(!ok);
    assert!(text.contains(&s(&model)), "{text}");
    assert!(
        text.contains("checksum mismatch") && text.contains("write it again"),
        "{text}"
    );
    assert!(!out.exists());
}

/// A 50-node SPA-CAT whose splits share children: nodes `2k+1` and `2k+2` both split into
/// `2k+3, 2k+4` (24 levels, 2^24 root-to-leaf paths; the children name the first parent).
fn dag_nodes() -> Vec<Node> {
    let axis = |parent: u16, first: u16| Node::Axis {
        parent: NodeId(parent),
        first_child: NodeId(first),
        n_vars: 1,
        vars: [0; MAX_AXIS_VARS],
        mids: [0.5; MAX_AXIS_VARS],
    };
    let mut nodes = vec![axis(u16::MAX, 1)];
    for k in 0..24u16 {
        let parent = if k == 0 { 0 } else { 2 * k - 1 };
        if k < 23 {
            nodes.push(axis(parent, 2 * k + 3));
            nodes.push(axis(parent, 2 * k + 3));
        } else {
            for _ in 0..2 {
                nodes.push(Node::Leaf {
                    parent: NodeId(parent),
                    data: pearl_core::tree::LeafData::EMPTY,
                });
            }
        }
    }
    nodes.push(Node::Leaf {
        parent: NodeId(0),
        data: pearl_core::tree::LeafData::EMPTY,
    });
    nodes
}

#[test]
fn a_dag_model_is_refused_quickly_by_pearl_tree() {
    let b = blobs();
    let mut m = ModelDump::from_bytes(&b.model).expect("decodes");
    m.nodes = dag_nodes();
    assert_eq!(m.nodes.len(), 50);
    // Written by the real writer: a valid checksum, only the structure is wrong.
    let bytes = m.to_bytes().expect("bytes");
    let dir = scratch("dag");
    std::fs::write(dir.join("trial_0").join(MODEL_FILE), &bytes).unwrap();

    let t = Instant::now();
    let e = tree_dot::read_model(&dir, 0).unwrap_err().to_string();
    let took = t.elapsed();
    assert!(
        e.contains("not trees") && e.contains("SPA-CAT node 2"),
        "{e}"
    );
    assert!(e.contains(MODEL_FILE), "{e}");
    assert!(took < Duration::from_secs(1), "{took:?}");

    // And through the binary.
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let t = Instant::now();
    let (ok, text) = pearl(&["tree", &s(&dir), "--out", &s(&dir.join("t.dot"))]);
    assert!(!ok && text.contains("SPA-CAT node 2"), "{text}");
    assert!(t.elapsed() < Duration::from_secs(10), "{:?}", t.elapsed());
    eprintln!("DAG refused in {took:?}: {e}");
}

#[test]
fn crafted_apt_dag_and_bad_links_are_refused() {
    let b = blobs();
    let good = ModelDump::from_bytes(&b.checkpoint).expect("decodes");
    let check = |m: &ModelDump| ModelDump::from_bytes(&m.to_bytes().expect("bytes"));
    assert!(check(&good).is_ok());
    // One Q value too few.
    let mut m = good.clone();
    m.q.pop();
    assert!(check(&m).unwrap_err().contains("Q values"));
    // An APT node moved onto another's slot (two parents' ranges meet, or a root is lost).
    let mut m = good.clone();
    let split = m
        .apt
        .iter()
        .position(|a| a.children().is_some())
        .expect("an APT split");
    let other = m
        .apt
        .iter()
        .rposition(|a| a.children().is_some())
        .expect("an APT split");
    if split != other {
        m.apt[other] = m.apt[split];
        let e = check(&m).unwrap_err();
        assert!(e.contains("APT node") || e.contains("APT record"), "{e}");
    }
    // Two leaves sharing their APTs.
    let mut m = good.clone();
    let leaves: Vec<usize> = m
        .nodes
        .iter()
        .enumerate()
        .filter(|(_, n)| n.is_leaf())
        .map(|(i, _)| i)
        .collect();
    assert!(leaves.len() >= 2);
    let first_data = match m.nodes[leaves[0]] {
        Node::Leaf { data, .. } => data,
        _ => unreachable!(),
    };
    if let Node::Leaf { data, .. } = &mut m.nodes[leaves[1]] {
        *data = first_data;
    }
    let e = check(&m).unwrap_err();
    assert!(e.contains(&format!("leaf {}", leaves[1])), "{e}");
}

/// The real model or checkpoint, by index.
fn real(which: bool) -> &'static [u8] {
    let b = blobs();
    if which { &b.checkpoint } else { &b.model }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Damage without a recomputed checksum is always refused: flipped bits, truncation,
    /// random bytes.
    #[test]
    fn damaged_models_are_refused(
        which in any::<bool>(),
        bits in prop::collection::vec(any::<prop::sample::Index>(), 1..4),
        cut in any::<prop::sample::Index>(),
        random in prop::collection::vec(any::<u8>(), 0..64),
    ) {
        let bytes = real(which);
        let mut v = bytes.to_vec();
        for i in &bits {
            let bit = i.index(v.len() * 8);
            v[bit / 8] ^= 1 << (bit % 8);
        }
        if v != bytes {
            prop_assert!(ModelDump::from_bytes(&v).is_err());
        }
        let n = cut.index(bytes.len());
        prop_assert!(ModelDump::from_bytes(&bytes[..n]).is_err());
        let mut r = bytes[..8.min(bytes.len())].to_vec();
        r.extend_from_slice(&random);
        prop_assert!(ModelDump::from_bytes(&r).is_err());
    }

    /// A hostile writer recomputes the checksum: byte edits of the body are refused or give a
    /// model whose walks end; restoring it never panics.
    #[test]
    fn resealed_byte_edits_are_refused_or_walk(
        which in any::<bool>(),
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
        cut in proptest::option::of(any::<prop::sample::Index>()),
    ) {
        let bytes = real(which);
        let mut body = bytes[..bytes.len() - 4].to_vec();
        for (i, x) in &edits {
            let k = i.index(body.len());
            body[k] = *x;
        }
        if let Some(c) = cut {
            body.truncate(c.index(body.len() + 1));
        }
        let v = seal(&body);
        if let Ok(m) = ModelDump::from_bytes(&v) {
            walk(&m);
            let _ = restore(&blobs().cfg, &v);
        }
    }

    /// Field edits of the links (parents, first children, split counts, leaf roots) with a
    /// valid checksum: refused, or the walks end; never a panic.
    #[test]
    fn resealed_link_edits_are_refused_or_walk(
        which in any::<bool>(),
        edits in prop::collection::vec(
            (any::<prop::sample::Index>(), 0u8..4, any::<u16>()), 1..4),
    ) {
        let mut m = ModelDump::from_bytes(real(which)).expect("decodes");
        for (i, field, x) in &edits {
            let k = i.index(m.nodes.len());
            match (&mut m.nodes[k], field) {
                (Node::Leaf { parent, .. } | Node::Axis { parent, .. }, 0) => parent.0 = *x,
                (Node::Axis { first_child, .. }, 1) => first_child.0 = *x,
                (Node::Axis { n_vars, .. }, 2) => *n_vars = (*x % 6) as u8,
                (Node::Leaf { data, .. }, _) => data.first_action.0 = u32::from(*x),
                _ => {}
            }
        }
        let v = m.to_bytes().expect("bytes");
        if let Ok(m) = ModelDump::from_bytes(&v) {
            walk(&m);
            let _ = restore(&blobs().cfg, &v);
        }
    }
}
