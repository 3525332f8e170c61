//! A port of Gymnasium's environment checker (`gymnasium.utils.env_checker.check_env`).
//!
//! [`check_env`] drives an environment with random actions (labels uniform, parameters uniform in
//! their bounds, and one action in ten deliberately out of bounds to exercise clipping) for a
//! given number of primitive steps, resetting whenever an episode ends, and checks that
//!
//! - every observation has the declared length, is finite and lies inside the declared bounds;
//! - every reward is finite;
//! - the same seeds give the same trajectory, bit for bit;
//! - for a stochastic domain, different environment seeds give different trajectories.

use pearl_core::env::Env;
use pearl_core::rng::Pcg32;
use pearl_core::space::{Action, ActionSpace, MAX_PARAMS, ParamKind, StateSpace};

/// What the checker found wrong.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum CheckError {
    /// An observation had the wrong length.
    ObsLength {
        /// Primitive step (0 = the reset).
        step: u32,
        /// Its length.
        got: usize,
        /// The declared length.
        expected: usize,
    },
    /// An observation value was NaN or infinite.
    ObsNonFinite {
        /// Primitive step (0 = the reset).
        step: u32,
        /// The variable.
        index: usize,
    },
    /// An observation value lay outside its declared bounds.
    ObsOutOfBounds {
        /// Primitive step (0 = the reset).
        step: u32,
        /// The variable.
        index: usize,
        /// The value.
        value: f64,
    },
    /// A reward was NaN or infinite.
    RewardNonFinite {
        /// Primitive step.
        step: u32,
    },
    /// The same seeds gave two different trajectories.
    NotDeterministic,
    /// A stochastic domain gave the same trajectory for different environment seeds.
    SeedIgnored,
}

impl core::fmt::Display for CheckError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CheckError::ObsLength {
                step,
                got,
                expected,
            } => {
                write!(
                    f,
                    "step {step}: observation has {got} values, the space declares {expected}"
                )
            }
            CheckError::ObsNonFinite { step, index } => {
                write!(
                    f,
                    "step {step}: observation value {index} is NaN or infinite"
                )
            }
            CheckError::ObsOutOfBounds { step, index, value } => {
                write!(
                    f,
                    "step {step}: observation value {index} = {value} is outside its bounds"
                )
            }
            CheckError::RewardNonFinite { step } => write!(f, "step {step}: reward is not finite"),
            CheckError::NotDeterministic => write!(f, "the same seeds gave different trajectories"),
            CheckError::SeedIgnored => {
                write!(f, "different environment seeds gave the same trajectory")
            }
        }
    }
}

impl core::error::Error for CheckError {}

/// What a successful check saw.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CheckReport {
    /// Primitive steps taken (per run).
    pub steps: u32,
    /// Episodes started (per run).
    pub episodes: u32,
    /// Episodes that ended with `info.success`.
    pub successes: u32,
    /// Episodes that ended by `terminated`.
    pub terminated: u32,
    /// Episodes that ended by `truncated`.
    pub truncated: u32,
    /// A hash of the whole trajectory (observations, rewards, flags).
    pub trajectory_hash: u64,
}

/// A random action: label uniform, parameters uniform in bounds (integers uniform over the
/// integers); with probability 0.1 the parameters are pushed outside the bounds instead, to
/// exercise the environment's clipping.
pub fn random_action(space: &ActionSpace, rng: &mut Pcg32) -> Action {
    let label = rng.below(space.len() as u32) as u8;
    let mut action = Action::new(label);
    let outside = rng.bernoulli(0.1);
    if let Some(spec) = space.get(label) {
        for (i, p) in spec.params.iter().enumerate().take(MAX_PARAMS) {
            let width = p.high - p.low;
            action.params[i] = if outside {
                if rng.bernoulli(0.5) {
                    p.high + 1.0 + width
                } else {
                    p.low - 1.0 - width
                }
            } else {
                match p.kind {
                    ParamKind::Real => rng.uniform(p.low, p.high),
                    ParamKind::Integer => {
                        let lo = pearl_core::math::ceil(p.low);
                        let n = (pearl_core::math::floor(p.high) - lo + 1.0).max(1.0);
                        lo + f64::from(rng.below(n as u32))
                    }
                }
            };
        }
    }
    action
}

fn check_obs(space: &StateSpace, obs: &[f64], step: u32) -> Result<(), CheckError> {
    if obs.len() != space.len() {
        return Err(CheckError::ObsLength {
            step,
            got: obs.len(),
            expected: space.len(),
        });
    }
    for (index, (&x, v)) in obs.iter().zip(space.vars()).enumerate() {
        if !x.is_finite() {
            return Err(CheckError::ObsNonFinite { step, index });
        }
        if x < v.low || x > v.high {
            return Err(CheckError::ObsOutOfBounds {
                step,
                index,
                value: x,
            });
        }
    }
    Ok(())
}

fn mix(h: &mut u64, x: u64) {
    *h = pearl_core::rng::splitmix64(*h ^ x);
}

/// One checked run of `steps` primitive steps with the given seeds.
///
/// # Errors
/// The first [`CheckError`] seen.
pub fn run_checked<E: Env>(
    env: &mut E,
    env_seed: u64,
    action_seed: u64,
    steps: u32,
) -> Result<CheckReport, CheckError> {
    let mut env_rng = Pcg32::new(env_seed, 11);
    let mut act_rng = Pcg32::new(action_seed, 12);
    let space = env.observation_space().clone();
    let actions = env.action_space().clone();
    let mut report = CheckReport {
        steps: 0,
        episodes: 1,
        successes: 0,
        terminated: 0,
        truncated: 0,
        trajectory_hash: 0,
    };
    let mut h = 0u64;
    let obs = env.reset(&mut env_rng);
    check_obs(&space, &obs, 0)?;
    for &x in obs.iter() {
        mix(&mut h, x.to_bits());
    }
    for step in 1..=steps {
        let a = random_action(&actions, &mut act_rng);
        let out = env.step(&a, &mut env_rng);
        check_obs(&space, &out.obs, step)?;
        if !out.reward.is_finite() {
            return Err(CheckError::RewardNonFinite { step });
        }
        for &x in out.obs.iter() {
            mix(&mut h, x.to_bits());
        }
        mix(&mut h, out.reward.to_bits());
        mix(
            &mut h,
            u64::from(out.terminated)
                | u64::from(out.truncated) << 1
                | u64::from(out.info.success) << 2,
        );
        report.steps = step;
        if out.done() {
            report.successes += u32::from(out.info.success);
            report.terminated += u32::from(out.terminated);
            report.truncated += u32::from(out.truncated && !out.terminated);
            if step < steps {
                report.episodes += 1;
                let obs = env.reset(&mut env_rng);
                check_obs(&space, &obs, step)?;
                for &x in obs.iter() {
                    mix(&mut h, x.to_bits());
                }
            }
        }
    }
    report.trajectory_hash = h;
    Ok(report)
}

/// The whole check: two runs with the same seeds must agree; if `stochastic`, a run with another
/// environment seed must differ.
///
/// # Errors
/// The first [`CheckError`] seen.
pub fn check_env<E: Env>(
    env: &mut E,
    seed: u64,
    steps: u32,
    stochastic: bool,
) -> Result<CheckReport, CheckError> {
    let a = run_checked(env, seed, seed, steps)?;
    let b = run_checked(env, seed, seed, steps)?;
    if a != b {
        return Err(CheckError::NotDeterministic);
    }
    if stochastic {
        let c = run_checked(env, seed.wrapping_add(1), seed, steps)?;
        if c.trajectory_hash == a.trajectory_hash {
            return Err(CheckError::SeedIgnored);
        }
    }
    Ok(a)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pearl_core::env::{Info, StartError, Step};
    use pearl_core::space::{ActionSpec, Obs, Param, Var, obs_from};

    /// A 1-D random walk; `flaw` injects one defect.
    struct Walk {
        x: f64,
        t: u32,
        runs: u32,
        flaw: u8,
        obs_space: StateSpace,
        act_space: ActionSpace,
    }

    impl Walk {
        fn new(flaw: u8) -> Self {
            Walk {
                x: 0.0,
                t: 0,
                runs: 0,
                flaw,
                obs_space: StateSpace::new(&[Var::continuous(-1.0, 1.0)]).unwrap(),
                act_space: ActionSpace::new(&[ActionSpec::new(&[Param::real(-0.1, 0.1)]).unwrap()])
                    .unwrap(),
            }
        }
    }

    impl Env for Walk {
        fn id(&self) -> &'static str {
            "Walk-v0"
        }
        fn observation_space(&self) -> &StateSpace {
            &self.obs_space
        }
        fn action_space(&self) -> &ActionSpace {
            &self.act_space
        }
        fn reset(&mut self, rng: &mut Pcg32) -> Obs {
            self.runs += 1;
            self.t = 0;
            self.x = if self.flaw == 3 {
                0.0
            } else {
                rng.uniform(-0.5, 0.5)
            };
            if self.flaw == 2 {
                self.x += f64::from(self.runs) * 1e-9;
            }
            obs_from(&[self.x])
        }
        fn reset_from(&mut self, start: &[f64], _rng: &mut Pcg32) -> Result<Obs, StartError> {
            self.x = *start.first().ok_or(StartError::WrongLength {
                expected: 1,
                got: 0,
            })?;
            Ok(obs_from(&[self.x]))
        }
        fn step(&mut self, a: &Action, _rng: &mut Pcg32) -> Step {
            let a = self.act_space.clip(a).unwrap();
            self.t += 1;
            self.x = (self.x + a.params[0]).clamp(-1.0, 1.0);
            let obs = match self.flaw {
                1 if self.t == 7 => obs_from(&[f64::NAN]),
                4 if self.t == 5 => obs_from(&[2.0]),
                _ => obs_from(&[self.x]),
            };
            Step {
                obs,
                reward: -1.0,
                terminated: false,
                truncated: self.t >= 20,
                info: Info::default(),
            }
        }
    }

    #[test]
    fn a_sound_env_passes() {
        let r = check_env(&mut Walk::new(0), 7, 500, true).unwrap();
        assert_eq!(r.steps, 500);
        assert_eq!(r.episodes, 25);
        assert_eq!(r.truncated, 25);
    }

    #[test]
    fn each_defect_is_caught() {
        assert_eq!(
            check_env(&mut Walk::new(1), 7, 100, true),
            Err(CheckError::ObsNonFinite { step: 7, index: 0 })
        );
        assert_eq!(
            check_env(&mut Walk::new(2), 7, 100, true),
            Err(CheckError::NotDeterministic)
        );
        assert_eq!(
            check_env(&mut Walk::new(3), 7, 100, true),
            Err(CheckError::SeedIgnored)
        );
        assert!(matches!(
            check_env(&mut Walk::new(4), 7, 100, true),
            Err(CheckError::ObsOutOfBounds {
                step: 5,
                index: 0,
                ..
            })
        ));
    }
}
