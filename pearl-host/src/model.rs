//! The learned model of a trial, complete: the SPA-CAT nodes, the classifiers of flexible
//! splits, every APT node and every Q value, with the spaces — a postcard file
//! (`trial_<k>/model.bin`) that `pearl tree` draws and other tools can read.
//!
//! Unlike the deployable policy (`policy.bin`, [`crate::export`]), nothing is dropped: internal
//! APT nodes, the APTs of split states and their Q values are all there, indexed as in the
//! learner's arenas (`NodeId`, `ActionId`).

use pearl_core::agent::Agent;
use pearl_core::apt::AptNode;
use pearl_core::space::{ActionSpace, StateSpace};
use pearl_core::svm::LinearClassifier;
use pearl_core::tree::Node;
use serde::{Deserialize, Serialize};

use crate::error::HostError;

/// The first bytes of a model file.
pub const MODEL_MAGIC: [u8; 4] = *b"PRLM";
/// The model file's format version.
pub const MODEL_VERSION: u16 = 1;

/// A trial's learned model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelDump {
    /// [`MODEL_MAGIC`].
    pub magic: [u8; 4],
    /// [`MODEL_VERSION`].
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
}

impl ModelDump {
    /// The model of a trained agent.
    pub fn from_agent(
        agent: &Agent<'_, f32>,
        state_space: &StateSpace,
        action_space: &ActionSpace,
        domain: &str,
        variant: &str,
        trial: u64,
    ) -> Self {
        let abs = agent.abstraction();
        ModelDump {
            magic: MODEL_MAGIC,
            version: MODEL_VERSION,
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
        }
    }

    /// The postcard bytes.
    ///
    /// # Errors
    /// A [`HostError::Usage`] if serialisation fails (it does not for valid models).
    pub fn to_bytes(&self) -> Result<Vec<u8>, HostError> {
        postcard::to_stdvec(self).map_err(|e| HostError::Usage(format!("model: {e}")))
    }

    /// Reads a model file's bytes, checking magic and version.
    ///
    /// # Errors
    /// A message naming what is wrong (not a model file, another version, truncated).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        if bytes.get(..4) != Some(&MODEL_MAGIC[..]) {
            return Err("not a pearl model file (bad magic)".into());
        }
        let m: ModelDump =
            postcard::from_bytes(bytes).map_err(|e| format!("malformed model file: {e}"))?;
        if m.version != MODEL_VERSION {
            return Err(format!(
                "model file version {} (this pearl reads {MODEL_VERSION})",
                m.version
            ));
        }
        Ok(m)
    }
}
