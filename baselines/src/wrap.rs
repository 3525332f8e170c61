//! The authors' environment wrappers over a pearl [`Env`]: observations scaled to `[−1, 1]`
//! (`common/wrappers.py`, `ScaledStateWrapper`), action parameters given in `[−1, 1]` and mapped
//! to their bounds (`ScaledParameterisedActionWrapper`), and for gym-goal the 17 features of
//! `common/goal_domain.py`'s `GoalObservationWrapper` computed from the simulator's unclipped
//! state, as the authors' code sees it.

use envs::soccer::{Soccer, SoccerConfig};
use pearl_core::env::Env;
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, MAX_PARAMS, Obs, obs_from};

/// What a step reports, in the wrapper's terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outcome {
    /// The environment's reward, unscaled.
    pub reward: f64,
    /// The task's own end (the TD target's terminal flag).
    pub terminated: bool,
    /// The horizon's end.
    pub truncated: bool,
    /// The goal was reached.
    pub success: bool,
}

/// Computes the observation the networks see from the environment and its reported observation.
pub type Features<E> = fn(&E, &Obs) -> Obs;

/// The observation as the environment reports it.
pub fn reported<E>(_env: &E, obs: &Obs) -> Obs {
    obs.clone()
}

/// An environment seen through the authors' scaling wrappers.
#[derive(Clone, Debug)]
pub struct Scaled<E: Env> {
    env: E,
    features: Features<E>,
    obs_lo: Vec<f64>,
    obs_hi: Vec<f64>,
    param_sizes: Vec<usize>,
    param_lo: Vec<f64>,
    param_hi: Vec<f64>,
}

impl<E: Env> Scaled<E> {
    /// `env` with its reported observations, scaled by its observation space's bounds.
    pub fn new(env: E) -> Self {
        Self::with_features(env, reported::<E>)
    }

    /// `env` with the observation computed by `features` (of the same length and bounds as the
    /// environment's observation space).
    pub fn with_features(env: E, features: Features<E>) -> Self {
        let vars = env.observation_space().vars();
        let obs_lo = vars.iter().map(|v| v.low).collect();
        let obs_hi = vars.iter().map(|v| v.high).collect();
        let mut param_sizes = Vec::new();
        let (mut param_lo, mut param_hi) = (Vec::new(), Vec::new());
        for a in env.action_space().actions() {
            param_sizes.push(a.params.len());
            for p in &a.params {
                param_lo.push(p.low);
                param_hi.push(p.high);
            }
        }
        Scaled {
            env,
            features,
            obs_lo,
            obs_hi,
            param_sizes,
            param_lo,
            param_hi,
        }
    }

    /// The wrapped environment.
    pub fn env(&self) -> &E {
        &self.env
    }
    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.obs_lo.len()
    }
    /// Parameters per action label.
    pub fn param_sizes(&self) -> &[usize] {
        &self.param_sizes
    }

    fn write_obs(&self, obs: &Obs, out: &mut [f32]) {
        let f = (self.features)(&self.env, obs);
        for (i, o) in out.iter_mut().enumerate() {
            let (lo, hi) = (self.obs_lo[i], self.obs_hi[i]);
            let x = f.get(i).copied().unwrap_or(lo);
            // A variable with empty range (low == high) carries no information: 0.
            *o = if hi > lo {
                (2.0 * (x - lo) / (hi - lo) - 1.0) as f32
            } else {
                0.0
            };
        }
    }

    /// Starts an episode and writes the scaled observation to `out` (`obs_dim` values).
    pub fn reset(&mut self, rng: &mut Pcg32, out: &mut [f32]) {
        let obs = self.env.reset(rng);
        self.write_obs(&obs, out);
    }

    /// Applies action `label` with its parameters `params` in `[−1, 1]` (mapped linearly to the
    /// bounds; the environment clips what falls outside) and writes the next scaled observation.
    pub fn step(&mut self, label: u8, params: &[f32], rng: &mut Pcg32, out: &mut [f32]) -> Outcome {
        let off: usize = self.param_sizes[..usize::from(label)].iter().sum();
        let mut a = Action::new(label);
        for (j, &p) in params.iter().take(MAX_PARAMS).enumerate() {
            let (lo, hi) = (self.param_lo[off + j], self.param_hi[off + j]);
            a.params[j] = (hi - lo) * (f64::from(p) + 1.0) / 2.0 + lo;
        }
        let st = self.env.step(&a, rng);
        self.write_obs(&st.obs, out);
        Outcome {
            reward: st.reward,
            terminated: st.terminated,
            truncated: st.truncated,
            success: st.info.success,
        }
    }
}

/// `GOAL_WIDTH` of gym-goal's `config.py`.
const GOAL_WIDTH: f64 = 14.02;
/// `PITCH_LENGTH` of gym-goal's `config.py`.
const PITCH_LENGTH: f64 = 40.0;

/// `GoalObservationWrapper.keeper_projection`: where the line from the ball through the keeper
/// meets the goal line, clipped to `[−GOAL_WIDTH/2, GOAL_WIDTH]` as the authors write it.
fn keeper_projection(s: &[f64; 14]) -> f64 {
    if s[5] == s[10] {
        return if s[6] < s[11] {
            -GOAL_WIDTH / 2.0
        } else {
            GOAL_WIDTH / 2.0
        };
    }
    let grad = (s[6] - s[11]) / (s[5] - s[10]);
    let y_int = s[11] - grad * s[10];
    let pos = grad * PITCH_LENGTH / 2.0 + y_int;
    // np.clip keeps a NaN; the scaling then gives NaN. A NaN here needs a subnormal x gap; it
    // is sent to the lower bound instead, as pearl's Soccer does.
    if pos.is_nan() {
        -GOAL_WIDTH / 2.0
    } else {
        pos.clamp(-GOAL_WIDTH / 2.0, GOAL_WIDTH)
    }
}

/// The 17 features of `GoalObservationWrapper` from the simulator's unclipped state: the 14 raw
/// values, the unit vector from keeper to ball (0 when they coincide, where the authors' code
/// divides by zero) and the keeper's projection.
pub fn goal_features(env: &Soccer, _reported: &Obs) -> Obs {
    let s = env.raw_state();
    let mut f = [0.0; 17];
    f[..14].copy_from_slice(&s);
    let d = [s[10] - s[5], s[11] - s[6]];
    let n = (d[0] * d[0] + d[1] * d[1]).sqrt();
    if n > 0.0 {
        f[14] = d[0] / n;
        f[15] = d[1] / n;
    }
    f[16] = keeper_projection(&s);
    obs_from(&f)
}

/// gym-goal's `Goal-v0` as the authors' `run_goal_pdqn.py` wraps it: pearl's Soccer in its
/// `gym-goal` variant, the 17 unclipped features, both scalings.
pub fn gym_goal() -> Scaled<Soccer> {
    Scaled::with_features(Soccer::new(SoccerConfig::gym_goal()), goal_features)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goal_observation_is_scaled_and_parameters_unscaled() {
        let mut env = gym_goal();
        assert_eq!((env.obs_dim(), env.param_sizes()), (17, &[2, 1, 1][..]));
        let mut rng = Pcg32::new(5, 0);
        let mut o = [0.0f32; 17];
        env.reset(&mut rng, &mut o);
        // The player starts at x = 0: scaled −1; its velocity 0 in [−1, 1]: scaled 0.
        assert_eq!(o[0], -1.0);
        assert_eq!((o[2], o[3]), (0.0, 0.0));
        // Away from the rare clipped cases the features agree with Soccer's own observation.
        let own = env.env().observation();
        for i in 0..17 {
            let (lo, hi) = (env.obs_lo[i], env.obs_hi[i]);
            let want = (2.0 * (own[i] - lo) / (hi - lo) - 1.0) as f32;
            assert!(
                (o[i] - want).abs() < 1e-6,
                "feature {i}: {} vs {want}",
                o[i]
            );
        }
        // A shoot at parameter −1 aims at y = −7.01: the episode ends on that step.
        let out = env.step(1, &[-1.0], &mut rng, &mut o);
        assert!(out.terminated);
    }
}
