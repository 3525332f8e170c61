//! Primitive steps per second of each domain, with random actions (as `pearl_envs::check` draws
//! them) and resets whenever an episode ends.
//!
//! `cargo bench -p pearl-envs --bench steps`; criterion reports the time of a batch of 1 000 steps.
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pearl_core::env::Env;
use pearl_core::rng::Pcg32;
use pearl_envs::any::{AnyEnv, Domain, DomainOptions};
use pearl_envs::check::random_action;
use std::hint::black_box;

fn steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("primitive_steps");
    group.throughput(Throughput::Elements(1_000));
    for domain in Domain::ALL {
        let mut env = AnyEnv::new(domain, &DomainOptions::default()).expect("embedded config");
        let mut env_rng = Pcg32::new(1, 1);
        let mut act_rng = Pcg32::new(1, 2);
        // Pre-draw the actions so the bench times the environment, not the action sampler.
        let space = env.action_space().clone();
        let actions: Vec<_> = (0..4_096)
            .map(|_| random_action(&space, &mut act_rng))
            .collect();
        env.reset(&mut env_rng);
        let mut i = 0usize;
        group.bench_function(domain.name(), |b| {
            b.iter(|| {
                for _ in 0..1_000 {
                    let step = env.step(&actions[i % actions.len()], &mut env_rng);
                    i += 1;
                    if step.done() {
                        env.reset(&mut env_rng);
                    }
                    black_box(&step);
                }
            })
        });
    }
    group.finish();
}

criterion_group!(benches, steps);
criterion_main!(benches);
