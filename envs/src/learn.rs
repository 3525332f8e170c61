//! Learning Office on a device: the PEARL-uniform run that the firmware's `learn` build performs
//! on a Cortex-M4F and the host repeats bit for bit (`pearl_host::device_learn`).
//!
//! Both sides call the same code: [`OFFICE_UNIFORM`] (the reference preset
//! `reference/office_uniform` as pearl-core's [`AgentConfig`]), an [`Agent`] built by
//! [`Agent::new_trial`] over arenas of [`StorageSizes::new`](pearl_core::agent::StorageSizes::new)`(&OFFICE_UNIFORM, &capacity)`
//! (`static` arrays on the device, `Vec`s on the host), and [`run`], which drives
//! [`Agent::run`] and hands every report line to the caller. The device prints the lines over
//! semihosting, the host on stdout; `scripts/firmware.sh` checks that they are equal.
//!
//! [`check_capacity`] is a `const fn`: a firmware sizes its statics from a [`Capacity`] and
//! refuses, at build time, one that cannot hold the initial Office abstraction, naming the
//! arena and the shortfall ([`Shortfall`]).

use core::fmt;

use pearl_core::abstraction::Abstraction;
use pearl_core::agent::{
    Agent, AgentConfig, BetaMode, Bootstrap, Capacity, ClusterPoints, ClusterValue, ConcreteQ,
    EnvFault, Event, Kernel, NonFinite, Streams, Variant,
};
use pearl_core::apt::Sampling;
use pearl_core::cluster::NamedSchedule;
use pearl_core::env::Env;
use pearl_core::math::Value;
use pearl_core::refine::Dispersion;

use crate::any::DomainOptions;

/// The agent configuration of the reference preset `reference/office_uniform` (the values of
/// `pearl-host/presets/reference/office_uniform.toml` as the host's `trial::agent_config` makes
/// them; a host test checks the two are equal).
pub const OFFICE_UNIFORM: AgentConfig = office_uniform();

const fn office_uniform() -> AgentConfig {
    let mut c = AgentConfig::new(0.05, 0.99, 0.1, 0.9989);
    c.epsilon_start = 1.0;
    c.epsilon_min = 0.05;
    c.horizon = 400;
    c.n_refine = 100;
    c.eval_every = 100;
    c.eval_episodes = 100;
    c.beta_start = 1.0;
    c.beta_decay = 0.02;
    c.beta_min = 0.15;
    c.beta_mode = BetaMode::TdToV;
    c.k_cap = 5;
    c.k_cap_actions = 5;
    // compat.variables_to_split_bug = true: one variable per uniform split.
    c.variables_to_split = 1;
    c.variant = Variant::Uniform;
    c.max_clusters = 4;
    c.sampling = Sampling::Uniform;
    c.timeout_terminal = true;
    c.bootstrap = Bootstrap::Gamma;
    c.td_dispersion = Dispersion::Reference;
    c.value_dispersion = Dispersion::Reference;
    c.cluster_value = ClusterValue::TdOnly;
    c.merge_close_clusters = true;
    c.threshold_schedule = NamedSchedule::Reference.schedule();
    c.concrete_q = ConcreteQ::Frozen;
    c.cluster_points = ClusterPoints::Reservoir;
    c.min_width = 0.001;
    c.kernel = Kernel::Linear;
    c.nonfinite = NonFinite::Error;
    c
}

/// The initial split rounds of Office (x and y, then the two flags; docs/algorithm.md §5).
pub const OFFICE_INITIAL_SPLIT: &[&[usize]] = &[&[0, 1], &[2, 3]];

/// The initial action bisections of Office (none: every label's whole parameter range).
pub const OFFICE_ACTION_BISECTIONS: u8 = 0;

/// Office's domain options as the reference preset has them (slip on), recorded in the
/// exported policy.
pub const OFFICE_OPTIONS: DomainOptions = DomainOptions {
    noise: true,
    soccer_variant: crate::soccer::SoccerVariant::Pearl,
    kick_to: crate::soccer::KickTo::UpstreamX,
};

/// Action labels of Office (one real parameter each).
const OFFICE_LABELS: usize = 4;

/// SPA-CAT nodes of the initial Office abstraction: the root, its 4 children (x and y
/// bisected) and their 16 (the flags bisected).
pub const OFFICE_INITIAL_NODES: usize = 1 + 4 + 16;

/// APT nodes of the initial Office abstraction: one root per label in every SPA-CAT node the
/// initial split made (a split state's children start from copies of its roots).
pub const OFFICE_INITIAL_ACTIONS: usize = OFFICE_INITIAL_NODES * OFFICE_LABELS;

/// The capacity the firmware's `learn` build uses by default: 192 SPA-CAT nodes, 2 048 APT
/// nodes, no concrete-Q memo, 16 traces, 16 selection candidates, about 228 KB of arenas in
/// `f32`, so that the learner fits the 256 KiB of RAM of an nRF52840 with its stack.
/// With it Office learns to a greedy success of 0.9 and more on 6 of seeds 1–8 within 5 000
/// episodes (firmware/README.md, "Learning on the device").
///
/// The memo is empty because Office's states are continuous: the memo keys a state by its
/// values rounded to 5 decimals, which a trial practically never revisits, and runs with 0,
/// 256, 1 024 and 4 096 memo slots are the same bit for bit (seeds 1–8, 5 000 episodes);
/// the selection buffers only need `k_cap` entries, and 16, 64 and 256 give the same runs.
pub const DEVICE_CAPACITY: Capacity = Capacity {
    nodes: 192,
    classifiers: 0,
    actions: 2_048,
    traces: 16,
    memo: 0,
    samples_per_state: 0,
    sample_states: 0,
    interval_states: 0,
    candidates: 16,
};

/// An arena of a [`Capacity`] too small for the device learner: which, how many slots it
/// needs at least, and how many it was given.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shortfall {
    /// The [`Capacity`] field.
    pub arena: &'static str,
    /// The least the learner needs.
    pub needed: usize,
    /// What the capacity gives.
    pub given: usize,
}

impl Shortfall {
    /// A fixed sentence naming the arena and what it must hold (for a `const` panic, which
    /// cannot format numbers; [`Shortfall`]'s `Display` gives the numbers as well).
    pub const fn message(&self) -> &'static str {
        match self.arena.as_bytes() {
            b"nodes" => {
                "capacity `nodes` is below the 21 SPA-CAT nodes of the initial Office abstraction"
            }
            b"actions" => {
                "capacity `actions` is below the 84 APT nodes of the initial Office abstraction"
            }
            b"traces" => "capacity `traces` is 0: TD(lambda) needs at least one trace slot",
            _ => {
                "capacity `candidates` is below k_cap / k_cap_actions (5): the selection \
                 would not hold the states and actions it refines"
            }
        }
    }
}

impl fmt::Display for Shortfall {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "capacity `{}` is {}, the device learner needs at least {} ({} short)",
            self.arena,
            self.given,
            self.needed,
            self.needed - self.given.min(self.needed)
        )
    }
}

/// Checks that `cap` holds what [`OFFICE_UNIFORM`] needs from the start: the initial
/// abstraction's SPA-CAT and APT nodes ([`OFFICE_INITIAL_NODES`], [`OFFICE_INITIAL_ACTIONS`]),
/// one trace slot, and selection buffers of `k_cap` and `k_cap_actions` entries. A capacity
/// that passes can still fill up while learning; refinement then stops and counts it
/// (`refine_full` in [`run`]'s summary), which is not an error.
///
/// # Errors
/// The first [`Shortfall`], in the order nodes, actions, traces, candidates.
pub const fn check_capacity(cap: &Capacity) -> Result<(), Shortfall> {
    let nodes = if cap.nodes < pearl_core::tree::MAX_NODES {
        cap.nodes
    } else {
        pearl_core::tree::MAX_NODES
    };
    if nodes < OFFICE_INITIAL_NODES {
        return Err(Shortfall {
            arena: "nodes",
            needed: OFFICE_INITIAL_NODES,
            given: nodes,
        });
    }
    if cap.actions < OFFICE_INITIAL_ACTIONS {
        return Err(Shortfall {
            arena: "actions",
            needed: OFFICE_INITIAL_ACTIONS,
            given: cap.actions,
        });
    }
    if cap.traces == 0 {
        return Err(Shortfall {
            arena: "traces",
            needed: 1,
            given: 0,
        });
    }
    let k = if OFFICE_UNIFORM.k_cap > OFFICE_UNIFORM.k_cap_actions {
        OFFICE_UNIFORM.k_cap
    } else {
        OFFICE_UNIFORM.k_cap_actions
    } as usize;
    if cap.candidates < k {
        return Err(Shortfall {
            arena: "candidates",
            needed: k,
            given: cap.candidates,
        });
    }
    Ok(())
}

/// One line of a learning run's report, as both the device and the host print it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Line {
    /// A greedy evaluation after `episode` training episodes.
    Eval {
        /// The training episode after which it ran.
        episode: u32,
        /// Fraction of the greedy episodes that reached the goal.
        success_rate: f64,
        /// Their mean undiscounted return.
        mean_return: f64,
    },
    /// The end of the run.
    Done(Summary),
}

impl fmt::Display for Line {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Line::Eval {
                episode,
                success_rate,
                mean_return,
            } => write!(
                f,
                "eval episode={episode} success_rate={success_rate:.3} mean_return={mean_return:.2}"
            ),
            Line::Done(s) => write!(f, "{s}"),
        }
    }
}

/// What a learning run ends with: the size of the learned abstraction, the refinements that
/// found an arena full, and a checksum of the learned model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Summary {
    /// Training episodes run.
    pub episodes: u32,
    /// Abstract states (SPA-CAT leaves).
    pub states: u32,
    /// Abstract actions (APT leaves over all abstract states).
    pub actions: u32,
    /// SPA-CAT nodes used.
    pub nodes: u32,
    /// APT nodes used (and Q values).
    pub apt_nodes: u32,
    /// Refinement phases that found an arena full.
    pub refine_full: u32,
    /// [`model_checksum`] of the learned abstraction.
    pub checksum: u64,
}

impl fmt::Display for Summary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "learned episodes={} states={} actions={} nodes={} apt_nodes={} refine_full={} \
             checksum={:016x}",
            self.episodes,
            self.states,
            self.actions,
            self.nodes,
            self.apt_nodes,
            self.refine_full,
            self.checksum
        )
    }
}

/// FNV-1a (64-bit) over the learned model: every SPA-CAT leaf's box, the box of every abstract
/// action, and the bits of every Q value, in arena order. Equal models give equal checksums;
/// one bit of one Q value changes it.
pub fn model_checksum<V: Value>(abs: &Abstraction<'_, V>) -> u64 {
    use pearl_core::rng::fnv1a;
    let mut h = pearl_core::rng::FNV_OFFSET;
    h = fnv1a(h, &(abs.tree().len() as u32).to_le_bytes());
    h = fnv1a(h, &(abs.apts().len() as u32).to_le_bytes());
    for leaf in abs.leaves() {
        h = fnv1a(h, &leaf.0.to_le_bytes());
        for a in abs.actions(leaf) {
            h = fnv1a(h, &a.0.to_le_bytes());
            if let Some(b) = abs.action_box(a) {
                h = fnv1a(h, &[b.label, b.n]);
                for (lo, hi) in b.lo.iter().zip(b.hi.iter()).take(usize::from(b.n)) {
                    h = fnv1a(h, &lo.to_bits().to_le_bytes());
                    h = fnv1a(h, &hi.to_bits().to_le_bytes());
                }
            }
        }
    }
    for q in abs.q_values() {
        h = fnv1a(h, &q.to_f32().to_bits().to_le_bytes());
    }
    h
}

/// Runs `episodes` training episodes of the trial whose streams are `streams` (as
/// [`Agent::run`]: evaluation every `eval_every`, refinement every `n_refine` but after the
/// last), handing `event` every [`Event`] as it happens and `line` every evaluation (right
/// after its event) and then the [`Summary`]; returns the summary. (`event` lets a device time
/// the phases: the time since the previous event is the event's.)
///
/// # Errors
/// [`EnvFault`] as [`Agent::run`] (a non-finite reward or observation).
pub fn run<V: Value, E: Env>(
    agent: &mut Agent<'_, V>,
    env: &mut E,
    streams: &mut Streams,
    episodes: u32,
    line: &mut dyn FnMut(Line),
    event: &mut dyn FnMut(&Event),
) -> Result<Summary, EnvFault> {
    agent.run(env, streams, episodes, |ev, _| {
        event(&ev);
        if let Event::Eval(episode, e) = ev {
            line(Line::Eval {
                episode,
                success_rate: e.success_rate,
                mean_return: e.mean_return,
            });
        }
    })?;
    let abs = agent.abstraction();
    let summary = Summary {
        episodes: agent.episodes(),
        states: abs.num_states() as u32,
        actions: abs.num_actions() as u32,
        nodes: abs.tree().len() as u32,
        apt_nodes: abs.apts().len() as u32,
        refine_full: agent.arena_full_events(),
        checksum: model_checksum(abs),
    };
    line(Line::Done(summary));
    Ok(summary)
}
