//! HyAR-TD3's cost on gym-goal's shapes (17 observation values, actions with 2, 1, 1
//! parameters, embedding and latent 6, VAE hidden 256, actor and critics 256-256, batch 128):
//! * `hyar/update`: one TD3 update (minibatch, relabelling through the VAE's encoder and
//!   decoder, the twin critics' step, and every second update the actor's step and the soft
//!   updates; the mean of two consecutive updates is the per-update cost);
//! * `hyar/step`: one TD3-phase step with its update (the act on the next state through the
//!   actor and the VAE's decoder, the store, the update), the unit of the authors' ~40 ms;
//! * `hyar/vae_step`: one VAE step on a minibatch of 64.
//!
//! Each is measured in wall time and in this thread's CPU time (see [`both`]).
//!
//! `cargo bench -p pearl-baselines --bench hyar`

use baselines::hyar::Hyar;
use baselines::hyar_config::HyarConfig;
use cpu_time::ThreadTime;
use criterion::{Criterion, criterion_group, criterion_main};
use pearl_core::rng::Pcg32;

fn filled_agent() -> (Hyar, Vec<f32>) {
    let cfg = HyarConfig::goal();
    let mut agent = Hyar::new(&cfg, 17, &[2, 1, 1], 0).unwrap();
    let mut rng = Pcg32::new(1, 1);
    let states: Vec<f32> = (0..400 * 17)
        .map(|_| rng.uniform(-1.0, 1.0) as f32)
        .collect();
    for i in 0..300 {
        agent.random_action();
        agent.observe_warmup(
            &states[i * 17..(i + 1) * 17],
            &states[(i + 1) * 17..(i + 2) * 17],
        );
    }
    agent.pretrain_vae();
    for i in 0..300 {
        agent.act(&states[i * 17..(i + 1) * 17], true);
        let r = if i % 4 == 3 { -1.0 } else { 0.0 };
        agent.observe(
            &states[i * 17..(i + 1) * 17],
            r,
            &states[(i + 1) * 17..(i + 2) * 17],
            i % 4 == 3,
        );
    }
    (agent, states)
}

/// Runs `f` as a criterion benchmark twice: `NAME/wall` (elapsed time) and `NAME/cpu` (this
/// thread's CPU time, `CLOCK_THREAD_CPUTIME_ID`).
fn both<F: FnMut()>(c: &mut Criterion, name: &str, mut f: F) {
    c.bench_function(&format!("{name}/wall"), |b| b.iter(&mut f));
    c.bench_function(&format!("{name}/cpu"), |b| {
        b.iter_custom(|iters| {
            let t = ThreadTime::now();
            for _ in 0..iters {
                f();
            }
            t.elapsed()
        })
    });
}

fn bench(c: &mut Criterion) {
    let (mut agent, states) = filled_agent();
    both(c, "hyar/update", || agent.train_step());
    let mut i = 0usize;
    both(c, "hyar/step", || {
        let s = &states[(i % 300) * 17..(i % 300 + 1) * 17];
        let s2 = &states[(i % 300 + 1) * 17..(i % 300 + 2) * 17];
        let done = i % 4 == 3;
        agent.observe(s, if done { -1.0 } else { 0.0 }, s2, done);
        agent.act(s2, true);
        agent.maybe_train();
        i += 1;
    });
    both(c, "hyar/vae_step", || {
        agent.vae_train(1);
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
