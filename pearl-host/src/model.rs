//! The learned model of a trial, complete: the SPA-CAT nodes, the classifiers of flexible
//! splits, every APT node and every Q value, with the spaces — a postcard file
//! (`trial_<k>/model.bin`) that `pearl tree` draws and other tools can read.
//!
//! Unlike the deployable policy (`policy.bin`, [`crate::export`]), nothing is dropped: internal
//! APT nodes, the APTs of split states and their Q values are all there, indexed as in the
//! learner's arenas (`NodeId`, `ActionId`).
//!
//! Version 3 is version 2 followed by the RFF classifiers of a tree with RFF splits
//! (`kernel = "rff"`); a model without them is still written as version 2, byte for byte as
//! before, and both versions are read.
//!
//! Version 2 is also the *resumable* export (issue: "a second export kind keeps the full
//! learning state so that learning can resume"): the agent's scalars and generators
//! ([`AgentState`]), the trial's [`Streams`], the used slots of the concrete-Q memo, the arena
//! sizes and a fingerprint of the configuration. [`ModelDump::restore`] rebuilds the agent on
//! fresh [`OwnedStorage`]; resuming is exact when the model was saved at a refinement boundary
//! (see [`pearl_core::agent::Agent::restore`] and [`crate::trial::resume_trial`]).

use pearl_core::agent::{Agent, AgentState, Streams, UsedCounts};
use pearl_core::apt::AptNode;
use pearl_core::env::Env;
use pearl_core::space::{ActionSpace, StateSpace};
use pearl_core::stats::MemoSlot;
use pearl_core::svm::{LinearClassifier, RffClassifier};
use pearl_core::tree::Node;
use serde::{Deserialize, Serialize};

use crate::config::Config;
use crate::error::HostError;
use crate::learner::OwnedStorage;

/// The first bytes of a model file.
pub const MODEL_MAGIC: [u8; 4] = *b"PRLM";
/// The newest model format version (3: a trailing section of RFF classifiers).
pub const MODEL_VERSION: u16 = 3;
/// The model format version of a tree without RFF splits (also read).
pub const MODEL_VERSION_LINEAR: u16 = 2;

/// The arena sizes a model was learned in: a resumed run needs the same (they decide when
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

/// A trial's learned model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelDump {
    /// [`MODEL_MAGIC`].
    pub magic: [u8; 4],
    /// [`MODEL_VERSION_LINEAR`] (no RFF classifier) or [`MODEL_VERSION`].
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
    /// serde form: [`ModelDump::to_bytes`] appends them after it (version 3 only).
    #[serde(skip)]
    pub rff: Vec<RffClassifier>,
}

/// A fingerprint of everything in `cfg` that decides learning, i.e. all of it except the
/// number of episodes (a trial may be resumed to run longer): FNV-1a of its JSON form.
pub fn config_fingerprint(cfg: &Config) -> u64 {
    let mut c = cfg.clone();
    c.episodes = 0;
    let text = serde_json::to_string(&c).unwrap_or_default();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

impl ModelDump {
    /// The model of a trained agent, with its learning state: `streams` are the trial's
    /// generators as they are now, `config_fingerprint` that of its configuration.
    #[allow(clippy::too_many_arguments)]
    pub fn from_agent(
        agent: &Agent<'_, f32>,
        streams: &Streams,
        state_space: &StateSpace,
        action_space: &ActionSpace,
        domain: &str,
        variant: &str,
        trial: u64,
        config_fingerprint: u64,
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
        ModelDump {
            magic: MODEL_MAGIC,
            version: if rff.is_empty() {
                MODEL_VERSION_LINEAR
            } else {
                MODEL_VERSION
            },
            domain: domain.to_string(),
            variant: variant.to_string(),
            trial,
            episodes: agent.episodes(),
            state_space: state_space.clone(),
            action_space: action_space.clone(),
            nodes: abs.tree().nodes().to_vec(),
            classifiers: abs.tree().classifiers().to_vec(),
            apt: abs.apts().nodes().to_vec(),
            q: abs.q_values().to_vec(),
            config_fingerprint,
            arenas: ArenaSizes {
                nodes: abs.tree().capacity() as u64,
                classifiers: abs.tree().classifiers_used().1 as u64,
                actions: abs.apts().capacity() as u64,
                memo: agent.memo_slots().len() as u64,
            },
            agent: state,
            streams: streams.clone(),
            memo,
            rff,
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
            || self.domain != cfg.domain.as_str()
            || self.variant != cfg.variant.as_str()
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
        let st = storage.lend();
        let sizes = ArenaSizes {
            nodes: st.abstraction.nodes.len().min(pearl_core::tree::MAX_NODES) as u64,
            classifiers: st.abstraction.classifiers.len().min(usize::from(u16::MAX)) as u64,
            actions: st.abstraction.actions.len().min(st.abstraction.q.len()) as u64,
            memo: st.memo.len() as u64,
        };
        if sizes != self.arenas {
            return Err(format!(
                "arena sizes {sizes:?} differ from the model's {:?}",
                self.arenas
            ));
        }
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
        fill("RFF classifiers", st.flex.rff.len(), self.rff.len())?;
        fill("Q values", st.abstraction.q.len(), self.q.len())?;
        st.abstraction.nodes[..self.nodes.len()].copy_from_slice(&self.nodes);
        st.abstraction.classifiers[..self.classifiers.len()].clone_from_slice(&self.classifiers);
        st.abstraction.actions[..self.apt.len()].copy_from_slice(&self.apt);
        st.abstraction.q[..self.q.len()].copy_from_slice(&self.q);
        st.flex.rff[..self.rff.len()].clone_from_slice(&self.rff);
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
        let acfg = crate::trial::agent_config(cfg);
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

    /// The postcard bytes.
    ///
    /// # Errors
    /// A [`HostError::Usage`] if serialisation fails (it does not for valid models).
    pub fn to_bytes(&self) -> Result<Vec<u8>, HostError> {
        let err = |e: postcard::Error| HostError::Usage(format!("model: {e}"));
        let mut bytes = postcard::to_stdvec(self).map_err(err)?;
        if self.version >= MODEL_VERSION {
            bytes.extend(postcard::to_stdvec(&self.rff).map_err(err)?);
        }
        Ok(bytes)
    }

    /// Reads a model file's bytes, checking magic and version.
    ///
    /// # Errors
    /// A message naming what is wrong (not a model file, another version, truncated).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        if bytes.get(..4) != Some(&MODEL_MAGIC[..]) {
            return Err("not a pearl model file (bad magic)".into());
        }
        let malformed = |e: postcard::Error| format!("malformed model file: {e}");
        let (mut m, rest): (ModelDump, &[u8]) =
            postcard::take_from_bytes(bytes).map_err(malformed)?;
        let rest = match m.version {
            MODEL_VERSION_LINEAR => rest,
            MODEL_VERSION => {
                let (rff, rest) = postcard::take_from_bytes(rest).map_err(malformed)?;
                m.rff = rff;
                rest
            }
            v => {
                return Err(format!(
                    "model file version {v} (this pearl reads {MODEL_VERSION_LINEAR} and \
                     {MODEL_VERSION})"
                ));
            }
        };
        if !rest.is_empty() {
            return Err(format!(
                "malformed model file: {} bytes after its end",
                rest.len()
            ));
        }
        Ok(m)
    }
}
