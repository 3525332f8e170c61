//! Unit tests of the SPA-CAT arena, its splits and its restore checks.

use super::*;
use crate::space::Var;
use std::vec;

fn space() -> StateSpace {
    StateSpace::new(&[
        Var::continuous(0.0, 1.0),
        Var::integer(0.0, 3.0),
        Var::flag(),
    ])
    .unwrap()
}

/// A 50-node "tree" whose splits share children: nodes `2k+1` and `2k+2` both split into
/// `2k+3, 2k+4` (24 levels, 2^24 root-to-leaf paths), each child naming the first of its
/// two parents. A walk that trusts the child ranges takes exponential time.
fn dag_nodes() -> vec::Vec<Node> {
    let axis = |parent: u16, first: u16| Node::Axis {
        parent: NodeId(parent),
        first_child: NodeId(first),
        n_vars: 1,
        vars: [0; MAX_AXIS_VARS],
        mids: [0.5; MAX_AXIS_VARS],
    };
    let mut nodes = vec![axis(u16::MAX, 1)];
    for k in 0..24u16 {
        // Both children of level k (ids 2k+1, 2k+2) have parent 2k-1 (or the root).
        let parent = if k == 0 { 0 } else { 2 * k - 1 };
        if k < 23 {
            nodes.push(axis(parent, 2 * k + 3));
            nodes.push(axis(parent, 2 * k + 3));
        } else {
            for _ in 0..2 {
                nodes.push(Node::Leaf {
                    parent: NodeId(parent),
                    data: LeafData::EMPTY,
                });
            }
        }
    }
    nodes.push(Node::Leaf {
        parent: NodeId(0),
        data: LeafData::EMPTY,
    });
    nodes
}

#[test]
fn a_dag_is_refused_before_any_walk() {
    let mut nodes = dag_nodes();
    assert_eq!(nodes.len(), 50);
    // Node 2 (the second parent of nodes 3 and 4) is the first whose links are wrong: its
    // children name node 1, and node 2's own parent 0 holds it.
    assert_eq!(check_structure(&nodes), Err(RestoreError::Node(2)));
    let s = StateSpace::new(&[Var::continuous(0.0, 1.0)]).unwrap();
    let used = nodes.len();
    // The restore path refuses it too (here already at node 1, whose split value is not
    // the one `bisect` computes; a walk up the parents, linear).
    assert!(matches!(
        SpaCat::from_parts(&s, &mut nodes, &mut [], used, 0, SplitRule::DEFAULT).err(),
        Some(RestoreError::Node(_))
    ));
}

#[test]
fn structure_check_accepts_real_trees_and_names_each_defect() {
    let s = space();
    let mut nodes = vec![Node::EMPTY; 32];
    let mut t = SpaCat::new(&s, &mut nodes, &mut []).unwrap();
    let ch = t.bisect(NodeId::ROOT, &[0, 1]).unwrap();
    t.bisect(ch.first, &[0]).unwrap();
    t.bisect(NodeId(ch.first.0 + 2), &[1, 2]).unwrap();
    let saved: vec::Vec<Node> = t.nodes().to_vec();
    assert_eq!(check_structure(&saved), Ok(t.num_leaves() as u16));
    assert_eq!(
        check_structure(&[]),
        Err(RestoreError::TooSmall(Arena::Nodes))
    );

    let with = |i: usize, f: &dyn Fn(&mut Node)| {
        let mut v = saved.clone();
        f(&mut v[i]);
        check_structure(&v)
    };
    let set_parent = |p: u16| {
        move |n: &mut Node| {
            if let Node::Leaf { parent, .. } | Node::Axis { parent, .. } = n {
                *parent = NodeId(p);
            }
        }
    };
    // A root with a parent; a child pointing at itself (a cycle) or at a later node: found
    // at its parent (the root), whose child no longer names it, the first bad link.
    assert_eq!(with(0, &set_parent(3)), Err(RestoreError::Node(0)));
    assert_eq!(with(3, &set_parent(3)), Err(RestoreError::Node(0)));
    assert_eq!(with(3, &set_parent(7)), Err(RestoreError::Node(0)));
    // A child of node 1 (nodes 5, 6) naming the root, which does not hold it.
    assert_eq!(with(5, &set_parent(0)), Err(RestoreError::Node(1)));
    // Two splits owning the same children: node 1's range moved onto the root's.
    let first = |c: u16| {
        move |n: &mut Node| {
            if let Node::Axis { first_child, .. } = n {
                *first_child = NodeId(c);
            }
        }
    };
    assert_eq!(with(1, &first(1)), Err(RestoreError::Node(1)));
    assert_eq!(with(1, &first(2)), Err(RestoreError::Node(1)));
    // A range past the end; an empty slot; an axis split with 0 or 5 variables.
    assert_eq!(with(1, &first(u16::MAX - 1)), Err(RestoreError::Node(1)));
    assert_eq!(with(2, &|n| *n = Node::Empty), Err(RestoreError::Node(0)));
    for bad in [0u8, 5] {
        let nv = move |n: &mut Node| {
            if let Node::Axis { n_vars, .. } = n {
                *n_vars = bad;
            }
        };
        assert!(with(0, &nv).is_err());
    }
    // Unreachable nodes: a second root.
    assert_eq!(with(3, &set_parent(u16::MAX)), Err(RestoreError::Node(0)));
}

#[test]
fn sizes() {
    assert_eq!(core::mem::size_of::<Node>(), 28);
    assert_eq!(core::mem::size_of::<LinearClassifier>(), 1864);
    assert_eq!(core::mem::size_of::<RffClassifier>(), 5512);
}

#[test]
fn zero_capacity_is_an_error() {
    let s = space();
    let mut nodes: [Node; 0] = [];
    assert_eq!(
        SpaCat::new(&s, &mut nodes, &mut []).err(),
        Some(NewError::TooSmall(Arena::Nodes))
    );
}

#[test]
fn bisect_and_lookup_with_boundaries() {
    let s = space();
    let mut nodes = vec![Node::EMPTY; 16];
    let mut t = SpaCat::new(&s, &mut nodes, &mut []).unwrap();
    let ch = t.bisect(NodeId::ROOT, &[0, 1]).unwrap();
    assert_eq!(ch.len, 4);
    assert_eq!(t.num_leaves(), 4);
    // x at the midpoint goes up; city 2 = split value m+1 with m = 1.
    assert_eq!(t.lookup(&[0.5, 2.0, 0.0]), NodeId(ch.first.0 + 3));
    assert_eq!(t.lookup(&[0.4999, 1.0, 0.0]), ch.first);
    // Upper bound of the space is inclusive; outside values are clamped.
    assert_eq!(t.lookup(&[1.0, 3.0, 1.0]), NodeId(ch.first.0 + 3));
    assert_eq!(t.lookup(&[7.0, -3.0, 1.0]), NodeId(ch.first.0 + 1));
    assert_eq!(t.lookup(&[f32::NAN, f32::NAN, 1.0]), ch.first);
    let b = t.state_box(NodeId(ch.first.0 + 1)).unwrap();
    assert_eq!((b.lo[0], b.hi[0]), (0.5, 1.0));
    assert_eq!((b.lo[1], b.hi[1]), (0.0, 2.0));
    assert_eq!(b.closed & 0b11, 0b01);
    // City box {0,1}: refinable once more; then {0} is not.
    let lower = NodeId(ch.first.0);
    assert!(t.is_refinable_var(lower, 1));
    let ch2 = t.bisect(lower, &[1]).unwrap();
    assert!(!t.is_refinable_var(ch2.first, 1));
    assert_eq!(t.bisect(ch2.first, &[1]), Err(RefineError::NotRefinable));
    assert_eq!(t.bisect(lower, &[0]), Err(RefineError::NotALeaf));
    assert_eq!(
        t.bisect(ch2.first, &[0, 0]),
        Err(RefineError::BadVariable(0))
    );
    assert_eq!(t.bisect(ch2.first, &[5]), Err(RefineError::BadVariable(5)));
}

#[test]
fn odd_integer_box_and_degenerate_top() {
    // {2, 3} closed at 3: split at 3 gives [2,3) = {2} and [3,3] = {3}.
    let s = StateSpace::new(&[Var::integer(2.0, 3.0)]).unwrap();
    let mut nodes = vec![Node::EMPTY; 8];
    let mut t = SpaCat::new(&s, &mut nodes, &mut []).unwrap();
    let ch = t.bisect(NodeId::ROOT, &[0]).unwrap();
    assert_eq!(t.lookup(&[2.0]), ch.first);
    assert_eq!(t.lookup(&[3.0]), NodeId(ch.first.0 + 1));
    let lo = t.state_box(ch.first).unwrap();
    assert_eq!((lo.lo[0], lo.hi[0], lo.closed), (2.0, 3.0, 0));
    assert!(!t.is_refinable_var(ch.first, 0));
    assert!(!t.is_refinable_var(NodeId(ch.first.0 + 1), 0));
    // {0,1,2}: lower child {0,1}.
    assert_eq!(
        split_value(true, 0.0, 2.0, true, &SplitRule::DEFAULT),
        Some(2.0)
    );
    assert_eq!(
        split_value(true, 0.0, 2.0, false, &SplitRule::DEFAULT),
        Some(1.0)
    );
    assert_eq!(
        split_value(true, 0.0, 1.0, false, &SplitRule::DEFAULT),
        None
    );
}

#[test]
fn midpoint_rules() {
    let exact = SplitRule::DEFAULT;
    let r3 = SplitRule::new(0.001, Midpoint::Round3);
    assert_eq!(
        split_value(false, 0.0, 0.3337, false, &exact),
        Some(0.16685)
    );
    assert_eq!(split_value(false, 0.0, 0.3337, false, &r3), Some(0.167));
    // Too narrow.
    assert_eq!(split_value(false, 0.0, 0.001, false, &exact), None);
    assert_eq!(
        split_value(false, 0.0, 0.0011, false, &exact),
        Some(0.00055)
    );
    assert_eq!(split_value(false, 0.0, 0.0011, false, &r3), Some(0.001));
    // Round3 would give 0.0 (= lo): the exact midpoint is used.
    let fine = SplitRule::new(0.0001, Midpoint::Round3);
    assert_eq!(split_value(false, 0.0, 0.0009, false, &fine), Some(0.00045));
}

#[test]
fn full_arena_leaves_tree_unchanged() {
    let s = space();
    let mut nodes = vec![Node::EMPTY; 5];
    let mut t = SpaCat::new(&s, &mut nodes, &mut []).unwrap();
    t.bisect(NodeId::ROOT, &[0, 1]).unwrap();
    assert_eq!(t.free(), 0);
    let before: std::vec::Vec<Node> = t.nodes().to_vec();
    assert_eq!(
        t.bisect(NodeId(1), &[0]),
        Err(RefineError::Full(Arena::Nodes))
    );
    let mut clf = LinearClassifier::EMPTY;
    clf.n_classes = 2;
    assert_eq!(
        t.split_classifier(NodeId(1), &clf),
        Err(RefineError::Full(Arena::Classifiers))
    );
    assert_eq!(t.nodes(), &before[..]);
}

#[test]
fn classifier_split() {
    let s = space();
    let mut nodes = vec![Node::EMPTY; 8];
    let mut clfs = vec![LinearClassifier::EMPTY; 1];
    let mut t = SpaCat::new(&s, &mut nodes, &mut clfs).unwrap();
    let mut clf = LinearClassifier::EMPTY;
    clf.n_features = 1;
    clf.n_classes = 2;
    clf.vars[0] = 0;
    clf.scale[0] = 1.0;
    clf.weights[1][0] = 1.0;
    clf.bias[1] = -0.25; // class 1 iff x > 0.25
    let mut bad = clf.clone();
    bad.n_classes = 1;
    assert_eq!(
        t.split_classifier(NodeId::ROOT, &bad),
        Err(RefineError::BadClassifier)
    );
    let ch = t.split_classifier(NodeId::ROOT, &clf).unwrap();
    assert_eq!(t.lookup(&[0.1, 0.0, 0.0]), ch.first);
    assert_eq!(t.lookup(&[0.9, 0.0, 0.0]), NodeId(ch.first.0 + 1));
    assert_eq!(t.lookup(&[9.0, 0.0, 0.0]), NodeId(ch.first.0 + 1));
    assert_eq!(t.state_box(ch.first), Some(t.root_box()));
    assert_eq!(t.depth(ch.first), Some(1));
    assert_eq!(
        t.split_classifier(ch.first, &clf),
        Err(RefineError::Full(Arena::Classifiers))
    );
}

#[test]
fn rff_split_routes_every_state_to_one_child() {
    use crate::rng::Pcg32;
    use crate::svm::{Gamma, RffConfig, SvmConfig, SvmScratch, TrainSet, train_rff};
    let s = space();
    let mut nodes = vec![Node::EMPTY; 16];
    let mut clfs: [LinearClassifier; 0] = [];
    let mut t = SpaCat::new(&s, &mut nodes, &mut clfs).unwrap();
    // Without an RFF arena the split is refused and nothing changes.
    let mut rng = Pcg32::new(1, 1);
    // Train on a ring: class 1 iff |x − 0.5| < 0.2 (not linearly separable in x).
    let rows: std::vec::Vec<[f32; 3]> = (0..200)
        .map(|i| [i as f32 / 199.0, (i % 4) as f32, (i % 2) as f32])
        .collect();
    let labels: std::vec::Vec<u32> = rows
        .iter()
        .map(|r| u32::from((r[0] - 0.5).abs() < 0.2))
        .collect();
    let mut scratch = vec![SvmScratch::EMPTY; 200];
    let mut features = vec![0.0f32; 200 * crate::svm::MAX_RFF];
    let mut clf = RffClassifier::EMPTY;
    let cfg = RffConfig {
        components: 32,
        gamma: Gamma::Value(20.0),
    };
    train_rff(
        TrainSet {
            rows: &rows,
            n_vars: 3,
            labels: &labels,
        },
        &SvmConfig::new(),
        &cfg,
        &mut scratch,
        &mut features,
        &mut rng,
        &mut clf,
    )
    .unwrap();
    assert_eq!(
        t.split_rff(NodeId::ROOT, &clf),
        Err(RefineError::Full(Arena::Classifiers))
    );
    assert_eq!(t.len(), 1);
    let mut arena = vec![RffClassifier::EMPTY; 2];
    t.set_rff_storage(&mut arena);
    let ch = t.split_rff(NodeId::ROOT, &clf).unwrap();
    assert_eq!(ch.len, 2);
    assert_eq!(t.num_leaves(), 2);
    assert_eq!(t.rff_classifiers().len(), 1);
    // Every state reaches exactly one child, the one the classifier predicts, and both
    // children receive states.
    let mut hits = [0usize; 2];
    for i in 0..=1000 {
        let x = [i as f32 / 1000.0, 1.0, 0.0];
        let leaf = t.lookup(&x);
        assert!(ch.contains(leaf));
        assert_eq!(leaf.0 - ch.first.0, clf.predict(&x) as u16);
        hits[usize::from(leaf.0 - ch.first.0)] += 1;
    }
    assert!(hits[0] > 0 && hits[1] > 0, "{hits:?}");
    // A state outside the space still reaches a leaf.
    assert!(ch.contains(t.lookup(&[f32::NAN, 9.0, -1.0])));
}
