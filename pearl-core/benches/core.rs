//! Benchmarks of the per-step hot paths: leaf lookup (SPA-CAT walk), greedy action choice, and
//! one TD(λ) step with 10 traced pairs. Run with `cargo bench -p pearl-core --bench core`.
//!
//! Targets (task brief): lookup < 100 ns, TD(λ) update < 200 ns, on a tree of ~1 000 leaves.
use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use pearl_core::abstraction::{Abstraction, Storage};
use pearl_core::apt::{ActionId, AptNode};
use pearl_core::math::{Fix, Value};
use pearl_core::rng::Pcg32;
use pearl_core::space::{ActionSpace, ActionSpec, Param, StateSpace, Var};
use pearl_core::svm::LinearClassifier;
use pearl_core::td::{TraceEntry, Traces};
use pearl_core::tree::{Node, NodeId};

const VARS: usize = 6;

fn spaces() -> (StateSpace, ActionSpace) {
    let mut vars: Vec<Var> = (0..VARS - 2).map(|_| Var::continuous(-1.0, 1.0)).collect();
    vars.push(Var::integer(0.0, 15.0));
    vars.push(Var::flag());
    (
        StateSpace::new(&vars).unwrap(),
        ActionSpace::new(&[
            ActionSpec::new(&[Param::real(0.0, 1.0), Param::real(-1.0, 1.0)]).unwrap(),
            ActionSpec::new(&[Param::real(-1.0, 1.0)]).unwrap(),
            ActionSpec::new(&[]).unwrap(),
        ])
        .unwrap(),
    )
}

struct Bufs {
    nodes: Vec<Node>,
    clfs: Vec<LinearClassifier>,
    apt: Vec<AptNode>,
    q: Vec<f32>,
}

/// An abstraction of ~1 000 leaves grown by random 1- and 2-variable bisections of random
/// leaves (an unbalanced tree, like a learned one), with 2 action bisections per state.
fn build(bufs: &mut Bufs) -> Abstraction<'_, f32> {
    let (s, a) = spaces();
    let storage = Storage {
        nodes: &mut bufs.nodes,
        classifiers: &mut bufs.clfs,
        actions: &mut bufs.apt,
        q: &mut bufs.q,
        rff: &mut [],
    };
    let mut abs = Abstraction::new(&s, &a, storage).unwrap();
    abs.initial_split(&[], 2).unwrap();
    let mut rng = Pcg32::new(7, 7);
    while abs.num_states() < 1000 {
        let leaves: Vec<NodeId> = abs.leaves().collect();
        let leaf = leaves[rng.below(leaves.len() as u32) as usize];
        let v0 = rng.below(VARS as u32) as usize;
        let v1 = rng.below(VARS as u32) as usize;
        let vars: Vec<usize> = if v0 == v1 || rng.bernoulli(0.5) {
            vec![v0]
        } else {
            vec![v0, v1]
        };
        if vars.iter().all(|&v| abs.is_refinable_var(leaf, v)) {
            abs.bisect_state(leaf, &vars).unwrap();
        }
    }
    for (i, q) in abs.q_values_mut().iter_mut().enumerate() {
        *q = (i % 17) as f32 * 0.1;
    }
    abs
}

fn states(n: usize) -> Vec<[f32; VARS]> {
    let mut rng = Pcg32::new(1, 2);
    (0..n)
        .map(|_| {
            let mut s = [0.0f32; VARS];
            for v in s.iter_mut().take(VARS - 2) {
                *v = rng.uniform(-1.0, 1.0) as f32;
            }
            s[VARS - 2] = rng.below(16) as f32;
            s[VARS - 1] = rng.below(2) as f32;
            s
        })
        .collect()
}

fn bench_lookup(c: &mut Criterion) {
    let mut bufs = Bufs {
        nodes: vec![Node::EMPTY; 4096],
        clfs: vec![],
        apt: vec![AptNode::EMPTY; 1 << 17],
        q: vec![0.0; 1 << 17],
    };
    let abs = build(&mut bufs);
    let depth: usize = abs
        .leaves()
        .map(|l| abs.tree().depth(l).unwrap())
        .max()
        .unwrap();
    println!(
        "tree: {} leaves, {} nodes, max depth {depth}, {} abstract actions",
        abs.num_states(),
        abs.tree().len(),
        abs.num_actions()
    );
    let pts = states(1024);
    let mut i = 0usize;
    c.bench_function("lookup_1000_leaves", |b| {
        b.iter(|| {
            i = (i + 1) & 1023;
            black_box(abs.state_of(black_box(&pts[i])))
        })
    });
    let leaves: Vec<NodeId> = abs.leaves().collect();
    let mut rng = Pcg32::new(3, 3);
    let mut k = 0usize;
    c.bench_function("greedy_over_21_actions", |b| {
        b.iter(|| {
            k = (k + 1) % leaves.len();
            black_box(abs.greedy(black_box(leaves[k]), &mut rng))
        })
    });
}

fn bench_td<V: Value>(c: &mut Criterion, name: &str) {
    let mut q = vec![V::ZERO; 1 << 16];
    let mut tbuf = vec![TraceEntry::<V>::EMPTY; 16];
    let mut traces = Traces::new(&mut tbuf, V::ZERO).unwrap();
    // 10 traced pairs spread over the table; γλ = 0.999 keeps all 10 alive.
    let ids: Vec<ActionId> = (0..10u32).map(|i| ActionId(i * 4099 + 17)).collect();
    for &a in &ids {
        traces.visit(a);
    }
    let (delta, alpha, gl) = (V::from_f32(0.01), V::from_f32(0.05), V::from_f32(0.999));
    let mut k = 0usize;
    c.bench_function(name, |b| {
        b.iter(|| {
            k = (k + 1) % ids.len();
            traces.step(black_box(&mut q), ids[k], black_box(delta), alpha, gl);
        })
    });
    assert_eq!(traces.len(), 10);
}

fn bench_td_both(c: &mut Criterion) {
    bench_td::<f32>(c, "td_step_10_traces_f32");
    bench_td::<Fix>(c, "td_step_10_traces_fix");
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .sample_size(30)
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench_lookup, bench_td_both
}
criterion_main!(benches);
