//! The walk to a leaf, the concrete action of a leaf, and the greedy rollout shared by the
//! host's `pearl rollout` and the firmware.

use crate::agent::{to_f32, uniform_action};
use crate::apt::Sampling;
use crate::env::Env;
use crate::math::Fix;
use crate::rng::{FNV_OFFSET, Pcg32, fnv1a as fnv};
use crate::space::{Action, MAX_PARAMS, MAX_STATE_VARS, ParamKind};
use crate::stats::state_key;
#[cfg(feature = "policy-rff")]
use crate::svm::MAX_RFF;
use crate::tree::MAX_AXIS_VARS;

use super::Policy;
use super::arith::{Arith, Num};
use super::format::NodeView;

impl Policy<'_> {
    /// The leaf (node index) of observation `obs` under arithmetic `arith`.
    ///
    /// As [`crate::tree::SpaCat::lookup`] on the agent's path: each value is rounded to `f32`
    /// (or converted to [`Fix`]), clamped to its variable's bounds (NaN to the lower bound, a
    /// missing value reads as the lower bound), then the tree is walked from the root.
    pub fn leaf_of(&self, obs: &[f64], arith: Arith) -> usize {
        match arith {
            Arith::F32 => self.walk::<f32, f64>(obs),
            Arith::Fixed => self.walk::<Fix, f64>(obs),
        }
    }

    /// [`Policy::leaf_of`] for an observation given in `f32` (a device's sensors), without any
    /// `f64` arithmetic. Under [`Arith::F32`] it is exactly `leaf_of` of the same values as
    /// `f64` (`leaf_of_f32(&[x as f32, …]) == leaf_of(&[x, …])` for every `x`); under
    /// [`Arith::Fixed`] each value is converted to Q16.16 from its `f32` (module
    /// documentation, "Observations in `f32`").
    pub fn leaf_of_f32(&self, obs: &[f32], arith: Arith) -> usize {
        match arith {
            Arith::F32 => self.walk::<f32, f32>(obs),
            Arith::Fixed => self.walk::<Fix, f32>(obs),
        }
    }

    fn walk<T: Num, O: Obs>(&self, obs: &[O]) -> usize {
        let mut x = [T::ZERO; MAX_STATE_VARS];
        for (v, (xv, var)) in x.iter_mut().zip(self.vars.iter()).enumerate() {
            if v >= self.n_vars() {
                break;
            }
            let lo = T::of_blob(var.lo);
            let hi = T::of_blob(var.hi);
            *xv = match obs.get(v) {
                Some(&o) => T::clamp(o.to::<T>(), lo, hi),
                None => lo,
            };
        }
        let mut id = 0usize;
        // At most depth + 1 nodes are visited; the bound only guards the unreachable.
        for _ in 0..=self.depth {
            let next = match self.node_raw(id) {
                Some(NodeView::Axis {
                    n,
                    first_child,
                    first_split,
                }) => {
                    let mut c = 0usize;
                    for i in 0..u32::from(n).min(MAX_AXIS_VARS as u32) {
                        let (var, t) = self.split(first_split.wrapping_add(i));
                        let xv = x.get(usize::from(var)).copied().unwrap_or(T::ZERO);
                        if xv >= T::of_blob(t) {
                            c |= 1 << i;
                        }
                    }
                    usize::from(first_child) + c
                }
                Some(NodeView::Classifier {
                    n,
                    first_child,
                    index,
                }) => {
                    let c = self.predict::<T>(index, &x);
                    usize::from(first_child) + c.min(usize::from(n).saturating_sub(1))
                }
                #[cfg(feature = "policy-rff")]
                Some(NodeView::Rff {
                    n,
                    first_child,
                    index,
                }) => {
                    let c = self.predict_rff::<T>(index, &x);
                    usize::from(first_child) + c.min(usize::from(n).saturating_sub(1))
                }
                _ => break,
            };
            if next <= id || next >= self.nodes.len {
                break;
            }
            id = next;
        }
        id
    }

    /// [`crate::svm::LinearClassifier::predict`] on the compact record, in `T`: features
    /// `(s[var_j] − offset_j)·scale_j`, scores `b_c + Σ_j w_cj·x_j` summed in `j` order, the
    /// first strict maximum.
    fn predict<T: Num>(&self, index: u32, s: &[T; MAX_STATE_VARS]) -> usize {
        let (nf, nc, v0, c0) = self.classifier_rec(index);
        let x = self.normalised::<T>(nf, v0, c0, s);
        let w0 = c0.wrapping_add(2 * u32::from(nf));
        let b0 = w0.wrapping_add(u32::from(nc) * u32::from(nf));
        self.best_class(nc, w0, b0, &x[..usize::from(nf).min(MAX_STATE_VARS)])
    }

    /// The normalised features `(s[var_j] − offset_j)·scale_j`, `j < nf`, of a classifier whose
    /// variables start at `v0` in `cvars` and whose offsets and scales start at `c0` in
    /// `cvalues` (the layout shared by linear and RFF records).
    fn normalised<T: Num>(
        &self,
        nf: u8,
        v0: u32,
        c0: u32,
        s: &[T; MAX_STATE_VARS],
    ) -> [T; MAX_STATE_VARS] {
        let nf32 = u32::from(nf);
        let mut x = [T::ZERO; MAX_STATE_VARS];
        for (j, xj) in x.iter_mut().enumerate().take(usize::from(nf)) {
            let v = s
                .get(self.cvar(v0.wrapping_add(j as u32)))
                .copied()
                .unwrap_or(T::ZERO);
            let off = T::of_blob(self.cvalue(c0.wrapping_add(j as u32)));
            let scale = T::of_blob(self.cvalue(c0.wrapping_add(nf32).wrapping_add(j as u32)));
            *xj = T::times(T::minus(v, off), scale);
        }
        x
    }

    /// The first strict maximum over classes `c < nc` of `b_c + Σ_j w_cj·f_j` (summed in `j`
    /// order), with the weights row-major from `w0` (`f.len()` per class) and the biases from
    /// `b0` in `cvalues`.
    fn best_class<T: Num>(&self, nc: u8, w0: u32, b0: u32, f: &[T]) -> usize {
        let width = f.len() as u32;
        let mut best = 0usize;
        let mut best_score = T::LOWEST;
        for c in 0..u32::from(nc) {
            let mut score = T::of_blob(self.cvalue(b0.wrapping_add(c)));
            for (j, &fj) in f.iter().enumerate() {
                let w = T::of_blob(
                    self.cvalue(
                        w0.wrapping_add(c.wrapping_mul(width))
                            .wrapping_add(j as u32),
                    ),
                );
                score = T::plus(score, T::times(w, fj));
            }
            if score > best_score {
                best_score = score;
                best = c as usize;
            }
        }
        best
    }

    /// [`crate::svm::RffClassifier::predict`] on the compact record, in `T`: features
    /// `x_j = (s[var_j] − offset_j)·scale_j`, random features
    /// `z_k = amplitude · cos(phase_k + Σ_j projection_kj·x_j)` (sums in index order), scores
    /// `b_c + Σ_k w_ck·z_k`, the first strict maximum.
    #[cfg(feature = "policy-rff")]
    fn predict_rff<T: Num>(&self, index: u32, s: &[T; MAX_STATE_VARS]) -> usize {
        let (nf, d, nc, v0, c0) = self.rff_rec(index);
        let (nf32, d32) = (u32::from(nf), u32::from(d));
        let x = self.normalised::<T>(nf, v0, c0, s);
        let proj0 = c0.wrapping_add(2 * nf32);
        let phase0 = proj0.wrapping_add(d32.wrapping_mul(nf32));
        let amp_at = phase0.wrapping_add(d32);
        let amp = T::of_blob(self.cvalue(amp_at));
        let w0 = amp_at.wrapping_add(1);
        let b0 = w0.wrapping_add(u32::from(nc).wrapping_mul(d32));
        let mut z = [T::ZERO; MAX_RFF];
        for (k, zk) in z.iter_mut().enumerate().take(usize::from(d)) {
            let k = k as u32;
            let mut arg = T::of_blob(self.cvalue(phase0.wrapping_add(k)));
            for (j, &xj) in x.iter().enumerate().take(usize::from(nf)) {
                let w = T::of_blob(
                    self.cvalue(
                        proj0
                            .wrapping_add(k.wrapping_mul(nf32))
                            .wrapping_add(j as u32),
                    ),
                );
                arg = T::plus(arg, T::times(w, xj));
            }
            *zk = T::times(amp, T::cos(arg));
        }
        self.best_class(nc, w0, b0, &z[..usize::from(d).min(MAX_RFF)])
    }

    /// The concrete action for `obs`: the midpoint of its leaf's greedy abstract action (reals
    /// `(lo + hi)/2`, integers the lower middle integer), in `f32` arithmetic. Deterministic.
    pub fn act(&self, obs: &[f64]) -> Action {
        self.act_with(obs, Arith::F32, Sampling::Midpoint, None)
    }

    /// [`Policy::act`] for an observation given in `f32`, without any `f64` arithmetic on the
    /// way to the leaf: the same action as `act` of the same values as `f64`, bit for bit.
    pub fn act_f32(&self, obs: &[f32]) -> Action {
        self.act_with_f32(obs, Arith::F32, Sampling::Midpoint, None)
    }

    /// The concrete action for `obs` under `arith` and `sampling`: [`Sampling::Midpoint`] as
    /// [`Policy::act`]; [`Sampling::Uniform`] draws from `rng` exactly as
    /// [`crate::apt::AptForest::sample`] does (reals uniform in `[lo, hi)`, integers uniform over
    /// the box's integers; without an `rng` the midpoint is used).
    pub fn act_with(
        &self,
        obs: &[f64],
        arith: Arith,
        sampling: Sampling,
        rng: Option<&mut Pcg32>,
    ) -> Action {
        let leaf = self.leaf_of(obs, arith);
        self.leaf_action_with(leaf, arith, sampling, rng)
    }

    /// [`Policy::act_with`] for an observation given in `f32` (the leaf by
    /// [`Policy::leaf_of_f32`]; the action drawn from the leaf's box exactly as `act_with`).
    /// Under [`Arith::F32`] the action equals `act_with` of the same values as `f64`, bit for
    /// bit; under [`Arith::Fixed`] it can differ only where the Q16.16 conversion of an
    /// observation does (module documentation, "Observations in `f32`").
    pub fn act_with_f32(
        &self,
        obs: &[f32],
        arith: Arith,
        sampling: Sampling,
        rng: Option<&mut Pcg32>,
    ) -> Action {
        let leaf = self.leaf_of_f32(obs, arith);
        self.leaf_action_with(leaf, arith, sampling, rng)
    }

    fn leaf_action_with(
        &self,
        leaf: usize,
        arith: Arith,
        sampling: Sampling,
        rng: Option<&mut Pcg32>,
    ) -> Action {
        match arith {
            Arith::F32 => self.leaf_concrete::<f32>(leaf, sampling, rng),
            Arith::Fixed => self.leaf_concrete::<Fix>(leaf, sampling, rng),
        }
    }

    fn leaf_concrete<T: Num>(
        &self,
        leaf: usize,
        sampling: Sampling,
        mut rng: Option<&mut Pcg32>,
    ) -> Action {
        let Some(b) = self.leaf_action(leaf) else {
            return Action::new(0);
        };
        let mut out = Action::new(b.label);
        for j in 0..usize::from(b.n).min(MAX_PARAMS) {
            let lo = T::of_blob(b.lo[j]);
            let hi = T::of_blob(b.hi[j]);
            let integer = self.param(b.label, j).kind == ParamKind::Integer;
            out.params[j] = match (integer, rng.as_deref_mut()) {
                (true, r) => {
                    let (first, last) = T::integers(lo, hi, b.closed[j]);
                    match (sampling, r) {
                        (Sampling::Uniform, Some(r)) => {
                            let count = last
                                .saturating_sub(first)
                                .saturating_add(1)
                                .clamp(1, 1 << 31);
                            (first + i64::from(r.below(count as u32))) as f64
                        }
                        _ => first.saturating_add(last).div_euclid(2) as f64,
                    }
                }
                (false, Some(r)) if sampling == Sampling::Uniform => T::uniform(lo, hi, r),
                (false, _) => T::midpoint(lo, hi),
            };
        }
        out
    }
}

/// What [`rollout`] measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct RolloutReport {
    /// Episodes run.
    pub episodes: u32,
    /// Episodes that reached the goal.
    pub successes: u32,
    /// Primitive steps over all episodes.
    pub steps: u64,
    /// FNV-1a (64-bit) over every action taken: its label byte, then the little-endian `f64`
    /// bits of each of the label's parameters.
    pub checksum: u64,
}

impl core::fmt::Display for RolloutReport {
    /// The one-line form the host and the firmware both print, e.g.
    /// `episodes=100 successes=87 success_rate=0.870 steps=20512 checksum=0123456789abcdef`
    /// (the rate is rounded down to 3 decimals with integer arithmetic).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let permille = u64::from(self.successes) * 1000 / u64::from(self.episodes.max(1));
        write!(
            f,
            "episodes={} successes={} success_rate={}.{:03} steps={} checksum={:016x}",
            self.episodes,
            self.successes,
            permille / 1000,
            permille % 1000,
            self.steps,
            self.checksum
        )
    }
}

/// Folds one action into a [`RolloutReport::checksum`]: the label, then the first `n_params`
/// parameters' `f64` bits.
pub fn checksum_action(h: u64, action: &Action, n_params: usize) -> u64 {
    let mut h = fnv(h, &[action.label]);
    for p in action.params.iter().take(n_params) {
        h = fnv(h, &p.to_bits().to_le_bytes());
    }
    h
}

/// Runs `episodes` greedy episodes of `policy` in `env` and reports successes and the action
/// checksum — the single code path of the host's `pearl rollout` and of the firmware.
///
/// Streams as the agent's greedy evaluation ([`crate::agent::Streams`]): the environment draws
/// from `Pcg32::from_seed_stream(seed, 4)`, parameter draws (uniform sampling) from stream 3.
/// Each step acts with [`Policy::act_with`] under `arith` and the blob's sampling rule; an
/// episode ends when the environment says done or after [`Policy::horizon`] steps (the agent's
/// greedy episode re-decides every step while the abstract state is unchanged too, and with a
/// per-leaf fixed greedy action that is the same thing). An episode succeeds if any step reports
/// success.
///
/// With [`Policy::stuck_escape`] (format version 4), the step after one that left the
/// observation's [`crate::stats::state_key`] unchanged (and did not end the episode) is a
/// uniformly random primitive action ([`crate::agent::uniform_action`] over the environment's
/// action space, drawn from the parameter stream) instead of the policy's: the behaviour of the
/// learner's greedy episode under [`crate::agent::AgentConfig::stuck_escape`] (the draws are
/// not the learner's: its evaluation also draws its greedy ties from that stream).
pub fn rollout<E: Env>(
    policy: &Policy<'_>,
    env: &mut E,
    episodes: u32,
    seed: u64,
    arith: Arith,
) -> RolloutReport {
    rollout_traced(policy, env, episodes, seed, arith, |_| {})
}

/// One primitive step of a rollout, as [`rollout_traced`] reports it.
#[derive(Clone, Copy, Debug)]
pub struct RolloutStep<'s> {
    /// The episode, from 0.
    pub episode: u32,
    /// The step within the episode, from 0.
    pub step: u32,
    /// The observation the action was chosen in.
    pub obs: &'s [f64],
    /// The step was the stuck escape's uniformly random action ([`Policy::stuck_escape`]), not
    /// the policy's.
    pub escape: bool,
    /// The action taken.
    pub action: &'s Action,
    /// The step's reward.
    pub reward: f64,
    /// The step reported success.
    pub success: bool,
    /// The step ended the episode (by the task or the environment's horizon; a rollout also
    /// ends its episode after [`Policy::horizon`] steps).
    pub done: bool,
}

/// [`rollout`], calling `on_step` after every primitive step with what the step was: the
/// trace of a rollout (`pearl rollout --trace`). The report is [`rollout`]'s, to the bit.
pub fn rollout_traced<E: Env>(
    policy: &Policy<'_>,
    env: &mut E,
    episodes: u32,
    seed: u64,
    arith: Arith,
    on_step: impl FnMut(&RolloutStep<'_>),
) -> RolloutReport {
    rollout_by(
        policy,
        env,
        episodes,
        seed,
        |obs, sampling, rng| policy.act_with(obs, arith, sampling, Some(rng)),
        on_step,
    )
}

/// [`rollout`] as a device whose observations are `f32` runs it: each step's observation is
/// rounded to `f32` (as a sensor reading would arrive) and the action comes from
/// [`Policy::act_with_f32`]. Under [`Arith::F32`] the report equals [`rollout`]'s; under
/// [`Arith::Fixed`] it equals it unless some observation's Q16.16 conversion differs and that
/// changes a decision (module documentation, "Observations in `f32`").
pub fn rollout_f32<E: Env>(
    policy: &Policy<'_>,
    env: &mut E,
    episodes: u32,
    seed: u64,
    arith: Arith,
) -> RolloutReport {
    rollout_by(
        policy,
        env,
        episodes,
        seed,
        |obs, sampling, rng| {
            let (o, n) = to_f32(obs);
            policy.act_with_f32(o.get(..n).unwrap_or_default(), arith, sampling, Some(rng))
        },
        |_| {},
    )
}

/// The episode loop of [`rollout`], [`rollout_traced`] and [`rollout_f32`], `act` choosing each
/// step's action, `on_step` told of each step.
fn rollout_by<E: Env>(
    policy: &Policy<'_>,
    env: &mut E,
    episodes: u32,
    seed: u64,
    mut act: impl FnMut(&[f64], Sampling, &mut Pcg32) -> Action,
    mut on_step: impl FnMut(&RolloutStep<'_>),
) -> RolloutReport {
    let mut env_rng = Pcg32::from_seed_stream(seed, 4);
    let mut policy_rng = Pcg32::from_seed_stream(seed, 3);
    let mut out = RolloutReport {
        episodes,
        checksum: FNV_OFFSET,
        ..RolloutReport::default()
    };
    let sampling = policy.sampling();
    let escape = policy.stuck_escape();
    for episode in 0..episodes {
        let mut obs = env.reset(&mut env_rng);
        let mut success = false;
        // The last step left the observation unchanged (Policy::stuck_escape).
        let mut stuck = false;
        for t in 0..policy.horizon() {
            let action = if stuck {
                uniform_action(env.action_space(), &mut policy_rng)
            } else {
                act(&obs, sampling, &mut policy_rng)
            };
            out.checksum = checksum_action(out.checksum, &action, policy.n_params(action.label));
            let step = env.step(&action, &mut env_rng);
            out.steps += 1;
            success |= step.info.success;
            let done = step.done();
            on_step(&RolloutStep {
                episode,
                step: t,
                obs: &obs,
                escape: stuck,
                action: &action,
                reward: step.reward,
                success: step.info.success,
                done: done || t + 1 == policy.horizon(),
            });
            stuck = escape && !done && obs_key(&obs) == obs_key(&step.obs);
            obs = step.obs;
            if done {
                break;
            }
        }
        out.successes += u32::from(success);
    }
    out
}

/// The [`state_key`] of an observation's `f32` values (the learner's stuck test compares the
/// keys of its `f32` states).
fn obs_key(obs: &[f64]) -> u64 {
    let (s, n) = to_f32(obs);
    state_key(s.get(..n).unwrap_or_default())
}

/// An observation value's type: `f64` (host, simulated environments) or `f32` (a device).
pub(super) trait Obs: Copy {
    /// The value in the walk's arithmetic `T`.
    fn to<T: Num>(self) -> T;
}

impl Obs for f64 {
    #[inline]
    fn to<T: Num>(self) -> T {
        T::of_obs(self)
    }
}

impl Obs for f32 {
    #[inline]
    fn to<T: Num>(self) -> T {
        T::of_obs32(self)
    }
}
