//! The host's twin of the firmware's `learn` build: Office PEARL-uniform learned from scratch
//! in `f32` with the device's capacities and seed, through the same pearl-core and envs code
//! (`envs::learn`), so that it prints the device's lines bit for bit and writes the same
//! `policy.bin` and `model.bin` (`scripts/firmware.sh` compares both).
//!
//! What differs from the firmware is only where the arenas live (`Vec`s of [`OwnedStorage`]
//! instead of `static` arrays, both of [`StorageSizes::new`]`(&OFFICE_UNIFORM, capacity)`)
//! and where the lines and files go.

use envs::any::Domain;
use envs::learn::{
    Line, OFFICE_ACTION_BISECTIONS, OFFICE_INITIAL_SPLIT, OFFICE_OPTIONS, OFFICE_UNIFORM, Summary,
};
use envs::office::{Office, OfficeConfig};
use pearl_core::agent::{Agent, Capacity, StorageSizes};
use pearl_core::env::Env;
use pearl_core::math::Value;

use crate::export::export_policy;
use crate::learner::OwnedStorage;
use crate::model::{ArenaSizes, MODEL_MAGIC, MODEL_VERSION, ModelDump};

/// The configuration fingerprint a device-learned model records: 0, "no host configuration"
/// (the device has no `config.toml`; its configuration is [`OFFICE_UNIFORM`] with the capacity
/// recorded in the model's arena sizes). `pearl resume` therefore refuses such a model as
/// "learned with another configuration"; `pearl tree` and `pearl rollout` read it.
pub const DEVICE_FINGERPRINT: u64 = 0;

/// What one device-twin run produces.
#[derive(Clone, Debug, PartialEq)]
pub struct DeviceRun {
    /// The report lines, in order (the device prints the same).
    pub lines: Vec<String>,
    /// The run's summary (the last line).
    pub summary: Summary,
    /// The deployable greedy policy (`policy.bin`, policy format version 3).
    pub policy: Vec<u8>,
    /// The learned model (`model.bin`, model format version 4).
    pub model: Vec<u8>,
}

/// Learns Office for `episodes` training episodes with seed `seed` over arenas of `cap`, in
/// `f32`, as the firmware's `learn` build does on the Cortex-M4F.
///
/// # Errors
/// A message naming the shortfall when `cap` is too small for the learner
/// ([`envs::learn::check_capacity`]), the agent's error when it cannot be built, the fault of
/// a non-finite environment value, or an export failure.
pub fn learn(episodes: u32, seed: u64, cap: &Capacity) -> Result<DeviceRun, String> {
    learn_with::<f32>(episodes, seed, cap)
}

/// [`learn`] with value type `V`: `f32`, or Q16.16 ([`pearl_core::math::Fix`]) as the
/// firmware's `learn fixed` build. The model file holds the Q values as `f32`
/// ([`Value::to_f32`]).
///
/// # Errors
/// As [`learn`].
pub fn learn_with<V: Value>(episodes: u32, seed: u64, cap: &Capacity) -> Result<DeviceRun, String> {
    envs::learn::check_capacity(cap).map_err(|s| s.to_string())?;
    let sizes = StorageSizes::new(&OFFICE_UNIFORM, cap);
    let mut storage = OwnedStorage::<V>::new(&sizes);
    let mut env = Office::new(OfficeConfig::default());
    let (mut agent, mut streams) = Agent::new_trial(
        OFFICE_UNIFORM,
        &env,
        storage.lend(),
        OFFICE_INITIAL_SPLIT,
        OFFICE_ACTION_BISECTIONS,
        seed,
    )
    .map_err(|e| format!("device learner: {e}"))?;
    let mut lines = Vec::new();
    let summary = envs::learn::run(
        &mut agent,
        &mut env,
        &mut streams,
        episodes,
        &mut |l: Line| lines.push(l.to_string()),
        &mut |_| {},
    )
    .map_err(|f| f.to_string())?;
    let (state, actions) = (env.observation_space().clone(), env.action_space().clone());
    let policy = export_policy(&agent, Domain::Office, &OFFICE_OPTIONS, &state, &actions)
        .map_err(|e| format!("policy export: {e}"))?;
    let abs = agent.abstraction();
    let model = ModelDump {
        magic: MODEL_MAGIC,
        version: MODEL_VERSION,
        domain: Domain::Office.name().to_string(),
        variant: OFFICE_UNIFORM.variant.name().to_string(),
        trial: seed,
        episodes: agent.episodes(),
        state_space: state,
        action_space: actions,
        nodes: abs.tree().nodes().to_vec(),
        classifiers: abs.tree().classifiers().to_vec(),
        apt: abs.apts().nodes().to_vec(),
        q: abs.q_values().iter().map(|v| v.to_f32()).collect(),
        config_fingerprint: DEVICE_FINGERPRINT,
        arenas: ArenaSizes::of(&sizes),
        agent: agent.state(),
        streams: streams.clone(),
        // The end of a run is not a refinement boundary: no memo (as `ModelDump::from_agent`).
        memo: Vec::new(),
        rff: abs.tree().rff_classifiers().to_vec(),
        visits: Vec::new(),
        q_average: Vec::new(),
        q_guard: Vec::new(),
    };
    let model = model.to_bytes().map_err(|e| e.to_string())?;
    Ok(DeviceRun {
        lines,
        summary,
        policy,
        model,
    })
}
