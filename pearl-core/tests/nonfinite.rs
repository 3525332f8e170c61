//! Bad numbers from an environment: a NaN or infinite reward or observation is an error naming
//! the episode, the step and the value (or, with `NonFinite::Clamp`, clamped and counted); a
//! finite value beyond the `f32` range saturates and is counted; the `f32` learner never holds
//! an infinite or NaN Q value, so greedy episodes still act.
//!
//! The environment is a corridor (x ∈ [0, 1], `move(d)`, −1 a step, +10 at x ≥ 0.9) wrapped in
//! [`Faulty`], which replaces the reward (or the observation) of chosen steps by a bad value.

use pearl_core::agent::{
    Agent, AgentConfig, Capacity, EnvFault, Event, FaultPhase, FaultSource, NonFinite,
    OwnedStorage, StorageSizes, Streams,
};
use pearl_core::env::{Env, Info, StartError, Step};
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, ActionSpace, ActionSpec, Obs, Param, StateSpace, Var, obs_from};

/// Which value [`Faulty`] replaces.
#[derive(Clone, Copy, Debug)]
enum Target {
    Reward,
    Obs,
}

/// The corridor, with `bad` in place of the reward or the observation of every primitive step
/// numbered `every_step`·k (k ≥ 1) from reset number `from_reset` on (1-based, counting
/// training and evaluation resets); `every_step = 0` puts `bad` into the reset's observation.
struct Faulty {
    x: f64,
    t: u32,
    resets: u32,
    from_reset: u32,
    every_step: u32,
    target: Target,
    bad: f64,
    obs: StateSpace,
    act: ActionSpace,
}

impl Faulty {
    fn new(from_reset: u32, every_step: u32, target: Target, bad: f64) -> Self {
        Faulty {
            x: 0.0,
            t: 0,
            resets: 0,
            from_reset,
            every_step,
            target,
            bad,
            obs: StateSpace::new(&[Var::continuous(0.0, 1.0)]).unwrap(),
            act: ActionSpace::new(&[ActionSpec::new(&[Param::real(-0.1, 0.1)]).unwrap()]).unwrap(),
        }
    }

    fn armed(&self) -> bool {
        self.resets >= self.from_reset
    }
}

impl Env for Faulty {
    fn id(&self) -> &'static str {
        "Faulty-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.obs
    }
    fn action_space(&self) -> &ActionSpace {
        &self.act
    }
    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        self.x = rng.uniform(0.0, 0.2);
        self.t = 0;
        self.resets += 1;
        if self.armed() && self.every_step == 0 {
            return obs_from(&[self.bad]);
        }
        obs_from(&[self.x])
    }
    fn reset_from(&mut self, s: &[f64], _rng: &mut Pcg32) -> Result<Obs, StartError> {
        self.x = s[0];
        self.t = 0;
        Ok(obs_from(&[self.x]))
    }
    fn step(&mut self, a: &Action, _rng: &mut Pcg32) -> Step {
        let a = self.act.clip(a).unwrap();
        self.t += 1;
        self.x = (self.x + a.params[0]).clamp(0.0, 1.0);
        let goal = self.x >= 0.9;
        let mut step = Step {
            obs: obs_from(&[self.x]),
            reward: if goal { 10.0 } else { -1.0 },
            terminated: goal,
            truncated: self.t >= 60,
            info: Info { success: goal },
        };
        if self.armed() && self.every_step > 0 && self.t.is_multiple_of(self.every_step) {
            match self.target {
                Target::Reward => step.reward = self.bad,
                Target::Obs => step.obs = obs_from(&[self.bad]),
            }
        }
        step
    }
}

/// Arenas for a uniform agent: 256 SPA-CAT nodes, 4096 APT nodes (and Q values), 16 traces,
/// 4096 memo slots, 64 candidates, nothing for flexible splits.
fn uniform_arenas() -> OwnedStorage<f32> {
    let cap = Capacity {
        nodes: 256,
        classifiers: 0,
        actions: 4096,
        traces: 16,
        memo: 4096,
        samples_per_state: 0,
        sample_states: 0,
        interval_states: 0,
        candidates: 64,
    };
    // Uniform, no frozen memo: only the variant and modes of a configuration decide the sizes.
    let cfg = AgentConfig::new(0.1, 0.9, 0.0, 0.9);
    OwnedStorage::new(&StorageSizes::new(&cfg, &cap))
}

fn config(nonfinite: NonFinite) -> AgentConfig {
    let mut c = AgentConfig::new(0.1, 0.95, 0.5, 0.99);
    c.horizon = 60;
    c.n_refine = 20;
    c.eval_every = 20;
    c.eval_episodes = 10;
    c.k_cap = 4;
    c.k_cap_actions = 4;
    c.variables_to_split = 1;
    c.nonfinite = nonfinite;
    c
}

const SPLIT: &[&[usize]] = &[&[0], &[0], &[0]];

/// Runs `episodes` training episodes on `env`; returns the result, the steps of every training
/// episode, the agent's counts, whether every Q value is finite, and the steps of a greedy
/// episode after the run.
fn run(
    env: &mut Faulty,
    nonfinite: NonFinite,
    episodes: u32,
) -> (
    Result<(), EnvFault>,
    Vec<u32>,
    pearl_core::agent::InputCounts,
    bool,
    Option<u32>,
) {
    let mut arenas = uniform_arenas();
    let mut agent = Agent::new(config(nonfinite), env, arenas.lend(), SPLIT, 0, 3).unwrap();
    let mut streams = Streams::new(3);
    let mut steps = Vec::new();
    let result = agent.run(env, &mut streams, episodes, |e, _| {
        if let Event::Episode(_, s) = e {
            steps.push(s.steps);
        }
    });
    let finite = agent.abstraction().q_values().iter().all(|q| q.is_finite());
    let greedy = agent
        .greedy_episode(env, &mut streams.eval_env, &mut streams.eval)
        .ok()
        .map(|s| s.steps);
    (result, steps, agent.input_counts(), finite, greedy)
}

#[test]
fn an_infinite_reward_is_an_error_naming_episode_step_and_value() {
    // Resets 1 and 2 are training episodes 1 and 2; reset 3 is training episode 3.
    let mut env = Faulty::new(3, 5, Target::Reward, f64::INFINITY);
    let (result, steps, counts, finite, _) = run(&mut env, NonFinite::Error, 10);
    let fault = result.expect_err("an infinite reward must stop the trial");
    assert_eq!(
        fault,
        EnvFault {
            phase: FaultPhase::Training { episode: 3 },
            step: 5,
            source: FaultSource::Reward,
            value: f64::INFINITY,
        }
    );
    assert_eq!(
        fault.to_string(),
        "the environment returned reward = inf at step 5 of training episode 3"
    );
    // Only the two finished episodes were reported; nothing was clamped; nothing is infinite.
    assert_eq!(steps.len(), 2);
    assert_eq!(counts.nonfinite, 0);
    assert!(finite);
}

#[test]
fn a_nan_reward_and_a_nan_observation_are_errors_too() {
    let mut env = Faulty::new(1, 1, Target::Reward, f64::NAN);
    let (result, ..) = run(&mut env, NonFinite::Error, 5);
    let fault = result.unwrap_err();
    assert_eq!(fault.source, FaultSource::Reward);
    assert_eq!(
        (fault.phase, fault.step),
        (FaultPhase::Training { episode: 1 }, 1)
    );
    assert!(fault.value.is_nan());
    assert!(
        fault.to_string().contains("reward = NaN at step 1"),
        "{fault}"
    );

    let mut env = Faulty::new(2, 0, Target::Obs, f64::NEG_INFINITY);
    let fault = run(&mut env, NonFinite::Error, 5).0.unwrap_err();
    assert_eq!(
        (fault.phase, fault.step, fault.source),
        (FaultPhase::Training { episode: 2 }, 0, FaultSource::Obs(0))
    );
    assert_eq!(
        fault.to_string(),
        "the environment returned observation variable 0 = -inf at the reset of training episode 2"
    );
}

#[test]
fn a_fault_during_an_evaluation_names_the_greedy_episode() {
    // 20 training resets, then the evaluation's; its 4th greedy episode is reset 24.
    let mut env = Faulty::new(24, 2, Target::Obs, f64::NAN);
    let fault = run(&mut env, NonFinite::Error, 40).0.unwrap_err();
    assert_eq!(
        fault.phase,
        FaultPhase::Evaluation {
            after: 20,
            episode: 4
        }
    );
    assert_eq!(fault.step, 2);
    assert!(
        fault.to_string().ends_with(
            "at step 2 of greedy episode 4 of the evaluation after 20 training episodes"
        ),
        "{fault}"
    );
}

#[test]
fn clamp_mode_clamps_counts_and_keeps_learning() {
    for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
        let mut env = Faulty::new(1, 3, Target::Reward, bad);
        let (result, steps, counts, finite, greedy) = run(&mut env, NonFinite::Clamp, 60);
        result.unwrap();
        assert_eq!(steps.len(), 60);
        assert!(counts.nonfinite > 0, "{bad}: {counts:?}");
        assert!(finite, "{bad}: a Q value is not finite");
        assert!(greedy.is_some_and(|s| s > 0), "{bad}: greedy {greedy:?}");
        assert!(
            steps.iter().all(|&s| s > 0),
            "{bad}: an episode ran 0 steps"
        );
    }
    let mut env = Faulty::new(1, 2, Target::Obs, f64::INFINITY);
    let (result, _, counts, finite, _) = run(&mut env, NonFinite::Clamp, 30);
    result.unwrap();
    assert!(counts.nonfinite > 0 && finite, "{counts:?}");
}

#[test]
fn huge_finite_rewards_saturate_are_counted_and_never_stop_acting() {
    // Before: 1e300 made the f32 Q values infinite, then NaN, and episodes ran 0 steps.
    for bad in [1e300, -1e300, 1e39] {
        let mut env = Faulty::new(1, 3, Target::Reward, bad);
        let (result, steps, counts, finite, greedy) = run(&mut env, NonFinite::Error, 100);
        result.expect("a finite reward is not an error");
        assert!(finite, "{bad}: a Q value is not finite");
        assert!(counts.saturated > 0, "{bad}: {counts:?}");
        assert!(counts.saturated_updates > 0, "{bad}: {counts:?}");
        assert_eq!(counts.nonfinite, 0);
        assert!(
            steps.iter().all(|&s| s > 0),
            "{bad}: an episode ran 0 steps"
        );
        assert!(greedy.is_some_and(|s| s > 0), "{bad}: greedy {greedy:?}");
    }
}

#[test]
fn in_range_values_are_not_counted() {
    // The corridor's own rewards and observations: nothing bounded, nothing saturated.
    let mut env = Faulty::new(u32::MAX, 1, Target::Reward, f64::NAN);
    let (result, steps, counts, finite, _) = run(&mut env, NonFinite::Error, 60);
    result.unwrap();
    assert_eq!(steps.len(), 60);
    assert_eq!(counts, pearl_core::agent::InputCounts::default());
    assert!(finite);
}
