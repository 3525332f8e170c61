//! The authors' training and evaluation loops (`run_goal_pdqn.py`): episodes of at most
//! `horizon` actions, the next action chosen before the update on the last transition.

use pearl_core::env::Env;
use pearl_core::rng::Pcg32;

use crate::mpdqn::Mpdqn;
use crate::wrap::Scaled;

/// One episode's result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Episode {
    /// Sum of the unscaled rewards.
    pub ret: f64,
    /// The goal was reached.
    pub success: bool,
    /// Actions taken.
    pub steps: u32,
}

/// The observation buffers of the loop (allocated once).
#[derive(Clone, Debug)]
pub struct Runner {
    s: Vec<f32>,
    s2: Vec<f32>,
    params: Vec<f32>,
}

impl Runner {
    /// Buffers for observations of `obs_dim` and parameter vectors of `param_dim` values.
    pub fn new(obs_dim: usize, param_dim: usize) -> Self {
        Runner {
            s: vec![0.0; obs_dim],
            s2: vec![0.0; obs_dim],
            params: vec![0.0; param_dim],
        }
    }

    /// One training episode (ε-greedy with noise, one update per step once learning starts; the
    /// ε schedule advances at the end), as the loop of `run_goal_pdqn.py`.
    pub fn train_episode<E: Env>(
        &mut self,
        agent: &mut Mpdqn,
        env: &mut Scaled<E>,
        rng: &mut Pcg32,
    ) -> Episode {
        let horizon = agent.config().horizon;
        let scale = agent.config().reward_scale;
        env.reset(rng, &mut self.s);
        let mut a = agent.act(&self.s, true);
        self.params.copy_from_slice(agent.action_params());
        let mut ep = Episode {
            ret: 0.0,
            success: false,
            steps: 0,
        };
        for _ in 0..horizon {
            let r = agent.param_range(usize::from(a));
            let out = env.step(a, &self.params[r], rng, &mut self.s2);
            ep.steps += 1;
            ep.ret += out.reward;
            ep.success |= out.success;
            let next = agent.act(&self.s2, true);
            agent.observe(
                &self.s,
                a,
                &self.params,
                (out.reward * scale) as f32,
                &self.s2,
                out.terminated,
            );
            a = next;
            self.params.copy_from_slice(agent.action_params());
            core::mem::swap(&mut self.s, &mut self.s2);
            if out.terminated || out.truncated {
                break;
            }
        }
        agent.end_episode();
        ep
    }

    /// One greedy episode (no exploration, no learning, no draw from the agent's generator).
    pub fn eval_episode<E: Env>(
        &mut self,
        agent: &mut Mpdqn,
        env: &mut Scaled<E>,
        rng: &mut Pcg32,
    ) -> Episode {
        let horizon = agent.config().horizon;
        env.reset(rng, &mut self.s);
        let mut ep = Episode {
            ret: 0.0,
            success: false,
            steps: 0,
        };
        for _ in 0..horizon {
            let a = agent.act(&self.s, false);
            let r = agent.param_range(usize::from(a));
            let out = env.step(a, &agent.action_params()[r], rng, &mut self.s2);
            ep.steps += 1;
            ep.ret += out.reward;
            ep.success |= out.success;
            core::mem::swap(&mut self.s, &mut self.s2);
            if out.terminated || out.truncated {
                break;
            }
        }
        ep
    }
}
