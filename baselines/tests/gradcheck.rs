//! Gradient checks against central finite differences, on tiny networks, for every loss:
//! a generic MLP (ReLU and tanh, input gradient included), MP-DQN's and P-DQN's Q loss, and
//! the parameter network's loss through Q with inverted gradients.
//!
//! Tolerance. Everything is `f32` (as the crate computes). A central difference with step `h`
//! has truncation error `O(h²·f‴)` and rounding error about `ε·|f|/h` (`ε ≈ 6e−8`). The losses
//! here are below 2 (the MP-DQN ones about 0.2–0.5), so with `h = 1e−3` the rounding is about
//! `1e−4` at most and the truncation negligible. The networks are ReLU networks: a kink within
//! `±h` of a pre-activation gives an `O(h)` error on the entries it touches. With `h = 1e−2`
//! and `3e−3` such kinks are hit (the P-DQN parameter check, whose inner difference on `x`
//! moves every hidden unit, is off by up to 3%); with `h = 1e−3` none is for these seeds.
//! Entries must agree within `2e−3·max(|a|, |n|) + 2e−4` (relative and absolute), and each
//! check asserts that some gradient exceeds `1e−2`, so that it cannot pass vacuously.

// Index loops mirror the matrix formulas they check.
#![allow(clippy::needless_range_loop)]
use baselines::config::{InitMode, MpdqnConfig};
use baselines::mpdqn::Mpdqn;
use baselines::nn::{Activation, Mlp};
use baselines::replay::Batch;
use pearl_core::rng::Pcg32;

const H: f32 = 1e-3;

fn close(analytic: &[f32], numeric: &[f32], what: &str) {
    assert_eq!(analytic.len(), numeric.len());
    let mut big = 0.0f32;
    for (i, (&a, &n)) in analytic.iter().zip(numeric).enumerate() {
        let tol = 2e-3 * a.abs().max(n.abs()) + 2e-4;
        assert!(
            (a - n).abs() <= tol,
            "{what}[{i}]: analytic {a} vs numeric {n}"
        );
        big = big.max(a.abs());
    }
    assert!(
        big > 1e-2,
        "{what}: gradients all below 1e-2, the check says nothing"
    );
}

fn central(f: &mut dyn FnMut(&mut [f32]) -> f32, x: &mut [f32]) -> Vec<f32> {
    (0..x.len())
        .map(|i| {
            let v = x[i];
            x[i] = v + H;
            let up = f(x);
            x[i] = v - H;
            let down = f(x);
            x[i] = v;
            (up - down) / (2.0 * H)
        })
        .collect()
}

fn rand_vec(rng: &mut Pcg32, n: usize, lo: f64, hi: f64) -> Vec<f32> {
    (0..n).map(|_| rng.uniform(lo, hi) as f32).collect()
}

#[test]
fn mlp_backward_matches_finite_differences() {
    for (hidden, output) in [
        (Activation::Relu, Activation::Identity),
        (Activation::Relu, Activation::Tanh),
        (Activation::Tanh, Activation::Tanh),
    ] {
        let mut rng = Pcg32::new(21, 1);
        let mut net = Mlp::new(&[3, 6, 5, 2], hidden, output);
        net.init(Some(0.7), &mut rng);
        let batch = 4;
        let x = rand_vec(&mut rng, batch * 3, -1.0, 1.0);
        let c = rand_vec(&mut rng, batch * 2, -1.0, 1.0);
        let mut tape = net.tape(batch);
        let loss = |net: &Mlp, x: &[f32], tape: &mut baselines::nn::Tape| -> f32 {
            net.forward(x, batch, tape)
                .iter()
                .zip(&c)
                .map(|(y, c)| y * c)
                .sum()
        };
        loss(&net, &x, &mut tape);
        let mut grads = vec![0.0; net.len()];
        let mut dx = vec![0.0; x.len()];
        net.backward(&mut tape, &c, Some(&mut grads), Some(&mut dx));
        let mut params = net.params.clone();
        let num = central(
            &mut |p| {
                let mut n2 = net.clone();
                n2.params.copy_from_slice(p);
                loss(&n2, &x, &mut tape)
            },
            &mut params,
        );
        close(&grads, &num, "mlp weights");
        let mut xi = x.clone();
        let numx = central(&mut |x| loss(&net, x, &mut tape), &mut xi);
        close(&dx, &numx, "mlp input");
    }
}

fn tiny_agent(multipass: bool, hidden: &[usize]) -> (Mpdqn, Batch) {
    let mut cfg = MpdqnConfig::goal();
    cfg.multipass = multipass;
    cfg.hidden = hidden.to_vec();
    cfg.batch_size = 4;
    cfg.replay_size = 16;
    cfg.q_output_std = 0.5;
    cfg.param_output_std = 0.5;
    cfg.init = InitMode::Random;
    // Observations of 3, actions with 2, 0 and 1 parameters.
    let sizes = [2, 0, 1];
    let mut agent = Mpdqn::new(&cfg, 3, &sizes, false, 5).unwrap();
    let mut rng = Pcg32::new(9, 9);
    // Make the target networks differ from the online ones.
    for p in agent.q.params.iter_mut() {
        *p += 0.05 * rng.uniform(-1.0, 1.0) as f32;
    }
    let mut b = Batch::new(4, 3, 3);
    b.states = rand_vec(&mut rng, 12, -1.0, 1.0);
    b.next_states = rand_vec(&mut rng, 12, -1.0, 1.0);
    b.params = rand_vec(&mut rng, 12, -1.0, 1.0);
    b.rewards = rand_vec(&mut rng, 4, -1.0, 1.0);
    b.actions = vec![0, 1, 2, 0];
    b.terminals = vec![0.0, 1.0, 0.0, 0.0];
    (agent, b)
}

#[test]
fn q_loss_gradient_matches_finite_differences() {
    for (multipass, hidden) in [
        (true, &[7, 5][..]),
        (false, &[7, 5]),
        (true, &[6]),
        (false, &[6]),
    ] {
        let (mut agent, batch) = tiny_agent(multipass, hidden);
        agent.losses(&batch);
        let analytic = agent.q_grad().to_vec();
        let mut params = agent.q.params.clone();
        let num = central(
            &mut |p| {
                agent.q.params.copy_from_slice(p);
                agent.losses(&batch).q
            },
            &mut params,
        );
        close(
            &analytic,
            &num,
            if multipass {
                "MP-DQN Q loss"
            } else {
                "P-DQN Q loss"
            },
        );
    }
}

#[test]
fn parameter_loss_gradient_with_inverted_gradients_matches_finite_differences() {
    for (multipass, hidden) in [
        (true, &[7, 5][..]),
        (false, &[7, 5]),
        (true, &[6]),
        (false, &[6]),
    ] {
        let (mut agent, batch) = tiny_agent(multipass, hidden);
        let n = batch.len();
        let p = agent.param_dim();
        agent.losses(&batch);
        let analytic = agent.param_grad().to_vec();
        // x(s) for the batch.
        let mut xs = vec![0.0; n * p];
        agent.params_for(&batch.states, n, &mut xs);
        // δ = ∂/∂x mean_b Σ_a Q(s_b, x_b), by finite differences on the inputs.
        let k = agent.num_actions();
        let states = batch.states.clone();
        let mut xin = xs.clone();
        let delta = central(
            &mut |x| {
                let mut total = 0.0;
                let mut q = vec![0.0; k];
                for b in 0..n {
                    agent.q_values(&states[b * 3..b * 3 + 3], &x[b * p..(b + 1) * p], &mut q);
                    total += q.iter().sum::<f32>();
                }
                total / n as f32
            },
            &mut xin,
        );
        // Inverting gradients over [-1, 1], and the sign of descent: c = −inv(δ).
        let c: Vec<f32> = delta
            .iter()
            .zip(&xs)
            .map(|(&g, &v)| {
                -(if g > 0.0 {
                    g * (1.0 - v) / 2.0
                } else {
                    g * (v + 1.0) / 2.0
                })
            })
            .collect();
        // The authors backpropagate `out = −δ·x(θ)` with ones: the gradient of Σ c·x(θ).
        let mut theta = agent.x.params.clone();
        let num = central(
            &mut |t| {
                agent.x.params.copy_from_slice(t);
                let mut x = vec![0.0; n * p];
                agent.params_for(&states, n, &mut x);
                x.iter().zip(&c).map(|(x, c)| x * c).sum()
            },
            &mut theta,
        );
        close(
            &analytic,
            &num,
            if multipass {
                "MP-DQN parameter loss"
            } else {
                "P-DQN parameter loss"
            },
        );
        // The returned loss is −mean Σ Q at x(s).
        agent.x.params.copy_from_slice(&theta);
        let l = agent.losses(&batch).param;
        let mut total = 0.0;
        let mut q = vec![0.0; k];
        for b in 0..n {
            agent.q_values(&states[b * 3..b * 3 + 3], &xs[b * p..(b + 1) * p], &mut q);
            total += q.iter().sum::<f32>();
        }
        assert!(
            (l + total / n as f32).abs() < 1e-5,
            "{l} vs {}",
            -total / n as f32
        );
    }
}

/// The agent's multi-pass gradients (first layer shared by the copies, only `Q_a` of copy `a`
/// computed) against the textbook multi-pass: the `K·B × (S + P)` stacked input through the
/// plain [`Mlp`] forward and backward. Analytic against analytic, so no kink can hide a
/// difference; they agree to `f32` rounding. Wide nets (past the 8-lane dot chunks).
#[test]
fn multipass_gradients_equal_the_stacked_textbook_computation() {
    for hidden in [&[20][..], &[33, 9], &[64]] {
        let (mut agent, batch) = tiny_agent(true, hidden);
        agent.sync_targets();
        let n = batch.len();
        let (o, p, k) = (3usize, agent.param_dim(), agent.num_actions());
        let w = o + p;
        let ranges: Vec<_> = (0..k).map(|a| agent.param_range(a)).collect();
        let stack = |x: &[f32]| -> Vec<f32> {
            let mut v = vec![0.0; k * n * w];
            for a in 0..k {
                for b in 0..n {
                    let row = &mut v[(a * n + b) * w..(a * n + b + 1) * w];
                    row[..o].copy_from_slice(&batch.states[b * o..(b + 1) * o]);
                    for j in ranges[a].clone() {
                        row[o + j] = x[b * p + j];
                    }
                }
            }
            v
        };
        agent.losses(&batch);
        let (q_grad, x_grad) = (agent.q_grad().to_vec(), agent.param_grad().to_vec());
        let q = agent.q.clone();
        let mut tape = q.tape(k * n);
        // TD targets with the (synchronised) target networks = the online ones.
        let mut x2 = vec![0.0; n * p];
        agent.params_for(&batch.next_states, n, &mut x2);
        let mut next = batch.clone();
        next.states = batch.next_states.clone();
        let stack2 = {
            let mut v = vec![0.0; k * n * w];
            for a in 0..k {
                for b in 0..n {
                    let row = &mut v[(a * n + b) * w..(a * n + b + 1) * w];
                    row[..o].copy_from_slice(&batch.next_states[b * o..(b + 1) * o]);
                    for j in ranges[a].clone() {
                        row[o + j] = x2[b * p + j];
                    }
                }
            }
            v
        };
        let out2 = q.forward(&stack2, k * n, &mut tape).to_vec();
        let y: Vec<f32> = (0..n)
            .map(|b| {
                let m = (0..k)
                    .map(|a| out2[(a * n + b) * k + a])
                    .fold(f32::NEG_INFINITY, f32::max);
                batch.rewards[b] + (1.0 - batch.terminals[b]) * 0.95 * m
            })
            .collect();
        let out = q.forward(&stack(&batch.params), k * n, &mut tape).to_vec();
        let mut dq = vec![0.0; k * n * k];
        for b in 0..n {
            let a = usize::from(batch.actions[b]);
            let i = (a * n + b) * k + a;
            dq[i] = 2.0 * (out[i] - y[b]) / n as f32;
        }
        let mut g = vec![0.0; q.len()];
        q.backward(&mut tape, &dq, Some(&mut g), None);
        close_exact(&q_grad, &g, "multi-pass Q gradient");
        // The parameter network's gradient.
        let mut xs = vec![0.0; n * p];
        agent.params_for(&batch.states, n, &mut xs);
        q.forward(&stack(&xs), k * n, &mut tape);
        let mut dq = vec![0.0; k * n * k];
        for a in 0..k {
            for b in 0..n {
                dq[(a * n + b) * k + a] = 1.0 / n as f32;
            }
        }
        let mut dxin = vec![0.0; k * n * w];
        q.backward(&mut tape, &dq, None, Some(&mut dxin));
        let xnet = agent.x.clone();
        let mut c = vec![0.0; n * xnet.output()];
        for a in 0..k {
            for j in ranges[a].clone() {
                for b in 0..n {
                    let g = dxin[(a * n + b) * w + o + j];
                    let v = xs[b * p + j];
                    c[b * xnet.output() + j] = -(if g > 0.0 {
                        g * (1.0 - v) / 2.0
                    } else {
                        g * (v + 1.0) / 2.0
                    });
                }
            }
        }
        let mut xt = xnet.tape(n);
        xnet.forward(&batch.states, n, &mut xt);
        let mut gx = vec![0.0; xnet.len()];
        xnet.backward(&mut xt, &c, Some(&mut gx), None);
        close_exact(&x_grad, &gx, "multi-pass parameter gradient");
    }
}

fn close_exact(a: &[f32], b: &[f32], what: &str) {
    let scale = b.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    assert!(scale > 1e-3, "{what}: all tiny");
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= 1e-5 * scale + 1e-4 * y.abs(),
            "{what}[{i}]: {x} vs {y} (scale {scale})"
        );
    }
}
