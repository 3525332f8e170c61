//! A user's own problem: a small parameterized-action environment written outside the `envs`
//! crate and trained with PEARL through the public API.
//!
//! **Drone delivery.** A drone on the unit square starts near (0.1, 0.1) and must reach the
//! landing pad around (0.85, 0.85). It has two actions: `fly(heading)` with one real parameter,
//! the heading in radians on [−π, π], which moves it 0.04 in that direction, and `hover`, with no
//! parameter. Every step costs −1; landing pays +100 and ends the episode; 150 steps truncate it.
//! A little wind (a uniform push of ±0.005 per axis) makes it stochastic.
//!
//! Run it with `cargo run --release -p pearl-host --example custom_env`; `cargo test` runs its
//! test, which checks that the greedy policy learns to land.

use pearl_core::agent::{Agent, AgentConfig, Event};
use pearl_core::env::{Env, Info, StartError, Step};
use pearl_core::math;
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, ActionSpace, ActionSpec, Obs, Param, StateSpace, Var, obs_from};
use pearl_host::learner::{Capacity, OwnedStorage, StorageSizes};

/// The environment: implement [`Env`] and nothing else.
struct Drone {
    pos: [f64; 2],
    t: u32,
    obs_space: StateSpace,
    act_space: ActionSpace,
}

impl Drone {
    fn new() -> Result<Self, pearl_core::space::SpaceError> {
        Ok(Drone {
            pos: [0.1, 0.1],
            t: 0,
            // Two continuous state variables with their bounds.
            obs_space: StateSpace::new(&[Var::continuous(0.0, 1.0), Var::continuous(0.0, 1.0)])?,
            // Label 0: fly(heading); label 1: hover (no parameter).
            act_space: ActionSpace::new(&[
                ActionSpec::new(&[Param::real(-core::f64::consts::PI, core::f64::consts::PI)])?,
                ActionSpec::new(&[])?,
            ])?,
        })
    }
}

impl Env for Drone {
    fn id(&self) -> &'static str {
        "Drone-v0"
    }
    fn observation_space(&self) -> &StateSpace {
        &self.obs_space
    }
    fn action_space(&self) -> &ActionSpace {
        &self.act_space
    }
    fn reset(&mut self, rng: &mut Pcg32) -> Obs {
        // Every random draw comes from the generator the caller lends.
        self.pos = [rng.uniform(0.05, 0.15), rng.uniform(0.05, 0.15)];
        self.t = 0;
        obs_from(&self.pos)
    }
    fn reset_from(&mut self, start: &[f64], _rng: &mut Pcg32) -> Result<Obs, StartError> {
        if start.len() != 2 {
            return Err(StartError::WrongLength {
                expected: 2,
                got: start.len(),
            });
        }
        if let Some(i) = start.iter().position(|x| !(0.0..=1.0).contains(x)) {
            return Err(StartError::OutOfBounds(i));
        }
        self.pos = [start[0], start[1]];
        self.t = 0;
        Ok(obs_from(&self.pos))
    }
    fn step(&mut self, action: &Action, rng: &mut Pcg32) -> Step {
        // Parameters are clipped to their declared bounds.
        let a = self.act_space.clip(action).unwrap_or(Action::new(1));
        if a.label == 0 {
            let h = a.params[0];
            self.pos[0] += 0.04 * math::cos(h);
            self.pos[1] += 0.04 * math::sin(h);
        }
        for p in &mut self.pos {
            *p = math::clamp(*p + rng.uniform(-0.005, 0.005), 0.0, 1.0);
        }
        self.t += 1;
        let landed = (self.pos[0] - 0.85).abs() < 0.07 && (self.pos[1] - 0.85).abs() < 0.07;
        Step {
            obs: obs_from(&self.pos),
            reward: if landed { 100.0 } else { -1.0 },
            terminated: landed,
            truncated: self.t >= 150,
            info: Info { success: landed },
        }
    }
}

/// Trains trial `seed` for `episodes` episodes and returns the greedy success rate of each
/// evaluation, and the final abstraction's size.
fn train(seed: u64, episodes: u32) -> (Vec<f64>, usize, usize) {
    let mut env = Drone::new().expect("valid spaces");
    // The hyperparameters: α, γ, λ, ε decay; then whatever differs from the defaults.
    let mut cfg = AgentConfig::new(0.1, 0.98, 0.1, 0.995);
    cfg.horizon = 150;
    cfg.k_cap = 8;
    cfg.k_cap_actions = 16;
    cfg.variables_to_split = 1;
    cfg.eval_episodes = 50;
    // pearl-core borrows every arena; the host allocates them once.
    let cap = Capacity {
        nodes: 2_048,
        actions: 32_768,
        ..Capacity::default()
    };
    let mut storage = OwnedStorage::<f32>::new(&StorageSizes::new(&cfg, &cap));
    // Initial abstraction: x and y bisected twice each (16 states); the heading's whole range.
    let initial: &[&[usize]] = &[&[0, 1], &[0, 1]];
    let (mut agent, mut streams) =
        Agent::new_trial(cfg, &env, storage.lend(), initial, 0, seed).expect("arenas large enough");
    let mut evals = Vec::new();
    agent
        .run(&mut env, &mut streams, episodes, |event, _| {
            if let Event::Eval(_, e) = event {
                evals.push(e.success_rate);
            }
        })
        .expect("the environment returns finite rewards and observations");
    let abs = agent.abstraction();
    (evals, abs.num_states(), abs.num_actions())
}

fn main() {
    let (evals, states, actions) = train(1, 2_000);
    for (i, s) in evals.iter().enumerate() {
        println!("after {:>5} episodes: greedy success {s:.2}", (i + 1) * 100);
    }
    println!("final abstraction: {states} abstract states, {actions} abstract actions");
}

#[test]
fn the_drone_learns_to_land() {
    let (evals, states, actions) = train(1, 2_000);
    // Untrained, the greedy drone never lands; trained, it lands in most greedy episodes of
    // the last five evaluations (seen: 0.85 on average).
    assert_eq!(evals[0], 0.0);
    let tail = &evals[evals.len() - 5..];
    let mean = tail.iter().sum::<f64>() / 5.0;
    assert!(
        mean >= 0.75,
        "greedy success of the last evaluations {tail:?}"
    );
    assert!(
        states > 16 && actions > states,
        "refined: {states} states, {actions} actions"
    );
}
