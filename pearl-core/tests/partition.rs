//! Property tests: after any sequence of random refinements (uniform bisections, linear
//! classifier splits and RFF classifier splits) the SPA-CAT and the APTs still
//! partition their spaces exactly (docs/algorithm.md §1), values carry over (§3.6), and a refused
//! refinement (full arena, unrefinable variable) leaves everything unchanged.
//!
//! Probe points sit exactly on the boundaries: at split values, one `f32`/`f64` step below
//! them, at lower bounds and at the global upper bound (inclusive), on every integer of integer
//! variables and parameters, and outside the space (clamped).

use pearl_core::abstraction::{Abstraction, Storage};
use pearl_core::apt::{ActionId, AptNode, ParamBox};
use pearl_core::rng::Pcg32;
use pearl_core::space::{
    Action, ActionSpace, ActionSpec, Param, ParamKind, StateSpace, Var, VarKind,
};
use pearl_core::svm::{LinearClassifier, MAX_RFF, RffClassifier};
use pearl_core::tree::{Children, Node, NodeId, RefineError, StateBox};
use proptest::prelude::*;

fn state_space() -> StateSpace {
    StateSpace::new(&[
        Var::continuous(-1.0, 2.0),
        Var::integer(0.0, 5.0),
        Var::flag(),
        Var::continuous(0.0, 0.004), // refinable twice with min_width 0.001
        Var::integer(-3.0, 4.0),
    ])
    .unwrap()
}

fn action_space() -> ActionSpace {
    ActionSpace::new(&[
        ActionSpec::new(&[]).unwrap(),
        ActionSpec::new(&[Param::real(-0.05, 0.0)]).unwrap(),
        ActionSpec::new(&[Param::integer(0.0, 3.0), Param::real(0.0, 40.0)]).unwrap(),
        ActionSpec::new(&[Param::integer(0.0, 6.0)]).unwrap(),
    ])
    .unwrap()
}

const N_VARS: usize = 5;

#[derive(Clone, Debug)]
enum Op {
    State { pick: usize, vars: Vec<usize> },
    Action { pick: usize },
    Classifier { pick: usize, classes: u8, seed: u64 },
    Rff { pick: usize, classes: u8, seed: u64 },
}

fn op(classifiers: bool) -> BoxedStrategy<Op> {
    let state = (any::<usize>(), prop::collection::vec(0..N_VARS, 1..=4))
        .prop_map(|(pick, vars)| Op::State { pick, vars });
    let action = any::<usize>().prop_map(|pick| Op::Action { pick });
    if classifiers {
        let clf = (any::<usize>(), 2u8..=4, any::<u64>()).prop_map(|(pick, classes, seed)| {
            Op::Classifier {
                pick,
                classes,
                seed,
            }
        });
        let rff =
            (any::<usize>(), 2u8..=4, any::<u64>()).prop_map(|(pick, classes, seed)| Op::Rff {
                pick,
                classes,
                seed,
            });
        prop_oneof![3 => state, 3 => action, 1 => clf, 1 => rff].boxed()
    } else {
        prop_oneof![state, action].boxed()
    }
}

struct Bufs {
    nodes: Vec<Node>,
    clfs: Vec<LinearClassifier>,
    rff: Vec<RffClassifier>,
    apt: Vec<AptNode>,
    q: Vec<f32>,
}

impl Bufs {
    fn new(nodes: usize, clfs: usize, apt: usize) -> Self {
        Bufs {
            nodes: vec![Node::EMPTY; nodes],
            clfs: vec![LinearClassifier::EMPTY; clfs],
            rff: vec![RffClassifier::EMPTY; clfs],
            apt: vec![AptNode::EMPTY; apt],
            q: vec![0.0; apt],
        }
    }
    fn storage(&mut self) -> Storage<'_, f32> {
        Storage {
            nodes: &mut self.nodes,
            classifiers: &mut self.clfs,
            actions: &mut self.apt,
            q: &mut self.q,
            rff: &mut self.rff,
        }
    }
}

/// Everything observable about an abstraction, to check that a refused refinement changed
/// nothing.
fn fingerprint(abs: &Abstraction<'_, f32>) -> (Vec<Node>, Vec<AptNode>, Vec<f32>, usize, usize) {
    (
        abs.tree().nodes().to_vec(),
        abs.apts().nodes().to_vec(),
        abs.q_values().to_vec(),
        abs.num_states(),
        abs.num_actions(),
    )
}

fn current_actions(abs: &Abstraction<'_, f32>) -> Vec<ActionId> {
    abs.leaves()
        .flat_map(|l| abs.actions(l).collect::<Vec<_>>())
        .collect()
}

/// 1–2 random input features over variables of `b`, normalised by the box like the SVM's:
/// fills `vars`, `offset` and `scale` and returns the feature count.
fn random_features(
    b: &StateBox,
    rng: &mut Pcg32,
    vars: &mut [u8],
    offset: &mut [f32],
    scale: &mut [f32],
) -> u8 {
    let nf = 1 + rng.below(2) as usize;
    for j in 0..nf {
        let v = rng.below(N_VARS as u32) as usize;
        vars[j] = v as u8;
        offset[j] = b.lo[v];
        let w = b.hi[v] - b.lo[v];
        scale[j] = if w > 0.0 { 1.0 / w } else { 0.0 };
    }
    nf as u8
}

/// A random linear classifier over 1–2 variables of `b`.
fn classifier(b: &StateBox, classes: u8, seed: u64) -> LinearClassifier {
    let mut rng = Pcg32::new(seed, 9);
    let mut clf = LinearClassifier::EMPTY;
    clf.n_classes = classes;
    clf.n_features = random_features(b, &mut rng, &mut clf.vars, &mut clf.offset, &mut clf.scale);
    for c in 0..usize::from(classes) {
        for j in 0..usize::from(clf.n_features) {
            clf.weights[c][j] = rng.uniform(-2.0, 2.0) as f32;
        }
        clf.bias[c] = rng.uniform(-1.0, 1.0) as f32;
    }
    clf
}

/// A random RFF classifier over 1–2 variables of `b` with 1–8 random features (wide frequencies,
/// so that a class region can be several disjoint pieces of the box).
fn rff_classifier(b: &StateBox, classes: u8, seed: u64) -> RffClassifier {
    let mut rng = Pcg32::new(seed, 10);
    let mut clf = RffClassifier::EMPTY;
    clf.n_classes = classes;
    clf.n_features = random_features(b, &mut rng, &mut clf.vars, &mut clf.offset, &mut clf.scale);
    clf.n_components = (1 + rng.below(8) as u8).min(MAX_RFF as u8);
    for k in 0..usize::from(clf.n_components) {
        for j in 0..usize::from(clf.n_features) {
            clf.projection[k][j] = rng.uniform(-8.0, 8.0) as f32;
        }
        clf.phase[k] = rng.uniform(0.0, core::f64::consts::TAU) as f32;
        for c in 0..usize::from(classes) {
            clf.weights[c][k] = rng.uniform(-2.0, 2.0) as f32;
        }
    }
    for c in 0..usize::from(classes) {
        clf.bias[c] = rng.uniform(-0.5, 0.5) as f32;
    }
    clf
}

/// Applies one operation, checking its effect (value carry-over, or no change on error).
fn apply(abs: &mut Abstraction<'_, f32>, op: &Op, rng: &mut Pcg32) {
    match op {
        Op::State { pick, vars } => {
            let leaves: Vec<NodeId> = abs.leaves().collect();
            let leaf = leaves[pick % leaves.len()];
            let mut vs: Vec<usize> = Vec::new();
            for &v in vars {
                if !vs.contains(&v) {
                    vs.push(v);
                }
            }
            let all_refinable = vs.iter().all(|&v| abs.is_refinable_var(leaf, v));
            let parent_q: Vec<f32> = abs.actions(leaf).map(|a| abs.q(a)).collect();
            let before = fingerprint(abs);
            match abs.bisect_state(leaf, &vs) {
                Ok(ch) => {
                    assert!(all_refinable);
                    assert_eq!(usize::from(ch.len), 1 << vs.len());
                    assert_eq!(abs.num_states(), before.3 + usize::from(ch.len) - 1);
                    for c in ch.iter() {
                        let q: Vec<f32> = abs.actions(c).map(|a| abs.q(a)).collect();
                        assert_eq!(q, parent_q, "child {c:?} did not inherit the Q row");
                    }
                    assert!(!abs.is_state(leaf));
                }
                Err(e) => {
                    if !all_refinable {
                        assert_eq!(e, RefineError::NotRefinable);
                    } else {
                        assert!(matches!(e, RefineError::Full(_)), "{e:?}");
                    }
                    assert_eq!(fingerprint(abs), before, "failed split changed the tree");
                }
            }
        }
        Op::Action { pick } => {
            let acts = current_actions(abs);
            let a = acts[pick % acts.len()];
            // Give it a distinctive value first.
            let v = rng.uniform(-10.0, 10.0) as f32;
            abs.set_q(a, v);
            let refinable = abs.is_refinable_action(a);
            let before = fingerprint(abs);
            match abs.bisect_action(a) {
                Ok(ch) => {
                    assert!(refinable);
                    assert!(ch.iter().all(|c| abs.q(c) == v));
                    assert!(!abs.is_action(a));
                    assert_eq!(abs.num_actions(), before.4 + ch.len as usize - 1);
                }
                Err(e) => {
                    if refinable {
                        assert!(matches!(e, RefineError::Full(_)), "{e:?}");
                    } else {
                        assert_eq!(e, RefineError::NotRefinable);
                    }
                    assert_eq!(fingerprint(abs), before);
                }
            }
        }
        Op::Classifier {
            pick,
            classes,
            seed,
        } => split_checked(abs, *pick, *classes, |abs, leaf, b| {
            abs.split_state_classifier(leaf, &classifier(b, *classes, *seed))
        }),
        Op::Rff {
            pick,
            classes,
            seed,
        } => split_checked(abs, *pick, *classes, |abs, leaf, b| {
            abs.split_state_rff(leaf, &rff_classifier(b, *classes, *seed))
        }),
    }
}

/// A classifier split of the `pick`-th leaf by `split`: `classes` children, or a full arena and
/// nothing changed.
fn split_checked(
    abs: &mut Abstraction<'_, f32>,
    pick: usize,
    classes: u8,
    split: impl FnOnce(&mut Abstraction<'_, f32>, NodeId, &StateBox) -> Result<Children, RefineError>,
) {
    let leaves: Vec<NodeId> = abs.leaves().collect();
    let leaf = leaves[pick % leaves.len()];
    let b = abs.state_box(leaf).unwrap();
    let before = fingerprint(abs);
    match split(abs, leaf, &b) {
        Ok(ch) => assert_eq!(ch.len, u16::from(classes)),
        Err(e) => {
            assert!(matches!(e, RefineError::Full(_)), "{e:?}");
            assert_eq!(fingerprint(abs), before);
        }
    }
}

/// Probe values of one interval of a box: lower bound, split value, one step below it, and the
/// upper bound (or one step below it when open); every integer for an integer variable.
fn probes_f32(lo: f32, hi: f32, closed: bool, split: Option<f32>, integer: bool) -> Vec<f32> {
    let mut v = vec![lo];
    if let Some(m) = split {
        v.push(m);
        v.push(m.next_down());
    }
    v.push(if closed { hi } else { hi.next_down() });
    v.push(lo + (hi - lo) * 0.37);
    if integer {
        let mut i = lo.ceil();
        while i <= hi && v.len() < 64 {
            v.push(i);
            i += 1.0;
        }
    }
    v.retain(|&x| x >= lo && (x < hi || (closed && x <= hi)));
    v
}

fn is_int(k: VarKind) -> bool {
    !matches!(k, VarKind::Continuous)
}

fn check_state_partition(abs: &Abstraction<'_, f32>, classifier_free: bool, rng: &mut Pcg32) {
    let tree = abs.tree();
    let leaves: Vec<NodeId> = abs.leaves().collect();
    assert_eq!(leaves.len(), abs.num_states());
    let boxes: Vec<StateBox> = leaves.iter().map(|&l| abs.state_box(l).unwrap()).collect();
    let mut points: Vec<Vec<f32>> = Vec::new();

    // Children partition their parent, checked on boundary probes.
    for (i, node) in tree.nodes().iter().enumerate() {
        let id = NodeId(i as u16);
        let pb = abs.state_box(id).unwrap();
        let Some(ch) = tree.children(id) else {
            continue;
        };
        let cboxes: Vec<StateBox> = ch.iter().map(|c| abs.state_box(c).unwrap()).collect();
        match node {
            Node::Classifier { .. } | Node::Rff { .. } => {
                assert!(
                    cboxes.iter().all(|b| *b == pb),
                    "classifier children share the box"
                );
            }
            Node::Axis {
                n_vars, vars, mids, ..
            } => {
                for k in 0..usize::from(*n_vars) {
                    let v = usize::from(vars[k]);
                    // Integer splits leave at least one integer on each side.
                    if is_int(pb.kinds[v]) {
                        assert_eq!(mids[k], mids[k].floor());
                    }
                    for x in probes_f32(
                        pb.lo[v],
                        pb.hi[v],
                        pb.closed & (1 << v) != 0,
                        Some(mids[k]),
                        is_int(pb.kinds[v]),
                    ) {
                        let mut p: Vec<f32> = pb.lo[..N_VARS].to_vec();
                        p[v] = x;
                        assert!(pb.contains(&p));
                        let n = cboxes.iter().filter(|b| b.contains(&p)).count();
                        assert_eq!(n, 1, "{p:?} in {n} children of {id:?}");
                        points.push(p);
                    }
                }
            }
            _ => unreachable!(),
        }
    }
    // Every leaf: its integer variables hold at least one integer.
    for b in &boxes {
        for v in 0..N_VARS {
            if is_int(b.kinds[v]) {
                let first = b.lo[v].ceil();
                let ok = first < b.hi[v] || (b.closed & (1 << v) != 0 && first <= b.hi[v]);
                assert!(ok, "empty integer box {b:?}");
            }
        }
        points.push(b.lo[..N_VARS].to_vec());
    }
    // The global upper corner and random points, some with exact integers.
    let root = tree.root_box();
    points.push(root.hi[..N_VARS].to_vec());
    for _ in 0..200 {
        let p: Vec<f32> = (0..N_VARS)
            .map(|v| {
                let x = rng.uniform(f64::from(root.lo[v]), f64::from(root.hi[v])) as f32;
                if is_int(root.kinds[v]) && rng.bernoulli(0.5) {
                    x.round()
                } else {
                    x
                }
            })
            .collect();
        points.push(p);
    }
    for p in &points {
        let leaf = abs.state_of(p);
        assert!(abs.is_state(leaf));
        let b = abs.state_box(leaf).unwrap();
        assert!(
            b.contains(p),
            "{p:?} not in the box of its leaf {leaf:?}: {b:?}"
        );
        if classifier_free {
            let holders: Vec<NodeId> = leaves
                .iter()
                .zip(&boxes)
                .filter(|(_, b)| b.contains(p))
                .map(|(l, _)| *l)
                .collect();
            assert_eq!(holders, vec![leaf], "{p:?} held by {holders:?}");
        }
    }
    // Outside the space: clamped.
    for _ in 0..50 {
        let p: Vec<f32> = (0..N_VARS)
            .map(|_| rng.uniform(-20.0, 20.0) as f32)
            .collect();
        let c: Vec<f32> = (0..N_VARS)
            .map(|v| p[v].clamp(root.lo[v], root.hi[v]))
            .collect();
        assert_eq!(abs.state_of(&p), abs.state_of(&c));
    }
    let nan = vec![f32::NAN; N_VARS];
    assert_eq!(abs.state_of(&nan), abs.state_of(&root.lo[..N_VARS]));
}

fn probes_f64(b: &ParamBox, j: usize, split: Option<f64>) -> Vec<f64> {
    let lo = f64::from(b.lo[j]);
    let hi = f64::from(b.hi[j]);
    let mut v = vec![lo, lo + (hi - lo) * 0.61];
    if let Some(m) = split {
        v.push(m);
        v.push(m.next_down());
    }
    v.push(if b.closed[j] { hi } else { hi.next_down() });
    if let Some((first, last)) = b.integers(j) {
        v.extend((first..=last).map(|i| i as f64));
    }
    v.retain(|&x| x >= lo && (x < hi || (b.closed[j] && x <= hi)));
    v
}

fn check_action_partition(abs: &Abstraction<'_, f32>, rng: &mut Pcg32) {
    let apts = abs.apts();
    let mut total = 0;
    for leaf in abs.leaves() {
        let acts: Vec<ActionId> = abs.actions(leaf).collect();
        total += acts.len();
        for &a in &acts {
            assert!(abs.is_action(a));
            assert_eq!(abs.state_of_action(a), Some(leaf));
        }
        for label in 0..4u8 {
            let mine: Vec<ActionId> = abs.actions_of_label(leaf, label).collect();
            assert!(!mine.is_empty());
            let boxes: Vec<ParamBox> = mine.iter().map(|&a| abs.action_box(a).unwrap()).collect();
            let np = usize::from(boxes[0].n);
            // Integer boxes hold ≥ 1 integer, and the integers of a pure-integer label are
            // split without loss or overlap.
            if label == 3 {
                let count: i64 = boxes
                    .iter()
                    .map(|b| {
                        let (f, l) = b.integers(0).unwrap();
                        assert!(l >= f, "{b:?}");
                        l - f + 1
                    })
                    .sum();
                assert_eq!(count, 7);
            }
            if np == 0 {
                assert_eq!(mine.len(), 1);
                continue;
            }
            // Probe the boundaries of every internal APT node of this (leaf, label).
            let mut pts: Vec<[f64; 2]> = Vec::new();
            for (i, n) in apts.nodes().iter().enumerate() {
                if n.owner() != leaf || n.label() != label {
                    continue;
                }
                let pb = apts.param_box(ActionId(i as u32)).unwrap();
                let Some(ch) = n.children() else { continue };
                let last = apts.param_box(ActionId(ch.first.0 + ch.len - 1)).unwrap();
                let cb: Vec<ParamBox> = ch.iter().map(|c| apts.param_box(c).unwrap()).collect();
                for j in 0..np {
                    let split = (last.lo[j] != pb.lo[j]).then(|| f64::from(last.lo[j]));
                    for x in probes_f64(&pb, j, split) {
                        let mut p = [f64::from(pb.lo[0]), f64::from(pb.lo[1])];
                        p[j] = x;
                        assert!(pb.contains(&p));
                        assert_eq!(
                            cb.iter().filter(|b| b.contains(&p)).count(),
                            1,
                            "{p:?} {pb:?}"
                        );
                        pts.push(p);
                    }
                }
            }
            let spec = abs
                .action_box(abs.actions_of_label(leaf, label).next().unwrap())
                .unwrap();
            let _ = spec;
            for _ in 0..30 {
                let mut p = [0.0f64; 2];
                for (j, pj) in p.iter_mut().enumerate().take(np) {
                    let b = &boxes[rng.below(boxes.len() as u32) as usize];
                    *pj = rng.uniform(f64::from(b.lo[j]), f64::from(b.hi[j]));
                    if matches!(b.kinds[j], ParamKind::Integer) {
                        *pj = pj.floor();
                    }
                }
                pts.push(p);
            }
            for p in &pts {
                let a = abs.action_of(leaf, &Action { label, params: *p }).unwrap();
                let holders: Vec<ActionId> = mine
                    .iter()
                    .zip(&boxes)
                    .filter(|(_, b)| b.contains(p))
                    .map(|(a, _)| *a)
                    .collect();
                assert_eq!(holders, vec![a], "{p:?} label {label}");
                // Draws from the box stay in it and map back to it.
                let mut r = rng.clone();
                for mode in [
                    pearl_core::apt::Sampling::Uniform,
                    pearl_core::apt::Sampling::Midpoint,
                ] {
                    let x = abs.sample(a, mode, &mut r).unwrap();
                    assert_eq!(x.label, label);
                    assert!(abs.action_box(a).unwrap().contains(&x.params));
                    assert_eq!(abs.action_of(leaf, &x), Some(a));
                }
            }
            // Outside the bounds: clamped.
            let far = Action {
                label,
                params: [1e9, 1e9],
            };
            let top = abs.action_of(leaf, &far).unwrap();
            assert!(abs.action_box(top).unwrap().closed[..np].iter().all(|&c| c));
        }
    }
    assert_eq!(total, abs.num_actions());
}

fn run(ops: &[Op], nodes: usize, apt: usize, classifiers: bool, seed: u64) {
    let s = state_space();
    let a = action_space();
    let mut bufs = Bufs::new(nodes, if classifiers { 8 } else { 0 }, apt);
    let mut abs = Abstraction::new(&s, &a, bufs.storage()).unwrap();
    let mut rng = Pcg32::new(seed, 1);
    for op in ops {
        apply(&mut abs, op, &mut rng);
    }
    let classifier_free = abs
        .tree()
        .nodes()
        .iter()
        .all(|n| !matches!(n, Node::Classifier { .. } | Node::Rff { .. }));
    check_state_partition(&abs, classifier_free, &mut rng);
    check_action_partition(&abs, &mut rng);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Roomy arenas: uniform state and action refinements only.
    #[test]
    fn uniform_refinements_partition(ops in prop::collection::vec(op(false), 0..24), seed in any::<u64>()) {
        run(&ops, 4096, 1 << 16, false, seed);
    }

    /// Classifier splits mixed in: every state still reaches exactly one leaf containing it.
    #[test]
    fn mixed_refinements_partition(ops in prop::collection::vec(op(true), 0..20), seed in any::<u64>()) {
        run(&ops, 4096, 1 << 16, true, seed);
    }

    /// Tiny arenas: refinements run into full arenas; refused ones change nothing.
    #[test]
    fn full_arenas_change_nothing(
        ops in prop::collection::vec(op(true), 0..24),
        nodes in 1usize..40,
        apt in 4usize..120,
        seed in any::<u64>(),
    ) {
        run(&ops, nodes, apt, true, seed);
    }
}

/// The initial abstractions of the paper's domains have the documented sizes.
#[test]
fn initial_split_sizes() {
    // Soccer-like: 9 continuous variables in one round → 512 states.
    let vars: Vec<Var> = (0..9).map(|_| Var::continuous(0.0, 1.0)).collect();
    let s = StateSpace::new(&vars).unwrap();
    let a = ActionSpace::new(&[
        ActionSpec::new(&[Param::real(0.0, 1.0), Param::real(-1.0, 1.0)]).unwrap(),
        ActionSpec::new(&[Param::real(-1.0, 1.0)]).unwrap(),
    ])
    .unwrap();
    let mut bufs = Bufs::new(1024, 0, 52 * 1024);
    let mut abs = Abstraction::new(&s, &a, bufs.storage()).unwrap();
    let all: Vec<usize> = (0..9).collect();
    abs.initial_split(&[&all], 3).unwrap();
    assert_eq!(abs.num_states(), 512);
    assert_eq!(abs.num_actions(), 512 * (64 + 8));
    // APT nodes: the root's 2 roots, their copies in the 16 + 256 internal and 512 final
    // states, and per final state 84 + 14 nodes from the three action bisections.
    assert_eq!(abs.apts().len(), 2 + 16 * 2 + 256 * 2 + 512 * 2 + 512 * 98);
    assert_eq!(abs.tree().len(), 1 + 16 + 256 + 512);
    // A point in every 1/2-cell reaches a leaf whose box is that cell.
    let p = [0.75f32, 0.25, 0.5, 0.0, 1.0, 0.49, 0.51, 0.5, 0.4999];
    let b = abs.state_box(abs.state_of(&p)).unwrap();
    for (v, &x) in p.iter().enumerate() {
        let upper = x >= 0.5;
        assert_eq!(b.lo[v], if upper { 0.5 } else { 0.0 });
        assert_eq!(b.hi[v], if upper { 1.0 } else { 0.5 });
    }
    // Transport-like: two integer cities into 4 each, plus 2 real positions.
    let s = StateSpace::new(&[
        Var::continuous(0.0, 1.0),
        Var::continuous(0.0, 1.0),
        Var::integer(0.0, 3.0),
        Var::integer(0.0, 3.0),
    ])
    .unwrap();
    let mut bufs = Bufs::new(1024, 0, 4096);
    let mut abs = Abstraction::new(&s, &a, bufs.storage()).unwrap();
    abs.initial_split(&[&[0, 1, 2, 3], &[2, 3]], 0).unwrap();
    assert_eq!(abs.num_states(), 4 * 16);
    for leaf in abs.leaves().collect::<Vec<_>>() {
        let b = abs.state_box(leaf).unwrap();
        for v in [2, 3] {
            assert!(!abs.is_refinable_var(leaf, v));
            assert_eq!(
                b.hi[v] - b.lo[v],
                if b.closed & (1 << v) != 0 { 0.0 } else { 1.0 }
            );
        }
    }
}
