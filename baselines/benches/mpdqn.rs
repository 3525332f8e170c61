//! MP-DQN's cost on gym-goal's shapes (17 observation values, actions with 2, 1, 1
//! parameters, hidden 256, batch 128: the Q-network sees a 384 × 21 multi-pass batch):
//! * `mpdqn/update`: one update (TD targets, the Q step, the parameter step through Q with
//!   inverted gradients, both soft updates);
//! * `pdqn/update`: the same with `multipass = false` (a 128 × 21 batch);
//! * `mpdqn/decision`: one decision with its update (the act on the next state, the store, the
//!   update), the unit of the authors' 6.4 ms.
//!
//! Each is measured in wall time and in this thread's CPU time (see [`both`]).
//!
//! `cargo bench -p pearl-baselines --bench mpdqn`

use baselines::config::MpdqnConfig;
use baselines::mpdqn::Mpdqn;
use baselines::replay::Batch;
use cpu_time::ThreadTime;
use criterion::{Criterion, criterion_group, criterion_main};
use pearl_core::rng::Pcg32;

fn filled_agent(multipass: bool) -> (Mpdqn, Batch, Vec<f32>) {
    let mut cfg = MpdqnConfig::goal();
    cfg.multipass = multipass;
    let mut agent = Mpdqn::new(&cfg, 17, &[2, 1, 1], true, 0).unwrap();
    let mut rng = Pcg32::new(1, 1);
    let mut r = |n: usize| -> Vec<f32> { (0..n).map(|_| rng.uniform(-1.0, 1.0) as f32).collect() };
    let states = r(400 * 17);
    let params = r(400 * 4);
    for i in 0..300 {
        agent.observe(
            &states[i * 17..(i + 1) * 17],
            (i % 3) as u8,
            &params[i * 4..(i + 1) * 4],
            if i % 4 == 3 {
                ((i % 7) as f32 - 3.0) / 3.0
            } else {
                0.0
            },
            &states[(i + 1) * 17..(i + 2) * 17],
            i % 4 == 3,
        );
    }
    let mut batch = Batch::new(128, 17, 4);
    batch.states = r(128 * 17);
    batch.next_states = r(128 * 17);
    batch.params = r(128 * 4);
    batch.rewards = r(128);
    batch.actions = (0..128).map(|i| (i % 3) as u8).collect();
    (agent, batch, states)
}

/// Runs `f` as a criterion benchmark twice: `NAME/wall` (elapsed time) and `NAME/cpu` (this
/// thread's CPU time, `CLOCK_THREAD_CPUTIME_ID`): on a machine whose cores other processes
/// share, the wall time counts their time slices too.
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
    for (name, mp) in [("mpdqn/update", true), ("pdqn/update", false)] {
        let (mut agent, batch, _) = filled_agent(mp);
        both(c, name, || agent.update_on(&batch));
    }
    let (mut agent, _, states) = filled_agent(true);
    let mut i = 0usize;
    both(c, "mpdqn/decision", || {
        let s = &states[(i % 300) * 17..(i % 300 + 1) * 17];
        let s2 = &states[(i % 300 + 1) * 17..(i % 300 + 2) * 17];
        let a = agent.act(s2, true);
        let p = [agent.action_params()[0], 0.0, 0.0, 0.0];
        // Rewards as Goal's scaled ones: mostly 0, a terminal ±1-ish every few steps.
        let (r, done) = if i % 4 == 3 {
            (((i % 7) as f32 - 3.0) / 3.0, true)
        } else {
            (0.0, false)
        };
        agent.observe(s, a, &p, r, s2, done);
        i += 1;
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
