//! One trial of learning on the host, and the arenas it owns.
//!
//! pearl-core borrows every arena; [`OwnedStorage`] (pearl-core's, feature `alloc`, re-exported
//! here) holds them as `Vec`s of the lengths pearl-core's [`StorageSizes`] gives for a
//! configuration and a [`Capacity`], lent to the [`Agent`] for the length of a trial.

use envs::any::{AnyEnv, Domain};
use pearl_core::agent::{Agent, AgentConfig, AgentError, EnvFault, Event};
use pearl_core::apt::AptNode;
use pearl_core::math::Value;
use pearl_core::stats::{Sample, Welford};

pub use pearl_core::agent::{Capacity, OwnedStorage, StorageSizes};

/// Bytes one APT slot takes: the node, its Q value and snapshot, its TD statistics.
pub const BYTES_PER_APT_NODE: usize = core::mem::size_of::<AptNode>()
    + 2 * core::mem::size_of::<f32>()
    + core::mem::size_of::<Welford>();

/// Bytes one slot of a state's reservoir takes (flexible refinement): the pooled sample in
/// every reservoir; the split's working rows, values, labels, clusterer, dendrogram, SVM
/// scratch and features are per reservoir slot but allocated once and not counted here.
pub const BYTES_PER_SAMPLE: usize = core::mem::size_of::<Sample>();

/// Abstract states that can hold a reservoir in one interval for `nodes` SPA-CAT nodes (as
/// [`crate::trial::capacity`] sizes it).
pub fn sample_states(nodes: usize) -> usize {
    nodes.min(2_048)
}

/// The learner-side facts of a domain that are not hyperparameters (docs/algorithm.md §5): the
/// initial split rounds and the initial action bisections.
pub fn initial_abstraction(domain: Domain) -> (&'static [&'static [usize]], u8) {
    match domain {
        Domain::Office => (&[&[0, 1], &[2, 3]], 0),
        Domain::Transport => (&[&[0, 1, 2, 3], &[3]], 0),
        Domain::Pinball => (&[&[0, 1, 2, 3]], 0),
        Domain::Soccer => (&[&[0, 1, 2, 3, 4, 10, 11, 12, 13]], 3),
    }
}

/// Runs `episodes` training episodes of trial `seed`, calling `on_event` as [`Agent::run`]
/// does, then `on_end` with the trained agent; returns what `on_end` returns.
///
/// # Errors
/// [`RunError::Agent`] when the arenas are too small for the initial abstraction;
/// [`RunError::Env`] when the environment returned a NaN or infinite reward or observation
/// (under `NonFinite::Error`).
pub fn run_agent<V: Value, R>(
    env: &mut AnyEnv,
    cfg: AgentConfig,
    cap: &Capacity,
    seed: u64,
    episodes: u32,
    mut on_event: impl FnMut(Event, &Agent<'_, V>),
    on_end: impl FnOnce(&Agent<'_, V>) -> R,
) -> Result<R, RunError> {
    let domain = env.domain();
    let mut storage = OwnedStorage::<V>::new(&StorageSizes::new(&cfg, cap));
    let (split, bisections) = initial_abstraction(domain);
    let (mut agent, mut streams) =
        Agent::new_trial(cfg, env, storage.lend(), split, bisections, seed)
            .map_err(RunError::Agent)?;
    agent
        .run(env, &mut streams, episodes, |e, a| on_event(e, a))
        .map_err(RunError::Env)?;
    Ok(on_end(&agent))
}

/// Why [`run_agent`] stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RunError {
    /// The agent could not be built.
    Agent(AgentError),
    /// The environment returned a non-finite value.
    Env(EnvFault),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Agent(e) => write!(f, "{e}"),
            RunError::Env(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Variant;
    use crate::presets::{Family, find};

    #[test]
    fn owned_storage_lends_the_sizes_it_was_given() {
        let preset = find(Family::Reference, Domain::Office, Variant::Flexible).unwrap();
        let cfg = preset.resolve(&[]).unwrap();
        let z = crate::trial::storage_sizes(&cfg);
        assert!(z.interval_states > 0 && z.memo_frozen == z.memo && z.flex_rows > 0);
        let mut owned = OwnedStorage::<f32>::new(&z);
        assert_eq!(owned.sizes(), &z);
        let st = owned.lend();
        let got = StorageSizes {
            nodes: st.abstraction.nodes.len(),
            classifiers: st.abstraction.classifiers.len(),
            actions: st.abstraction.actions.len(),
            q: st.abstraction.q.len(),
            snapshot: st.snapshot.len(),
            traces: st.traces.len(),
            pair_stats: st.pair_stats.len(),
            leaf_stats: st.leaf_stats.len(),
            samples: st.samples.len(),
            sample_refs: st.sample_refs.len(),
            samples_per_state: st.samples_per_state,
            memo: st.memo.len(),
            memo_frozen: st.memo_frozen.len(),
            interval_states: st.interval_states.len(),
            state_candidates: st.state_candidates.len(),
            action_candidates: st.action_candidates.len(),
            flex_rows: st.flex.rows.len(),
            flex_values: st.flex.values.len(),
            flex_labels: st.flex.labels.len(),
            flex_cluster: st.flex.cluster.len(),
            flex_steps: st.flex.steps.len(),
            flex_svm: st.flex.svm.len(),
            flex_features: st.flex.features.len(),
            rff: st.abstraction.rff.len(),
            visits: st.visits.len(),
            q_average: st.q_average.len(),
            q_guard: st.q_guard.len(),
        };
        assert_eq!(got, z);
    }
}
