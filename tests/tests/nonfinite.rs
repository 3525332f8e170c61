//! A real domain (Office, the host's arenas and the host's agent configuration) whose rewards are
//! replaced by bad numbers from a chosen step on: an infinite or NaN reward stops the trial with
//! the host's message naming the trial, the episode, the step and the value, and what to do;
//! `env.nonfinite = "clamp"` clamps and counts instead; a huge finite reward saturates, is
//! counted, and greedy episodes still act.

use envs::any::{AnyEnv, DomainOptions};
use pearl_core::agent::{Agent, EnvFault, InputCounts};
use pearl_core::env::{Env, Step};
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, ActionSpace, Obs, StateSpace};
use pearl_host::config::{Config, Domain, NonFinite, Variant};
use pearl_host::learner::{OwnedStorage, initial_abstraction};
use pearl_host::presets;
use pearl_host::trial::{agent_config, fault_message, storage_sizes};

/// Office with `bad` as the reward of every primitive step from step `from_step` of the whole
/// run on (training and evaluation steps counted together).
struct BadOffice {
    inner: AnyEnv,
    steps: u64,
    from_step: u64,
    bad: f64,
}

impl Env for BadOffice {
    fn id(&self) -> &'static str {
        "BadOffice-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &ActionSpace {
        self.inner.action_space()
    }
    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        self.inner.reset(rng)
    }
    fn reset_from(
        &mut self,
        start: &[f64],
        rng: &mut Pcg32,
    ) -> Result<Obs, pearl_core::env::StartError> {
        self.inner.reset_from(start, rng)
    }
    fn step(&mut self, action: &Action, rng: &mut Pcg32) -> Step {
        let mut step = self.inner.step(action, rng);
        self.steps += 1;
        if self.steps >= self.from_step {
            step.reward = self.bad;
        }
        step
    }
}

fn office(nonfinite: NonFinite) -> Config {
    // Any family's Office uniform preset (the families' names are not the point here).
    let mut cfg = presets::PRESETS
        .iter()
        .find(|p| p.domain == Domain::Office && p.variant == Variant::Uniform)
        .expect("preset")
        .resolve(&[])
        .expect("valid");
    cfg.episodes = 30;
    cfg.eval_every = 10;
    cfg.eval_episodes = 5;
    cfg.n_refine = 10;
    cfg.env.nonfinite = nonfinite;
    cfg
}

/// Trial `trial` of `cfg` on the bad Office: the fault, the counts, whether every Q value is
/// finite, and the steps of a greedy episode afterwards.
fn run(
    cfg: &Config,
    trial: u64,
    from_step: u64,
    bad: f64,
) -> (Result<(), EnvFault>, InputCounts, bool, u32) {
    let inner = AnyEnv::new(Domain::Office, &DomainOptions::default()).expect("office");
    let mut env = BadOffice {
        inner,
        steps: 0,
        from_step,
        bad,
    };
    let acfg = agent_config(cfg);
    let mut storage = OwnedStorage::<f32>::new(&storage_sizes(cfg));
    let (split, bisections) = initial_abstraction(Domain::Office);
    let (mut agent, mut streams) =
        Agent::new_trial(acfg, &env, storage.lend(), split, bisections, trial).expect("agent");
    let result = agent.run(&mut env, &mut streams, cfg.episodes, |_, _| {});
    let finite = agent.abstraction().q_values().iter().all(|q| q.is_finite());
    let greedy = agent
        .greedy_episode(&mut env, &mut streams.eval_env, &mut streams.eval)
        .map_or(0, |s| s.steps);
    (result, agent.input_counts(), finite, greedy)
}

#[test]
fn an_infinite_reward_fails_the_trial_with_a_message_naming_everything() {
    let cfg = office(NonFinite::Error);
    let (result, ..) = run(&cfg, 4, 1_000, f64::INFINITY);
    let fault = result.expect_err("an infinite reward stops the trial");
    let message = fault_message(4, &fault);
    assert!(
        message.starts_with("trial 4: the environment returned reward = inf at step "),
        "{message}"
    );
    assert!(message.contains(" of training episode "), "{message}");
    assert!(message.contains("env.nonfinite = \"clamp\""), "{message}");
    // The 1000th step of the run falls in a training episode after a few full ones.
    let pearl_core::agent::FaultPhase::Training { episode } = fault.phase else {
        panic!("{fault:?}")
    };
    assert!(episode > 1, "{fault:?}");
    assert!(fault.step >= 1);
}

#[test]
fn clamp_mode_counts_and_a_huge_reward_saturates() {
    let cfg = office(NonFinite::Clamp);
    let (result, counts, finite, greedy) = run(&cfg, 1, 500, f64::NAN);
    result.expect("clamped");
    assert!(
        counts.nonfinite > 0 && finite && greedy > 0,
        "{counts:?} {greedy}"
    );

    let cfg = office(NonFinite::Error);
    let (result, counts, finite, greedy) = run(&cfg, 1, 500, 1e300);
    result.expect("a finite reward is no error");
    assert!(
        counts.saturated > 0 && counts.saturated_updates > 0,
        "{counts:?}"
    );
    assert!(finite, "every Q value stays finite");
    assert!(greedy > 0, "greedy episodes still act");
}
