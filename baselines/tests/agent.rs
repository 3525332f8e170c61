//! MP-DQN's behaviour: multi-pass equals K single passes, seeded runs are bit-identical (alone
//! or two at once on two threads), it learns a small task a random policy fails, and the
//! configuration's `init` is checked against the domain.

// Index loops mirror the matrix formulas they check.
#![allow(clippy::needless_range_loop)]
use baselines::config::{InitMode, MpdqnConfig};
use baselines::mpdqn::{AgentError, Mpdqn, streams};
use baselines::replay::Batch;
use baselines::train::{Episode, Runner};
use baselines::wrap::{Scaled, gym_goal};
use pearl_core::env::{Env, Info, StartError, Step};
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, ActionSpace, ActionSpec, Obs, Param, StateSpace, Var, obs_from};

fn small_cfg(multipass: bool) -> MpdqnConfig {
    let mut cfg = MpdqnConfig::goal();
    cfg.multipass = multipass;
    cfg.hidden = vec![16];
    cfg.batch_size = 8;
    cfg.replay_size = 64;
    cfg.q_output_std = 0.3;
    cfg.param_output_std = 0.3;
    cfg.init = InitMode::Random;
    cfg
}

#[test]
fn multipass_q_equals_k_single_passes() {
    let sizes = [2, 1, 0, 3];
    let mp = Mpdqn::new(&small_cfg(true), 5, &sizes, false, 3).unwrap();
    let mut single = Mpdqn::new(&small_cfg(false), 5, &sizes, false, 4).unwrap();
    // The same Q weights in a one-pass agent.
    single.q.params.copy_from_slice(&mp.q.params);
    single.x.params.copy_from_slice(&mp.x.params);
    single.passthrough = mp.passthrough.clone();
    let mut mp = mp;
    let mut rng = Pcg32::new(1, 1);
    let k = sizes.len();
    let n = 8;
    let p = mp.param_dim();
    let states: Vec<f32> = (0..n * 5).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
    let xs: Vec<f32> = (0..n * p).map(|_| rng.uniform(-1.0, 1.0) as f32).collect();
    let mut total_single = 0.0f64;
    for b in 0..n {
        let s = &states[b * 5..(b + 1) * 5];
        let x = &xs[b * p..(b + 1) * p];
        let mut q_mp = vec![0.0; k];
        mp.q_values(s, x, &mut q_mp);
        for a in 0..k {
            // Pass a: only action a's parameters, the others zero.
            let mut masked = vec![0.0; p];
            let r = mp.param_range(a);
            masked[r.clone()].copy_from_slice(&x[r]);
            let mut q1 = vec![0.0; k];
            single.q_values(s, &masked, &mut q1);
            assert!(
                (q_mp[a] - q1[a]).abs() <= 1e-6 * q1[a].abs().max(1.0),
                "b {b} a {a}"
            );
            // The passes differ: other parameters do change one-pass Q.
            total_single += f64::from(q1[a]);
        }
        let mut q_all = vec![0.0; k];
        single.q_values(s, x, &mut q_all);
        assert!(q_all.iter().zip(&q_mp).any(|(a, b)| (a - b).abs() > 1e-4));
    }
    // The update's batched multi-pass (K·B rows at once) gives the same sum: its parameter
    // loss is −mean_b Σ_a Q(s_b, x(s_b)), with x(s) from the network.
    let mut batch = Batch::new(n, 5, p);
    batch.states = states.clone();
    batch.next_states = states.clone();
    let mut xnet = vec![0.0; n * p];
    mp.params_for(&states, n, &mut xnet);
    let mut want = 0.0f64;
    for b in 0..n {
        let mut q = vec![0.0; k];
        for a in 0..k {
            let mut masked = vec![0.0; p];
            let r = mp.param_range(a);
            masked[r.clone()].copy_from_slice(&xnet[b * p + r.start..b * p + r.end]);
            single.q_values(&states[b * 5..(b + 1) * 5], &masked, &mut q);
            want += f64::from(q[a]);
        }
    }
    let got = -f64::from(mp.losses(&batch).param) * n as f64;
    assert!(
        (got - want).abs() < 1e-4 * want.abs().max(1.0),
        "{got} vs {want}"
    );
    assert!(total_single.abs() > 0.0);
}

fn goal_trace(seed: u64, episodes: u32) -> (Vec<Episode>, Vec<f32>) {
    let mut cfg = MpdqnConfig::goal();
    cfg.epsilon_episodes = 10;
    cfg.batch_size = 32;
    cfg.learning_starts = 32;
    let mut env = gym_goal();
    let mut agent = Mpdqn::new(&cfg, env.obs_dim(), env.param_sizes(), true, seed).unwrap();
    let mut runner = Runner::new(env.obs_dim(), agent.param_dim());
    let mut rng = Pcg32::from_seed_stream(seed, streams::ENV);
    let trace = (0..episodes)
        .map(|_| runner.train_episode(&mut agent, &mut env, &mut rng))
        .collect();
    assert!(agent.updates() > 0);
    let mut w = agent.q.params.clone();
    w.extend_from_slice(&agent.x.params);
    (trace, w)
}

#[test]
fn same_seed_gives_a_bit_identical_run_alone_or_two_at_once() {
    let a = goal_trace(7, 60);
    let b = goal_trace(7, 60);
    assert_eq!(a.0, b.0);
    assert!(
        a.1.iter()
            .zip(&b.1)
            .all(|(x, y)| x.to_bits() == y.to_bits())
    );
    // Two trials at once on two threads: each as alone.
    let (c, d) = std::thread::scope(|s| {
        let h1 = s.spawn(|| goal_trace(7, 60));
        let h2 = s.spawn(|| goal_trace(8, 60));
        (h1.join().unwrap(), h2.join().unwrap())
    });
    assert_eq!(c.0, a.0);
    assert!(
        c.1.iter()
            .zip(&a.1)
            .all(|(x, y)| x.to_bits() == y.to_bits())
    );
    // Another seed is another run.
    assert_ne!(d.0, a.0);
}

/// A task a random policy fails: the state is a target `t ∈ [−1, 1]`; `aim(p)` pays
/// `1 − |p − t|` and succeeds when `|p − t| < 0.1`; `pass` pays 0.6. One action per episode.
/// Uniformly random play succeeds in about 5% of episodes (half the time `aim`, then a 10%
/// window); `pass` always is the safe choice for a learner that cannot aim.
struct Aim {
    target: f64,
    obs: StateSpace,
    act: ActionSpace,
}

impl Aim {
    fn new() -> Self {
        Aim {
            target: 0.0,
            obs: StateSpace::new(&[Var::continuous(-1.0, 1.0)]).unwrap(),
            act: ActionSpace::new(&[
                ActionSpec::new(&[Param::real(-1.0, 1.0)]).unwrap(),
                ActionSpec::new(&[]).unwrap(),
            ])
            .unwrap(),
        }
    }
}

impl Env for Aim {
    fn id(&self) -> &'static str {
        "Aim-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.obs
    }
    fn action_space(&self) -> &ActionSpace {
        &self.act
    }
    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        self.target = rng.uniform(-1.0, 1.0);
        obs_from(&[self.target])
    }
    fn reset_from(&mut self, start: &[f64], _rng: &mut Pcg32) -> Result<Obs, StartError> {
        self.target = start[0];
        Ok(obs_from(start))
    }
    fn step(&mut self, action: &Action, _rng: &mut Pcg32) -> Step {
        let a = self.act.clip(action).unwrap();
        let (reward, success) = if a.label == 0 {
            let e = (a.params[0] - self.target).abs();
            (1.0 - e, e < 0.1)
        } else {
            (0.6, false)
        };
        Step {
            obs: obs_from(&[self.target]),
            reward,
            terminated: true,
            truncated: false,
            info: Info { success },
        }
    }
}

fn success_rate(
    runner: &mut Runner,
    agent: &mut Mpdqn,
    env: &mut Scaled<Aim>,
    rng: &mut Pcg32,
    n: u32,
) -> f64 {
    (0..n)
        .filter(|_| runner.eval_episode(agent, env, rng).success)
        .count() as f64
        / f64::from(n)
}

#[test]
fn mpdqn_learns_a_task_that_random_play_fails() {
    let mut cfg = MpdqnConfig::goal();
    cfg.hidden = vec![32];
    cfg.batch_size = 32;
    cfg.replay_size = 5000;
    cfg.learning_starts = 32;
    cfg.gamma = 0.0;
    cfg.lr_q = 1e-2;
    cfg.lr_param = 1e-3;
    cfg.reward_scale = 1.0;
    cfg.epsilon_episodes = 300;
    cfg.epsilon_final = 0.05;
    cfg.ou_noise = false;
    cfg.init = InitMode::Zero;
    cfg.horizon = 1;
    let mut env = Scaled::new(Aim::new());
    let mut agent = Mpdqn::new(&cfg, 1, env.param_sizes(), false, 1).unwrap();
    let mut runner = Runner::new(1, agent.param_dim());
    let mut rng = Pcg32::new(2, 2);
    let mut eval_rng = Pcg32::new(3, 3);
    // A uniformly random policy (random label, random parameter) fails.
    let mut random_env = Aim::new();
    let mut prng = Pcg32::new(4, 4);
    let mut random_ok = 0;
    for _ in 0..2000 {
        random_env.reset(&mut prng);
        let a = Action::with1(prng.below(2) as u8, prng.uniform(-1.0, 1.0));
        random_ok += u32::from(random_env.step(&a, &mut prng).info.success);
    }
    assert!(
        f64::from(random_ok) / 2000.0 < 0.08,
        "random play succeeded {random_ok}/2000"
    );
    for _ in 0..3000 {
        runner.train_episode(&mut agent, &mut env, &mut rng);
    }
    let rate = success_rate(&mut runner, &mut agent, &mut env, &mut eval_rng, 500);
    assert!(rate > 0.8, "greedy success {rate}");
}

#[test]
fn authors_init_is_refused_outside_gym_goal() {
    let cfg = MpdqnConfig::goal();
    let e = Mpdqn::new(&cfg, 3, &[1, 0], false, 0).unwrap_err();
    assert!(matches!(e, AgentError::Init(_)));
    assert!(e.to_string().contains("init"));
    assert!(matches!(
        Mpdqn::new(&cfg, 3, &[], false, 0),
        Err(AgentError::NoActions)
    ));
    // On gym-goal it is the hand-crafted policy: kick-to aims from the ball, shoots at ±0.857.
    let a = Mpdqn::new(&cfg, 17, &[2, 1, 1], true, 0).unwrap();
    assert_eq!(
        a.passthrough.bias,
        vec![-0.375, 0.0, 0.857_346_65, -0.857_346_65]
    );
    assert_eq!(a.passthrough.weight[10], 0.5);
}
