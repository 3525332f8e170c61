//! TD(λ) (docs/algorithm.md §2) on a 5-state deterministic chain, through the real abstraction.
//!
//! States 0..=4 (one integer variable, refined into 5 singleton leaves), one action without
//! parameters that moves right; leaving state 4 pays 1 and ends the episode. Every episode
//! starts in state 0. With α, γ, λ and Q = 0 initially:
//!
//! - after episode 1, only the last step has δ ≠ 0 (δ = 1) and the traces are (γλ)^(4−i), so
//!   Q(i) = α·(γλ)^(4−i) exactly (closed form; λ = 0 leaves only Q(4) = α);
//! - with λ = 0, episode 2 gives Q(4) = α + α(1 − α), Q(3) = α·γ·α (by hand);
//! - the fixed point is Q(i) = γ^(4−i), reached geometrically;
//! - every episode agrees with a dense f64 TD(λ) implementation (full trace vector, no
//!   threshold, no capacity limit).
//!
//! `f32` runs must match the f64 reference within 1e-5. `Fix` (Q16.16) runs must match `f32`
//! within [`fix_tolerance`]`(α) = 2·N·2^-16/α`, derived (not fitted): `fixed` rounds every
//! product toward −∞, so an update α·δ·e is lost whenever 0 < α·δ < 2^-16, i.e. a value can stall
//! up to 2^-16/α below where `f32` would take it; along the chain each state bootstraps from the
//! next, so the stalls of the N states add up (γ < 1), and the second rounding of (α·δ)·e at most
//! doubles it. (A first flat bound of 5e-4 was wrong: α = 0.1, λ = 0.9 measured 7.9e-4, inside the
//! derived 1.5e-3.) The test prints the largest differences seen.
//!
//! Practical consequence: with α = 0.05 (Office, Transport, Soccer), Fix ignores TD errors
//! below 2^-16/0.05 ≈ 3e-4.

use pearl_core::abstraction::{Abstraction, Storage};
use pearl_core::apt::{ActionId, AptNode};
use pearl_core::math::{Fix, Value};
use pearl_core::rng::Pcg32;
use pearl_core::space::{ActionSpace, ActionSpec, StateSpace, Var};
use pearl_core::svm::LinearClassifier;
use pearl_core::td::{F32_THRESHOLD, TraceEntry, Traces, td_error};
use pearl_core::tree::{Node, NodeId};

const N: usize = 5;

/// Runs `episodes` episodes of TD(λ) through `Abstraction` + `Traces` (with `traces_cap` slots
/// and drop threshold 1e-4 for `f32`, 0 for `Fix`); returns Q per state after each episode.
fn run<V: Value>(
    alpha: f32,
    gamma: f32,
    lambda: f32,
    episodes: usize,
    traces_cap: usize,
) -> Vec<[f64; N]> {
    let mut nodes = vec![Node::EMPTY; 16];
    let mut apt = vec![AptNode::EMPTY; 16];
    let mut q = vec![V::ZERO; 16];
    let mut clfs: [LinearClassifier; 0] = [];
    let s = StateSpace::new(&[Var::integer(0.0, 4.0)]).unwrap();
    let a = ActionSpace::new(&[ActionSpec::new(&[]).unwrap()]).unwrap();
    let storage = Storage {
        nodes: &mut nodes,
        classifiers: &mut clfs,
        actions: &mut apt,
        q: &mut q,
        rff: &mut [],
    };
    let mut abs = Abstraction::new(&s, &a, storage).unwrap();
    // {0..4} → {0,1,2} {3,4} → singletons.
    loop {
        let next = abs.leaves().find(|&l| abs.is_refinable_var(l, 0));
        let Some(l) = next else { break };
        abs.bisect_state(l, &[0]).unwrap();
    }
    assert_eq!(abs.num_states(), N);
    let states: Vec<NodeId> = (0..N).map(|i| abs.state_of(&[i as f32])).collect();
    let actions: Vec<ActionId> = states
        .iter()
        .map(|&s| {
            let v: Vec<ActionId> = abs.actions(s).collect();
            assert_eq!(v.len(), 1);
            v[0]
        })
        .collect();
    let threshold = if V::from_f32(F32_THRESHOLD).to_f32() == F32_THRESHOLD {
        V::from_f32(F32_THRESHOLD)
    } else {
        V::ZERO // Fix: traces decay to exactly 0
    };
    let mut tbuf = vec![TraceEntry::<V>::EMPTY; traces_cap];
    let mut traces = Traces::new(&mut tbuf, threshold).unwrap();
    let (al, ga, gl) = (
        V::from_f32(alpha),
        V::from_f32(gamma),
        V::from_f32(gamma * lambda),
    );
    let mut rng = Pcg32::new(0, 0);
    let mut out = Vec::new();
    for _ in 0..episodes {
        traces.clear();
        for x in 0..N {
            let s = abs.state_of(&[x as f32]);
            assert_eq!(s, states[x]);
            let act = abs.greedy(s, &mut rng).unwrap();
            assert_eq!(act, actions[x]);
            let terminal = x == N - 1;
            let r = if terminal { V::ONE } else { V::ZERO };
            let next = abs.state_of(&[(x + 1) as f32]);
            let delta = td_error(r, ga, abs.max_q(next), abs.q(act), terminal);
            traces.step(abs.q_values_mut(), act, delta, al, gl);
        }
        out.push(core::array::from_fn(|i| {
            f64::from(abs.q(actions[i]).to_f32())
        }));
    }
    out
}

/// Dense f64 TD(λ) on the chain.
fn reference(alpha: f64, gamma: f64, lambda: f64, episodes: usize) -> Vec<[f64; N]> {
    let mut q = [0.0f64; N];
    let mut out = Vec::new();
    for _ in 0..episodes {
        let mut e = [0.0f64; N];
        for x in 0..N {
            let terminal = x == N - 1;
            let r = if terminal { 1.0 } else { 0.0 };
            let target = if terminal { r } else { r + gamma * q[x + 1] };
            let delta = target - q[x];
            e[x] += 1.0;
            for i in 0..N {
                q[i] += alpha * delta * e[i];
                e[i] *= gamma * lambda;
            }
        }
        out.push(q);
    }
    out
}

/// The Fix-vs-f32 tolerance for step size α (see the module docs).
fn fix_tolerance(alpha: f32) -> f64 {
    2.0 * N as f64 * (1.0 / 65536.0) / f64::from(alpha)
}

fn max_err(a: &[[f64; N]], b: &[[f64; N]]) -> f64 {
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| x.iter().zip(y).map(|(p, q)| (p - q).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn lambda_zero_by_hand() {
    let (a, g) = (0.5f32, 0.9f32);
    let q = run::<f32>(a, g, 0.0, 2, 1);
    assert_eq!(q[0], [0.0, 0.0, 0.0, 0.0, 0.5]);
    let (a, g) = (f64::from(a), f64::from(g));
    let want = [0.0, 0.0, 0.0, a * g * a, a + a * (1.0 - a)];
    for i in 0..N {
        assert!((q[1][i] - want[i]).abs() < 1e-7, "{:?} vs {want:?}", q[1]);
    }
    let fq = run::<Fix>(0.5, 0.9, 0.0, 2, 1);
    assert_eq!(fq[0], [0.0, 0.0, 0.0, 0.0, 0.5]);
    assert!(max_err(&fq, &q) < fix_tolerance(0.5));
}

#[test]
fn first_episode_closed_form() {
    for lambda in [0.0f32, 0.5, 0.8, 1.0] {
        let (a, g) = (0.25f32, 0.9f32);
        let q = run::<f32>(a, g, lambda, 1, N);
        let gl = f64::from(g * lambda);
        for i in 0..N {
            let want = f64::from(a) * gl.powi((N - 1 - i) as i32);
            assert!((q[0][i] - want).abs() < 1e-6, "λ={lambda}: {:?}", q[0]);
        }
        let fq = run::<Fix>(a, g, lambda, 1, N);
        let e = max_err(&fq, &q);
        assert!(e < fix_tolerance(a), "λ={lambda}: Fix off by {e}");
    }
}

#[test]
fn matches_dense_reference_and_converges() {
    for (alpha, lambda) in [(0.5f32, 0.0f32), (0.3, 0.5), (0.1, 0.9)] {
        let gamma = 0.9f32;
        let episodes = 300;
        let ours = run::<f32>(alpha, gamma, lambda, episodes, N);
        let refq = reference(
            f64::from(alpha),
            f64::from(gamma),
            f64::from(lambda),
            episodes,
        );
        let e32 = max_err(&ours, &refq);
        assert!(
            e32 < 1e-5,
            "α={alpha} λ={lambda}: f32 off the f64 reference by {e32}"
        );
        let fix = run::<Fix>(alpha, gamma, lambda, episodes, N);
        let efix = max_err(&fix, &ours);
        println!(
            "α={alpha} λ={lambda}: |f32 − f64| ≤ {e32:.2e}, |Fix − f32| ≤ {efix:.2e} (bound {:.2e})",
            fix_tolerance(alpha)
        );
        assert!(
            efix < fix_tolerance(alpha),
            "α={alpha} λ={lambda}: Fix off f32 by {efix}"
        );
        // Fixed point Q(i) = γ^(4−i).
        let last = ours[episodes - 1];
        for i in 0..N {
            let want = f64::from(gamma).powi((N - 1 - i) as i32);
            assert!(
                (last[i] - want).abs() < 1e-4,
                "α={alpha} λ={lambda}: {last:?}"
            );
        }
    }
}

#[test]
fn small_trace_set_evicts_and_differs() {
    // With room for 2 traces, the credit of early states is evicted: Q(0) stays 0 after the
    // first episode instead of α(γλ)^4.
    let q = run::<f32>(0.5, 0.9, 1.0, 1, 2);
    assert_eq!(q[0][0], 0.0);
    assert_eq!(q[0][1], 0.0);
    assert_eq!(q[0][2], 0.0);
    assert!((q[0][3] - 0.5 * 0.9).abs() < 1e-6);
    assert_eq!(q[0][4], 0.5);
}
