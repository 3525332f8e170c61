//! The learned model of a trial, complete: the SPA-CAT nodes, the classifiers of flexible
//! splits, every APT node and every Q value, with the spaces — a postcard file
//! (`trial_<k>/model.bin`) that `pearl tree` draws and other tools can read.
//!
//! Unlike the deployable policy (`policy.bin`, [`crate::export`]), nothing is dropped: internal
//! APT nodes, the APTs of split states and their Q values are all there, indexed as in the
//! learner's arenas (`NodeId`, `ActionId`).
//!
//! # Format versions
//!
//! - Version 8 (written for a trial with `plus.guard_episodes` and `plus.guard_pool`): version
//!   7's layout with, after the incumbent flag, the incumbent's validation record
//!   ([`AgentState::guard_record`], the postcard form of [`pearl_core::agent::GuardRecord`]:
//!   two `u32` varints, successes then episodes).
//! - Version 7 (written for a trial with `plus.guard_episodes`): version 6's layout with, after
//!   the success flag, the incumbent greedy policy's values ([`ModelDump::q_guard`], the
//!   postcard form of `Vec<f32>`) and whether there is an incumbent yet
//!   ([`AgentState::guard_set`], a postcard `bool`).
//! - Version 6 (written for a trial with `plus.greedy_average` or `plus.refine_after_success`):
//!   version 5's layout with, after the update counts (empty when the trial does not count
//!   updates), the pairs' Q averages ([`ModelDump::q_average`], the postcard form of
//!   `Vec<f32>`, empty without `plus.greedy_average`) and whether a training episode has
//!   succeeded ([`AgentState::succeeded`], a postcard `bool`, which the serde form of
//!   [`AgentState`] leaves out).
//! - Version 5 (written for a trial with `plus.alpha_visits`, `plus.explore_visits` or `plus.bootstrap_bonus`):
//!   version 4's layout with the pairs' update counts ([`ModelDump::visits`], the postcard
//!   form of `Vec<u32>`) between the RFF section and the trailer. Every other trial is still written as version 4, byte
//!   for byte as before.
//! - Version 4 (written): version 3's layout, the RFF section always present (empty without RFF
//!   splits), then a CRC-32/ISO-HDLC trailer of every byte before it, little-endian
//!   ([`pearl_core::checksum`]). A damaged file (a flipped bit anywhere) is refused with a
//!   "checksum mismatch" message before anything is decoded.
//! - Version 3 (read): the postcard form of [`ModelDump`] followed by the postcard form of
//!   `Vec<RffClassifier>` (written before version 4 for a tree with RFF splits).
//! - Version 2 (read): the postcard form of [`ModelDump`] alone (written before version 4 for a
//!   tree without RFF splits).
//!
//! Versions 2 and 3 have no checksum: they are read as before, and damage that leaves them
//! well-formed is not detected (a checkpoint is still validated completely when it is restored;
//! write it again to get the checksum). In every version the file starts with [`MODEL_MAGIC`]
//! and the version as a postcard varint.
//!
//! [`ModelDump::from_bytes`] also checks, before anything walks the model, that the SPA-CAT is
//! a tree and the APTs a forest owned by its nodes ([`pearl_core::abstraction::check_structure`]: one
//! parent per node, no cycle, every node reached once, ranges in bounds, in linear time), and
//! that there is one Q value per APT node: `pearl tree`, export and resume read only models that
//! pass.
//!
//! Version 2 is also the *resumable* export (issue: "a second export kind keeps the full
//! learning state so that learning can resume"): the agent's scalars and generators
//! ([`AgentState`]), the trial's [`Streams`], the used slots of the concrete-Q memo, the arena
//! sizes and a fingerprint of the configuration. [`ModelDump::restore`] rebuilds the agent on
//! fresh [`OwnedStorage`]; resuming is exact when the model was saved at a refinement boundary
//! (see [`pearl_core::agent::Agent::restore`] and [`crate::trial::resume_trial`]).

use pearl_core::agent::{Agent, AgentState, Streams, UsedCounts};
use pearl_core::apt::AptNode;
use pearl_core::checksum::TrailerError;
use pearl_core::env::Env;
use pearl_core::space::{ActionSpace, StateSpace};
use pearl_core::stats::MemoSlot;
use pearl_core::svm::{LinearClassifier, RffClassifier};
use pearl_core::tree::Node;
use serde::{Deserialize, Serialize};

use crate::config::Config;
use crate::error::HostError;
use crate::learner::{OwnedStorage, StorageSizes};

/// The first bytes of a model file.
pub const MODEL_MAGIC: [u8; 4] = *b"PRLM";
/// The model format version written (4: the RFF section always, then the CRC-32 trailer).
pub const MODEL_VERSION: u16 = 4;
/// The model format version with the update counts of `plus.alpha_visits`,
/// `plus.explore_visits` or `plus.bootstrap_bonus` (written only for such a trial; every other model is
/// [`MODEL_VERSION`]).
pub const MODEL_VERSION_VISITS: u16 = 5;
/// The model format version with the Q averages of `plus.greedy_average` and the success flag of
/// `plus.refine_after_success` (written only for a trial with either), after version 5's
/// update counts.
pub const MODEL_VERSION_AVERAGE: u16 = 6;
/// The model format version with the incumbent policy of `plus.guard_episodes` (written only
/// for such a trial), after version 6's sections.
pub const MODEL_VERSION_GUARD: u16 = 7;
/// The model format version with the incumbent's validation record of `plus.guard_pool`
/// (written only for such a trial), after version 7's sections.
pub const MODEL_VERSION_GUARD_POOL: u16 = 8;
/// The older model format version with a trailing section of RFF classifiers and no checksum
/// (still read).
pub const MODEL_VERSION_RFF: u16 = 3;
/// The older model format version without RFF section or checksum (still read).
pub const MODEL_VERSION_LINEAR: u16 = 2;

/// The arena sizes a model was learned in, as the model file records them (a part of
/// [`StorageSizes`], which decides them): a resumed run needs the same (they decide when
/// refinement finds an arena full, and where memo entries live).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ArenaSizes {
    /// SPA-CAT node slots.
    pub nodes: u64,
    /// Classifier slots.
    pub classifiers: u64,
    /// APT node (and Q value) slots.
    pub actions: u64,
    /// Concrete-memo slots.
    pub memo: u64,
}

impl ArenaSizes {
    /// The recorded part of `sizes`: the SPA-CAT, classifier, APT (the shorter of the APT and
    /// Q arenas, as the abstraction uses them) and memo lengths.
    pub fn of(sizes: &StorageSizes) -> Self {
        ArenaSizes {
            nodes: sizes.nodes as u64,
            classifiers: sizes.classifiers as u64,
            actions: sizes.actions.min(sizes.q) as u64,
            memo: sizes.memo as u64,
        }
    }
}

/// A trial's learned model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelDump {
    /// [`MODEL_MAGIC`].
    pub magic: [u8; 4],
    /// The format version: [`MODEL_VERSION`] for every model pearl writes now, or
    /// [`MODEL_VERSION_VISITS`] for a trial that counts updates (`plus.alpha_visits`,
    /// `plus.explore_visits` or `plus.bootstrap_bonus`), [`MODEL_VERSION_AVERAGE`] for one
    /// with `plus.greedy_average` or `plus.refine_after_success`; [`MODEL_VERSION_LINEAR`] or [`MODEL_VERSION_RFF`] for one read
    /// from an older file.
    pub version: u16,
    /// The domain's name (`office`, …).
    pub domain: String,
    /// `uniform` or `flexible`.
    pub variant: String,
    /// The trial index (seed).
    pub trial: u64,
    /// Training episodes run.
    pub episodes: u32,
    /// The state space.
    pub state_space: StateSpace,
    /// The action space.
    pub action_space: ActionSpace,
    /// SPA-CAT nodes (index = `NodeId`).
    pub nodes: Vec<Node>,
    /// Classifiers of classifier nodes.
    pub classifiers: Vec<LinearClassifier>,
    /// APT nodes of every abstract state (index = `ActionId`).
    pub apt: Vec<AptNode>,
    /// Q value per APT node.
    pub q: Vec<f32>,
    /// [`config_fingerprint`] of the trial's configuration.
    pub config_fingerprint: u64,
    /// The arena sizes.
    pub arenas: ArenaSizes,
    /// The agent's scalars and generators.
    pub agent: AgentState,
    /// The trial's random streams (training environment, evaluation).
    pub streams: Streams,
    /// The used concrete-memo slots, with their positions.
    pub memo: Vec<(u64, MemoSlot)>,
    /// The RFF classifiers of RFF nodes (index = the node's `classifier`). Not part of the
    /// serde form: [`ModelDump::to_bytes`] appends them after it (versions 3 and 4).
    #[serde(skip)]
    pub rff: Vec<RffClassifier>,
    /// The update count of every APT node (index = `ActionId`) of a trial with
    /// `plus.alpha_visits`, `plus.explore_visits` or `plus.bootstrap_bonus`, empty otherwise. Not part of the serde form:
    /// [`ModelDump::to_bytes`] appends them after the RFF section (version 5).
    #[serde(skip)]
    pub visits: Vec<u32>,
    /// The Q average of every APT node (index = `ActionId`) of a trial with
    /// `plus.greedy_average`, the values its greedy policy plays; empty otherwise. Not part of
    /// the serde form: [`ModelDump::to_bytes`] appends them after the update counts (version 6).
    #[serde(skip)]
    pub q_average: Vec<f32>,
    /// The incumbent greedy policy's value of every APT node (index = `ActionId`) of a trial
    /// with `plus.guard_episodes`, the values its greedy policy plays once
    /// [`AgentState::guard_set`]; empty otherwise. Not part of the serde form:
    /// [`ModelDump::to_bytes`] appends them after the success flag (version 7).
    #[serde(skip)]
    pub q_guard: Vec<f32>,
}

/// The postcard section at the start of `rest` and the bytes after it when the file's version
/// has the section (`present`), else an empty one and `rest` unread.
fn section<T: serde::de::DeserializeOwned + Default>(
    rest: &[u8],
    present: bool,
) -> Result<(T, &[u8]), postcard::Error> {
    if present {
        postcard::take_from_bytes(rest)
    } else {
        Ok((T::default(), rest))
    }
}

/// A fingerprint of everything in `cfg` that decides learning, i.e. all of it except the
/// number of episodes (a trial may be resumed to run longer): FNV-1a of its JSON form.
pub fn config_fingerprint(cfg: &Config) -> u64 {
    let mut c = cfg.clone();
    c.episodes = 0;
    let text = serde_json::to_string(&c).unwrap_or_default();
    pearl_core::rng::fnv1a(pearl_core::rng::FNV_OFFSET, text.as_bytes())
}

impl ModelDump {
    /// The model of trial `trial` of `cfg`, trained by `agent` on `env`, with its learning
    /// state: `streams` are the trial's generators as they are now.
    pub fn from_agent<E: Env>(
        agent: &Agent<'_, f32>,
        streams: &Streams,
        env: &E,
        cfg: &Config,
        trial: u64,
    ) -> Self {
        let abs = agent.abstraction();
        let state = agent.state();
        // The memo (most of a resumable file's size) is only needed to resume, which is only
        // possible at a refinement boundary: a model saved elsewhere (the end of a trial) goes
        // without it.
        let memo = if state.at_boundary {
            agent
                .memo_slots()
                .iter()
                .enumerate()
                .filter(|(_, m)| **m != MemoSlot::EMPTY)
                .map(|(i, m)| (i as u64, *m))
                .collect()
        } else {
            Vec::new()
        };
        let rff = abs.tree().rff_classifiers().to_vec();
        let n_apt = abs.apts().nodes().len();
        let visits = agent.visits().get(..n_apt).unwrap_or_default().to_vec();
        let q_average = agent.q_average().get(..n_apt).unwrap_or_default().to_vec();
        let q_guard = agent.q_guard().get(..n_apt).unwrap_or_default().to_vec();
        let acfg = agent.config();
        ModelDump {
            magic: MODEL_MAGIC,
            version: if acfg.guards_policy() && acfg.guard_pool {
                MODEL_VERSION_GUARD_POOL
            } else if acfg.guards_policy() {
                MODEL_VERSION_GUARD
            } else if acfg.averages_q() || acfg.refine_after_success {
                MODEL_VERSION_AVERAGE
            } else if !visits.is_empty() {
                MODEL_VERSION_VISITS
            } else {
                MODEL_VERSION
            },
            domain: cfg.domain.name().to_string(),
            variant: cfg.variant.name().to_string(),
            trial,
            episodes: agent.episodes(),
            state_space: env.observation_space().clone(),
            action_space: env.action_space().clone(),
            nodes: abs.tree().nodes().to_vec(),
            classifiers: abs.tree().classifiers().to_vec(),
            apt: abs.apts().nodes().to_vec(),
            q: abs.q_values().to_vec(),
            config_fingerprint: config_fingerprint(cfg),
            arenas: ArenaSizes::of(&crate::trial::storage_sizes(cfg)),
            agent: state,
            streams: streams.clone(),
            memo,
            rff,
            visits,
            q_average,
            q_guard,
        }
    }

    /// Whether the greedy policy plays the incumbent of `plus.guard_episodes`
    /// ([`ModelDump::q_guard`]; there is one).
    pub fn plays_incumbent(&self) -> bool {
        self.agent.guard_set && !self.q_guard.is_empty()
    }

    /// Whether the greedy policy plays other values than Q: the incumbent of
    /// `plus.guard_episodes` or the averages of `plus.greedy_average`.
    pub fn greedy_is_not_q(&self) -> bool {
        self.plays_incumbent() || !self.q_average.is_empty()
    }

    /// The values the model's greedy policy plays, one per APT node: the incumbent's of a run
    /// with `plus.guard_episodes` once it has one ([`ModelDump::q_guard`]), else the Q averages
    /// of a run with `plus.greedy_average` ([`ModelDump::q_average`]), else Q.
    pub fn greedy_values(&self) -> &[f32] {
        if self.plays_incumbent() {
            &self.q_guard
        } else if self.q_average.is_empty() {
            &self.q
        } else {
            &self.q_average
        }
    }

    /// Rebuilds the learning agent of this model on `storage` (fresh arenas of the trial's
    /// configuration `cfg`) for environment `env`, and returns it with the trial's streams.
    ///
    /// # Errors
    /// A message when the model belongs to another configuration, domain or variant, the
    /// arenas differ in size, or the saved state is inconsistent or was not taken at a
    /// refinement boundary (pearl-core's validation: never a panic).
    pub fn restore<'s, E: Env>(
        &self,
        cfg: &Config,
        env: &E,
        storage: &'s mut OwnedStorage<f32>,
    ) -> Result<(Agent<'s, f32>, Streams), String> {
        if self.config_fingerprint != config_fingerprint(cfg)
            || self.domain != cfg.domain.name()
            || self.variant != cfg.variant.name()
        {
            return Err("the model was learned with another configuration".into());
        }
        if &self.state_space != env.observation_space() || &self.action_space != env.action_space()
        {
            return Err("the model's spaces are not the environment's".into());
        }
        if self.q.len() != self.apt.len() {
            return Err("the model has not one Q value per APT node".into());
        }
        let sizes = ArenaSizes::of(storage.sizes());
        if sizes != self.arenas {
            return Err(format!(
                "arena sizes {sizes:?} differ from the model's {:?}",
                self.arenas
            ));
        }
        let st = storage.lend();
        let fill = |what: &str, dst_len: usize, src_len: usize| {
            if src_len > dst_len {
                Err(format!("the model's {what} do not fit the arena"))
            } else {
                Ok(())
            }
        };
        fill("nodes", st.abstraction.nodes.len(), self.nodes.len())?;
        fill(
            "classifiers",
            st.abstraction.classifiers.len(),
            self.classifiers.len(),
        )?;
        fill("APT nodes", st.abstraction.actions.len(), self.apt.len())?;
        fill("RFF classifiers", st.abstraction.rff.len(), self.rff.len())?;
        fill("Q values", st.abstraction.q.len(), self.q.len())?;
        let acfg = crate::trial::agent_config(cfg);
        if acfg.refine_after_success && self.version < MODEL_VERSION_AVERAGE {
            return Err(format!(
                "the model (format version {}) does not say whether a training episode has \
                 succeeded: a checkpoint of a run with plus.refine_after_success needs format \
                 version {MODEL_VERSION_AVERAGE}; export it again with this pearl",
                self.version
            ));
        }
        if acfg.guards_policy() && acfg.guard_pool && self.version < MODEL_VERSION_GUARD_POOL {
            return Err(format!(
                "the model (format version {}) has no validation record of its incumbent: a \
                 checkpoint of a run with plus.guard_pool needs format version \
                 {MODEL_VERSION_GUARD_POOL}; export it again with this pearl",
                self.version
            ));
        }
        // A switch's per-node section (`what`, `have` entries) is needed in full when `on`.
        let per_node = |on: bool, have: usize, what: &str, switch: &str, version: u16| {
            if on && have != self.apt.len() {
                Err(format!(
                    "the model has {have} {what} for {} APT nodes: a checkpoint of a run with \
                     {switch} needs one per node (format version {version}); export it again \
                     with this pearl",
                    self.apt.len()
                ))
            } else {
                Ok(())
            }
        };
        per_node(
            acfg.counts_visits(),
            self.visits.len(),
            "update counts",
            "plus.alpha_visits, plus.explore_visits or plus.bootstrap_bonus",
            MODEL_VERSION_VISITS,
        )?;
        fill("update counts", st.visits.len(), self.visits.len())?;
        per_node(
            acfg.averages_q(),
            self.q_average.len(),
            "Q averages",
            "plus.greedy_average",
            MODEL_VERSION_AVERAGE,
        )?;
        fill("Q averages", st.q_average.len(), self.q_average.len())?;
        per_node(
            acfg.guards_policy(),
            self.q_guard.len(),
            "incumbent values",
            "plus.guard_episodes",
            MODEL_VERSION_GUARD,
        )?;
        fill("incumbent values", st.q_guard.len(), self.q_guard.len())?;
        st.abstraction.nodes[..self.nodes.len()].copy_from_slice(&self.nodes);
        st.abstraction.classifiers[..self.classifiers.len()].clone_from_slice(&self.classifiers);
        st.abstraction.actions[..self.apt.len()].copy_from_slice(&self.apt);
        st.abstraction.q[..self.q.len()].copy_from_slice(&self.q);
        st.abstraction.rff[..self.rff.len()].clone_from_slice(&self.rff);
        st.visits[..self.visits.len()].copy_from_slice(&self.visits);
        st.q_average[..self.q_average.len()].copy_from_slice(&self.q_average);
        st.q_guard[..self.q_guard.len()].copy_from_slice(&self.q_guard);
        let mut last = None;
        for &(i, slot) in &self.memo {
            let dst = usize::try_from(i)
                .ok()
                .filter(|_| last.is_none_or(|l| i > l))
                .and_then(|i| st.memo.get_mut(i))
                .ok_or("the model's memo slots are out of order or range")?;
            *dst = slot;
            last = Some(i);
        }
        let used = UsedCounts {
            nodes: self.nodes.len(),
            classifiers: self.classifiers.len(),
            actions: self.apt.len(),
            rff: self.rff.len(),
        };
        let agent =
            Agent::restore(acfg, env, st, used, &self.agent).map_err(|e| format!("model: {e}"))?;
        if agent.episodes() != self.episodes {
            return Err("the model's episode counts disagree".into());
        }
        Ok((agent, self.streams.clone()))
    }

    /// The file's bytes in the layout of [`ModelDump::version`] (module documentation):
    /// version 4 (5 with the update counts of `plus.alpha_visits`, `plus.explore_visits` or `plus.bootstrap_bonus`,
    /// 6 with the Q averages of `plus.greedy_average`, 7 with the incumbent of
    /// `plus.guard_episodes`, 8 with its validation record of `plus.guard_pool`),
    /// with the RFF section and the CRC-32 trailer, for every model [`ModelDump::from_agent`]
    /// makes; the older layouts only for a dump whose version was set
    /// to one (tests of the reader of older files).
    ///
    /// # Errors
    /// A [`HostError::Usage`] if serialisation fails (it does not for valid models).
    pub fn to_bytes(&self) -> Result<Vec<u8>, HostError> {
        let err = |e: postcard::Error| HostError::Usage(format!("model: {e}"));
        let mut bytes = postcard::to_stdvec(self).map_err(err)?;
        if self.version >= MODEL_VERSION_RFF {
            bytes.extend(postcard::to_stdvec(&self.rff).map_err(err)?);
        }
        if self.version >= MODEL_VERSION_VISITS {
            bytes.extend(postcard::to_stdvec(&self.visits).map_err(err)?);
        }
        if self.version >= MODEL_VERSION_AVERAGE {
            bytes.extend(postcard::to_stdvec(&self.q_average).map_err(err)?);
            bytes.extend(postcard::to_stdvec(&self.agent.succeeded).map_err(err)?);
        }
        if self.version >= MODEL_VERSION_GUARD {
            bytes.extend(postcard::to_stdvec(&self.q_guard).map_err(err)?);
            bytes.extend(postcard::to_stdvec(&self.agent.guard_set).map_err(err)?);
        }
        if self.version >= MODEL_VERSION_GUARD_POOL {
            bytes.extend(postcard::to_stdvec(&self.agent.guard_record).map_err(err)?);
        }
        if self.version >= MODEL_VERSION {
            let crc = pearl_core::checksum::trailer(&bytes);
            bytes.extend_from_slice(&crc);
        }
        Ok(bytes)
    }

    /// Reads a model file's bytes: magic, version, the checksum (version 4), the postcard
    /// sections, and the structure ([`ModelDump::check_structure`]).
    ///
    /// # Errors
    /// A message naming what is wrong (not a model file, another version, a checksum mismatch,
    /// truncated, malformed, not a tree) and what to do about it.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        if bytes.get(..4) != Some(&MODEL_MAGIC[..]) {
            return Err("not a pearl model file (bad magic)".into());
        }
        let version = header_version(bytes)
            .ok_or_else(|| "malformed model file: its version is not a u16 varint".to_string())?;
        if !(MODEL_VERSION_LINEAR..=MODEL_VERSION_GUARD_POOL).contains(&version) {
            return Err(format!(
                "model file version {version} (this pearl reads {MODEL_VERSION_LINEAR} to \
                 {MODEL_VERSION_GUARD_POOL})"
            ));
        }
        let body = if version >= MODEL_VERSION {
            pearl_core::checksum::verify(bytes).map_err(|e| match e {
                TrailerError::Missing => "malformed model file: it ends before its checksum".into(),
                TrailerError::Mismatch { stored, computed } => format!(
                    "checksum mismatch (stored CRC-32 {stored:08x}, the bytes give \
                     {computed:08x}): the file is damaged; write it again (re-run the trial, or \
                     `pearl export --kind checkpoint` for a checkpoint)"
                ),
            })?
        } else {
            bytes
        };
        let malformed = |e: postcard::Error| format!("malformed model file: {e}");
        let (mut m, rest): (ModelDump, &[u8]) =
            postcard::take_from_bytes(body).map_err(malformed)?;
        if m.version != version {
            return Err("malformed model file: its version is not a u16 varint".into());
        }
        let (rff, rest) = section(rest, version >= MODEL_VERSION_RFF).map_err(malformed)?;
        let (visits, rest) = section(rest, version >= MODEL_VERSION_VISITS).map_err(malformed)?;
        let (q_average, rest) =
            section(rest, version >= MODEL_VERSION_AVERAGE).map_err(malformed)?;
        let (succeeded, rest) =
            section(rest, version >= MODEL_VERSION_AVERAGE).map_err(malformed)?;
        let (q_guard, rest) = section(rest, version >= MODEL_VERSION_GUARD).map_err(malformed)?;
        let (guard_set, rest) = section(rest, version >= MODEL_VERSION_GUARD).map_err(malformed)?;
        let (guard_record, rest) =
            section(rest, version >= MODEL_VERSION_GUARD_POOL).map_err(malformed)?;
        m.rff = rff;
        m.visits = visits;
        m.q_average = q_average;
        m.agent.succeeded = succeeded;
        m.q_guard = q_guard;
        m.agent.guard_set = guard_set;
        m.agent.guard_record = guard_record;
        if !rest.is_empty() {
            return Err(format!(
                "malformed model file: {} bytes after its end",
                rest.len()
            ));
        }
        m.check_structure()?;
        Ok(m)
    }

    /// Checks, in linear time, what every walk over the model relies on: the SPA-CAT is a tree,
    /// the APTs a forest owned by its nodes, each leaf's APT roots its own
    /// ([`pearl_core::abstraction::check_structure`]), and one Q value per APT node. A crafted model
    /// whose splits share children (a DAG, whose walks take exponential time) is refused here.
    ///
    /// # Errors
    /// A message naming the first inconsistent node.
    pub fn check_structure(&self) -> Result<(), String> {
        if self.q.len() != self.apt.len() {
            return Err(format!(
                "malformed model file: {} Q values for {} APT nodes",
                self.q.len(),
                self.apt.len()
            ));
        }
        // The per-node sections: absent (empty) or one entry per APT node; values finite.
        let sized = |have: usize, what: &str| {
            if have != 0 && have != self.apt.len() {
                Err(format!(
                    "malformed model file: {have} {what} for {} APT nodes",
                    self.apt.len()
                ))
            } else {
                Ok(())
            }
        };
        let finite = |values: &[f32], what: &str| match values.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(format!(
                "malformed model file: the {what} of APT node {i} is not finite ({}); the file \
                 was damaged or not written by pearl",
                values[i]
            )),
            None => Ok(()),
        };
        sized(self.visits.len(), "update counts")?;
        sized(self.q_average.len(), "Q averages")?;
        finite(&self.q_average, "Q average")?;
        sized(self.q_guard.len(), "incumbent values")?;
        finite(&self.q_guard, "incumbent value")?;
        let record = self.agent.guard_record;
        if !record.is_valid() {
            return Err(format!(
                "malformed model file: the incumbent's validation record has {} successes in {} \
                 episodes; the file was damaged or not written by pearl",
                record.successes, record.episodes
            ));
        }
        pearl_core::abstraction::check_structure(&self.nodes, &self.apt, self.action_space.len())
            .map(|_| ())
            .map_err(|e| {
                format!(
                    "malformed model file: its SPA-CAT or APTs are not trees ({e}); the file \
                     was damaged or not written by pearl"
                )
            })
    }
}

/// The version varint after the magic (postcard: LEB128, at most 3 bytes for a `u16`).
fn header_version(bytes: &[u8]) -> Option<u16> {
    let mut value = 0u32;
    for (i, &b) in bytes.get(4..)?.iter().take(3).enumerate() {
        value |= u32::from(b & 0x7f) << (7 * i);
        if b & 0x80 == 0 {
            return u16::try_from(value).ok();
        }
    }
    None
}
