//! Policy export: the deployable greedy policy of a trained agent as a postcard blob.
//!
//! The blob format is documented (and read, without allocation) in
//! [`pearl_core::policy`]; here it is written with real `postcard` + serde on mirror structs
//! ([`PolicyDraft::to_bytes`]). The golden-bytes tests of both crates pin the writer and the
//! reader to the same bytes.
//!
//! What is exported (paper Alg. 1, greedy "act"; reference `Qtable.get_best_action`): the
//! SPA-CAT's splits renumbered breadth-first (the reader's canonical form), and for each leaf its
//! greedy abstract action — the label and parameter box of the arg-max Q abstract action. The
//! learner breaks Q ties uniformly at random on every decision; a deployed policy must be
//! deterministic, so the export takes the **first** maximum in the leaf's action order (the one
//! the learner picks when the maximum is unique). Q values, statistics and the APTs' inner
//! nodes are learning state and are not exported.

use std::collections::VecDeque;

use envs::any::{Domain, DomainOptions};
use pearl_core::abstraction::Abstraction;
use pearl_core::agent::Agent;
use pearl_core::apt::{ActionId, Sampling};
use pearl_core::math::{self as pmath, Value};
use pearl_core::policy::{
    CHECKSUM_VERSION, GREEDY_STUCK_ESCAPE, GREEDY_VERSION, MAGIC, MAX_SETTINGS,
};
use pearl_core::space::{ActionSpace, ParamKind, StateSpace, VarKind};
use pearl_core::tree::{MAX_AXIS_VARS, Node, NodeId};
use serde::Serialize;

// ------------------------------------------------------------------------------ the draft

/// One node of a [`PolicyDraft`], in the draft's (breadth-first) order.
#[derive(Clone, Debug, PartialEq)]
pub enum DraftNode {
    /// An abstract state and its greedy abstract action.
    Leaf {
        /// The action label.
        label: u8,
        /// Per parameter of the label: the box's lower bound.
        lo: Vec<f32>,
        /// Per parameter: the upper bound.
        hi: Vec<f32>,
        /// Per parameter: the upper bound is inclusive.
        closed: Vec<bool>,
    },
    /// An axis split: bit `i` of the child index is `s[vars[i]] ≥ thresholds[i]`.
    Axis {
        /// The split variables (1..=4).
        vars: Vec<u8>,
        /// The split values.
        thresholds: Vec<f32>,
        /// The first of the `2^vars.len()` children.
        first_child: u16,
    },
    /// A classifier split: child `predict(s)` of `n_children`.
    Classifier {
        /// Index into [`PolicyDraft::classifiers`].
        classifier: u32,
        /// The first of the children.
        first_child: u16,
        /// Number of children (= the classifier's classes).
        n_children: u8,
    },
    /// A random-Fourier-feature split (format version 2): child `predict(s)` of `n_children`.
    Rff {
        /// Index into [`PolicyDraft::rff`].
        classifier: u32,
        /// The first of the children.
        first_child: u16,
        /// Number of children (= the classifier's classes).
        n_children: u8,
    },
}

/// A compact linear classifier: only the used features and classes (cf.
/// [`pearl_core::svm::LinearClassifier`], whose prediction this reproduces exactly).
#[derive(Clone, Debug, PartialEq)]
pub struct DraftClassifier {
    /// The state variable of each feature.
    pub vars: Vec<u8>,
    /// Per feature: the offset subtracted.
    pub offset: Vec<f32>,
    /// Per feature: the scale multiplied.
    pub scale: Vec<f32>,
    /// Per class: one weight per feature.
    pub weights: Vec<Vec<f32>>,
    /// Per class: the bias.
    pub bias: Vec<f32>,
}

/// A compact random-Fourier-feature classifier (cf. [`pearl_core::svm::RffClassifier`], whose
/// prediction this reproduces exactly): the used features, random features and classes.
#[derive(Clone, Debug, PartialEq)]
pub struct DraftRff {
    /// The state variable of each input feature.
    pub vars: Vec<u8>,
    /// Per input feature: the offset subtracted.
    pub offset: Vec<f32>,
    /// Per input feature: the scale multiplied.
    pub scale: Vec<f32>,
    /// Per random feature: its frequency vector (one value per input feature).
    pub projection: Vec<Vec<f32>>,
    /// Per random feature: its phase.
    pub phase: Vec<f32>,
    /// The amplitude `√(2/D)` every cosine is multiplied by (stored so that the reader needs
    /// no square root and matches the learner's `f32` value bit for bit).
    pub amplitude: f32,
    /// Per class: one weight per random feature.
    pub weights: Vec<Vec<f32>>,
    /// Per class: the bias.
    pub bias: Vec<f32>,
}

impl DraftRff {
    /// The compact form of a learner's RFF classifier.
    pub fn from_classifier(clf: &pearl_core::svm::RffClassifier) -> DraftRff {
        let nf = usize::from(clf.n_features);
        let d = usize::from(clf.n_components);
        let nc = usize::from(clf.n_classes);
        DraftRff {
            vars: clf.vars[..nf].to_vec(),
            offset: clf.offset[..nf].to_vec(),
            scale: clf.scale[..nf].to_vec(),
            projection: clf.projection[..d]
                .iter()
                .map(|w| w[..nf].to_vec())
                .collect(),
            phase: clf.phase[..d].to_vec(),
            // The learner's expression (`RffClassifier::features`), evaluated the same way.
            amplitude: pmath::sqrtf(2.0 / d.max(1) as f32),
            weights: clf.weights[..nc].iter().map(|w| w[..d].to_vec()).collect(),
            bias: clf.bias[..nc].to_vec(),
        }
    }
}

/// An owned, editable policy: what [`PolicyDraft::to_bytes`] writes. Built from a trained
/// agent by [`PolicyDraft::from_abstraction`] or by hand (tests).
#[derive(Clone, Debug, PartialEq)]
pub struct PolicyDraft {
    /// Opaque domain tag ([`Domain::tag`]).
    pub domain: u8,
    /// Opaque domain settings ([`DomainOptions::settings_bytes`]).
    pub settings: Vec<u8>,
    /// Step cap of an episode.
    pub horizon: u32,
    /// The training's parameter sampling.
    pub sampling: Sampling,
    /// The state variables: kind and `f32` bounds.
    pub vars: Vec<(VarKind, f32, f32)>,
    /// Per label its parameters: kind and `f32` bounds.
    pub actions: Vec<Vec<(ParamKind, f32, f32)>>,
    /// The nodes, root first, children of each internal node contiguous and in breadth-first
    /// order.
    pub nodes: Vec<DraftNode>,
    /// The classifiers of classifier nodes.
    pub classifiers: Vec<DraftClassifier>,
    /// The classifiers of RFF nodes (a non-empty list makes the blob format version 2).
    pub rff: Vec<DraftRff>,
    /// The greedy episode escapes a stuck step ([`pearl_core::policy::Policy::stuck_escape`]):
    /// true makes the blob format version 4, false leaves it version 3.
    pub stuck_escape: bool,
}

/// Why a policy could not be exported.
#[derive(Debug)]
#[non_exhaustive]
pub enum ExportError {
    /// The abstraction has more nodes than the format's `u16` child indices address.
    TooManyNodes(usize),
    /// A leaf has no abstract action (an abstraction defect).
    LeafWithoutAction(u16),
    /// Settings longer than the format allows.
    SettingsTooLong(usize),
    /// postcard failed.
    Encode(postcard::Error),
    /// [`PolicyDraft::with_tried_leaves`] got an abstraction other than the draft's: the
    /// draft's node count, then the abstraction's.
    NotTheDraftsAbstraction(usize, usize),
}

impl std::fmt::Display for ExportError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ExportError::TooManyNodes(n) => write!(f, "{n} SPA-CAT nodes do not fit a policy"),
            ExportError::LeafWithoutAction(id) => write!(f, "leaf {id} has no abstract action"),
            ExportError::SettingsTooLong(n) => {
                write!(f, "{n} settings bytes (at most {MAX_SETTINGS})")
            }
            ExportError::Encode(e) => write!(f, "postcard: {e}"),
            ExportError::NotTheDraftsAbstraction(d, a) => write!(
                f,
                "the draft has {d} nodes and the abstraction {a}: pass the abstraction the \
                 draft was made from"
            ),
        }
    }
}

impl std::error::Error for ExportError {}

/// The deterministic greedy abstract action of `leaf`: the first maximum of Q in
/// [`Abstraction::actions`] order (the learner's `greedy` when the maximum is unique).
pub fn greedy_first<V: Value>(abs: &Abstraction<'_, V>, leaf: NodeId) -> Option<ActionId> {
    abs.greedy_first(leaf, None)
}

/// The leaf record of `leaf`: the box of its first maximum of Q ([`Abstraction::greedy_first`],
/// over the tried actions when `untried` is given).
fn leaf_node<V: Value>(
    abs: &Abstraction<'_, V>,
    values: &[V],
    leaf: NodeId,
    untried: Option<V>,
) -> Result<DraftNode, ExportError> {
    let b = abs
        .greedy_first_in(leaf, values, untried)
        .and_then(|a| abs.action_box(a))
        .ok_or(ExportError::LeafWithoutAction(leaf.0))?;
    let k = usize::from(b.n);
    Ok(DraftNode::Leaf {
        label: b.label,
        lo: b.lo[..k].to_vec(),
        hi: b.hi[..k].to_vec(),
        closed: b.closed[..k].to_vec(),
    })
}

/// The tree's nodes in breadth-first order: the new index of a node is its position.
fn breadth_first<V: Value>(abs: &Abstraction<'_, V>) -> Vec<NodeId> {
    let tree = abs.tree();
    let mut order: Vec<NodeId> = Vec::with_capacity(tree.len());
    let mut queue = VecDeque::from([NodeId::ROOT]);
    while let Some(id) = queue.pop_front() {
        order.push(id);
        if let Some(ch) = tree.children(id) {
            queue.extend(ch.iter());
        }
    }
    order
}

fn space_vars(space: &StateSpace) -> Vec<(VarKind, f32, f32)> {
    space
        .vars()
        .iter()
        .map(|v| (v.kind, v.low as f32, v.high as f32))
        .collect()
}

fn space_actions(space: &ActionSpace) -> Vec<Vec<(ParamKind, f32, f32)>> {
    space
        .actions()
        .iter()
        .map(|a| {
            a.params
                .iter()
                .map(|p| (p.kind, p.low as f32, p.high as f32))
                .collect()
        })
        .collect()
}

impl PolicyDraft {
    /// The greedy policy of `abs` over the given spaces, with the domain tag and settings,
    /// horizon and sampling to record. Nodes are renumbered breadth-first.
    ///
    /// # Errors
    /// [`ExportError::LeafWithoutAction`], [`ExportError::TooManyNodes`].
    pub fn from_abstraction<V: Value>(
        abs: &Abstraction<'_, V>,
        state: &StateSpace,
        actions: &ActionSpace,
        domain: u8,
        settings: Vec<u8>,
        horizon: u32,
        sampling: Sampling,
    ) -> Result<PolicyDraft, ExportError> {
        let tree = abs.tree();
        let order = breadth_first(abs);
        if order.len() > usize::from(u16::MAX) {
            return Err(ExportError::TooManyNodes(order.len()));
        }
        let mut nodes = Vec::with_capacity(order.len());
        let mut classifiers = Vec::new();
        let mut rff = Vec::new();
        // The children of the k-th internal node (in order) start right after all earlier
        // internal nodes' children.
        let mut next_child = 1usize;
        for &id in &order {
            let node = tree.node(id).copied().unwrap_or(Node::Empty);
            let draft = match node {
                Node::Axis {
                    n_vars, vars, mids, ..
                } => {
                    let m = usize::from(n_vars).min(MAX_AXIS_VARS);
                    let d = DraftNode::Axis {
                        vars: vars[..m].to_vec(),
                        thresholds: mids[..m].to_vec(),
                        first_child: next_child as u16,
                    };
                    next_child += 1 << m;
                    d
                }
                Node::Rff {
                    n_children,
                    classifier,
                    ..
                } => {
                    let clf = tree
                        .rff_classifiers()
                        .get(usize::from(classifier))
                        .ok_or(ExportError::LeafWithoutAction(id.0))?;
                    rff.push(DraftRff::from_classifier(clf));
                    let d = DraftNode::Rff {
                        classifier: (rff.len() - 1) as u32,
                        first_child: next_child as u16,
                        n_children,
                    };
                    next_child += usize::from(n_children);
                    d
                }
                Node::Classifier { n_children, .. } => {
                    let clf = tree
                        .classifier(id)
                        .ok_or(ExportError::LeafWithoutAction(id.0))?;
                    let nf = usize::from(clf.n_features);
                    let nc = usize::from(clf.n_classes);
                    classifiers.push(DraftClassifier {
                        vars: clf.vars[..nf].to_vec(),
                        offset: clf.offset[..nf].to_vec(),
                        scale: clf.scale[..nf].to_vec(),
                        weights: clf.weights[..nc].iter().map(|w| w[..nf].to_vec()).collect(),
                        bias: clf.bias[..nc].to_vec(),
                    });
                    let d = DraftNode::Classifier {
                        classifier: (classifiers.len() - 1) as u32,
                        first_child: next_child as u16,
                        n_children,
                    };
                    next_child += usize::from(n_children);
                    d
                }
                _ => leaf_node(abs, abs.q_values(), id, None)?,
            };
            nodes.push(draft);
        }
        Ok(PolicyDraft {
            domain,
            settings,
            horizon,
            sampling,
            vars: space_vars(state),
            actions: space_actions(actions),
            nodes,
            classifiers,
            rff,
            stuck_escape: false,
        })
    }

    /// The same policy with every leaf playing its best *tried* action, the choice of
    /// [`pearl_core::agent::AgentConfig::greedy_tried`]: the first maximum of Q over the leaf's
    /// actions whose Q is not `untried` (the agent's `q_init`), or over all of them when none
    /// is. `abs` must be the abstraction the draft was made from.
    ///
    /// # Errors
    /// [`ExportError::LeafWithoutAction`]; [`ExportError::NotTheDraftsAbstraction`] when the
    /// node counts differ.
    pub fn with_tried_leaves<V: Value>(
        self,
        abs: &Abstraction<'_, V>,
        untried: V,
    ) -> Result<PolicyDraft, ExportError> {
        self.with_leaves_by(abs, abs.q_values(), Some(untried))
    }

    /// The same policy with every leaf playing the first maximum of `values` (one per APT
    /// slot, as [`Abstraction::q_values`]; [`Abstraction::greedy_first_in`]) instead of Q:
    /// the average of [`pearl_core::agent::AgentConfig::greedy_average`]
    /// ([`pearl_core::agent::Agent::greedy_values`]), over the tried actions as
    /// [`PolicyDraft::with_tried_leaves`] when `untried` is given. `abs` must be the
    /// abstraction the draft was made from.
    ///
    /// # Errors
    /// As [`PolicyDraft::with_tried_leaves`].
    pub fn with_leaves_by<V: Value>(
        mut self,
        abs: &Abstraction<'_, V>,
        values: &[V],
        untried: Option<V>,
    ) -> Result<PolicyDraft, ExportError> {
        let order = breadth_first(abs);
        if order.len() != self.nodes.len() {
            return Err(ExportError::NotTheDraftsAbstraction(
                self.nodes.len(),
                order.len(),
            ));
        }
        for (slot, &id) in self.nodes.iter_mut().zip(&order) {
            if matches!(slot, DraftNode::Leaf { .. }) {
                *slot = leaf_node(abs, values, id, untried)?;
            }
        }
        Ok(self)
    }

    /// The postcard blob (format: [`pearl_core::policy`]): version 3, the RFF section (empty
    /// without RFF classifiers) and the CRC-32 trailer ([`pearl_core::checksum`]); version 4,
    /// with its `greedy` byte, when [`PolicyDraft::stuck_escape`] is set.
    ///
    /// # Errors
    /// [`ExportError::SettingsTooLong`], [`ExportError::TooManyNodes`], or a postcard error.
    pub fn to_bytes(&self) -> Result<Vec<u8>, ExportError> {
        if self.settings.len() > MAX_SETTINGS {
            return Err(ExportError::SettingsTooLong(self.settings.len()));
        }
        if self.nodes.len() > usize::from(u16::MAX) {
            return Err(ExportError::TooManyNodes(self.nodes.len()));
        }
        let mut wire = Wire {
            magic: MAGIC,
            version: if self.stuck_escape {
                GREEDY_VERSION
            } else {
                CHECKSUM_VERSION
            },
            domain: self.domain,
            settings: self.settings.clone(),
            horizon: self.horizon,
            sampling: match self.sampling {
                Sampling::Uniform => 0,
                Sampling::Midpoint => 1,
            },
            greedy: self.stuck_escape.then_some(GREEDY_STUCK_ESCAPE),
            vars: self
                .vars
                .iter()
                .map(|&(k, low, high)| WireBound {
                    kind: match k {
                        VarKind::Continuous => 0,
                        VarKind::Integer => 1,
                        VarKind::Flag => 2,
                    },
                    low,
                    high,
                })
                .collect(),
            actions: self
                .actions
                .iter()
                .map(|ps| {
                    ps.iter()
                        .map(|&(k, low, high)| WireBound {
                            kind: match k {
                                ParamKind::Real => 0,
                                ParamKind::Integer => 1,
                            },
                            low,
                            high,
                        })
                        .collect()
                })
                .collect(),
            nodes: Vec::with_capacity(self.nodes.len()),
            splits: Vec::new(),
            boxes: Vec::new(),
            classifiers: Vec::new(),
            cvars: Vec::new(),
            cvalues: Vec::new(),
        };
        let mut rffs = Vec::new();
        for node in &self.nodes {
            let rec = match node {
                DraftNode::Leaf {
                    label,
                    lo,
                    hi,
                    closed,
                } => {
                    let first = wire.boxes.len() as u32;
                    let mut bits = 0u8;
                    for (j, ((&l, &h), &c)) in lo.iter().zip(hi).zip(closed).enumerate() {
                        wire.boxes.push(l);
                        wire.boxes.push(h);
                        bits |= u8::from(c) << j;
                    }
                    WireNode {
                        tag: 0,
                        n: *label,
                        a: [bits, 0],
                        b: first.to_le_bytes(),
                    }
                }
                DraftNode::Axis {
                    vars,
                    thresholds,
                    first_child,
                } => {
                    let first = wire.splits.len() as u32;
                    for (&var, &threshold) in vars.iter().zip(thresholds) {
                        wire.splits.push(WireSplit { var, threshold });
                    }
                    WireNode {
                        tag: 1,
                        n: vars.len() as u8,
                        a: first_child.to_le_bytes(),
                        b: first.to_le_bytes(),
                    }
                }
                DraftNode::Classifier {
                    classifier,
                    first_child,
                    n_children,
                } => WireNode {
                    tag: 2,
                    n: *n_children,
                    a: first_child.to_le_bytes(),
                    b: classifier.to_le_bytes(),
                },
                DraftNode::Rff {
                    classifier,
                    first_child,
                    n_children,
                } => WireNode {
                    tag: 3,
                    n: *n_children,
                    a: first_child.to_le_bytes(),
                    b: classifier.to_le_bytes(),
                },
            };
            wire.nodes.push(rec);
        }
        for c in &self.classifiers {
            let vars0 = wire.cvars.len() as u32;
            let vals0 = wire.cvalues.len() as u32;
            wire.cvars.extend_from_slice(&c.vars);
            wire.cvalues.extend_from_slice(&c.offset);
            wire.cvalues.extend_from_slice(&c.scale);
            for w in &c.weights {
                wire.cvalues.extend_from_slice(w);
            }
            wire.cvalues.extend_from_slice(&c.bias);
            wire.classifiers.push(WireClassifier {
                n_features: c.vars.len() as u8,
                n_classes: c.bias.len() as u8,
                vars: vars0.to_le_bytes(),
                values: vals0.to_le_bytes(),
            });
        }
        for c in &self.rff {
            let vars0 = wire.cvars.len() as u32;
            let vals0 = wire.cvalues.len() as u32;
            wire.cvars.extend_from_slice(&c.vars);
            wire.cvalues.extend_from_slice(&c.offset);
            wire.cvalues.extend_from_slice(&c.scale);
            for w in &c.projection {
                wire.cvalues.extend_from_slice(w);
            }
            wire.cvalues.extend_from_slice(&c.phase);
            wire.cvalues.push(c.amplitude);
            for w in &c.weights {
                wire.cvalues.extend_from_slice(w);
            }
            wire.cvalues.extend_from_slice(&c.bias);
            rffs.push(WireRff {
                n_features: c.vars.len() as u8,
                n_components: c.phase.len() as u8,
                n_classes: c.bias.len() as u8,
                vars: vars0.to_le_bytes(),
                values: vals0.to_le_bytes(),
            });
        }
        let mut bytes = postcard::to_stdvec(&wire).map_err(ExportError::Encode)?;
        bytes.extend(postcard::to_stdvec(&rffs).map_err(ExportError::Encode)?);
        let crc = pearl_core::checksum::trailer(&bytes);
        bytes.extend_from_slice(&crc);
        Ok(bytes)
    }
}

/// A policy blob of an older format version (1 or 2, no checksum) rewritten as version 3 with
/// the same content: the version byte, the (empty) RFF section a version 1 blob lacks, and the
/// CRC-32 trailer. Version 3 and 4 blobs are returned unchanged. Only the framing changes, so the
/// policy acts exactly as before (the committed firmware blobs were upgraded this way).
///
/// # Errors
/// The [`pearl_core::policy::DecodeError`] of a blob that does not decode.
pub fn upgrade_policy(bytes: &[u8]) -> Result<Vec<u8>, pearl_core::policy::DecodeError> {
    let policy = pearl_core::policy::Policy::from_bytes(bytes)?;
    if policy.version() >= pearl_core::policy::CHECKSUM_VERSION {
        return Ok(bytes.to_vec());
    }
    // Versions 1..=3 are the one-byte varints 0x01..=0x03 right after the magic.
    let mut out = bytes.to_vec();
    if let Some(v) = out.get_mut(MAGIC.len()) {
        *v = CHECKSUM_VERSION as u8;
    }
    if policy.version() == 1 {
        out.push(0);
    }
    let crc = pearl_core::checksum::trailer(&out);
    out.extend_from_slice(&crc);
    Ok(out)
}

/// The deployable policy of a trained agent over `domain` with `opts` (recorded in the blob so
/// that `pearl rollout` needs nothing else), using the agent's horizon and sampling rule, its
/// [`pearl_core::agent::AgentConfig::stuck_escape`] (format version 4 when it is on) and its
/// [`pearl_core::agent::AgentConfig::greedy_tried`] (leaves play their best tried action). The
/// leaves store the arg-max of the values the agent's greedy policy plays
/// ([`Agent::greedy_values`]): the incumbent's under
/// [`pearl_core::agent::AgentConfig::guard_episodes`], the average under
/// [`pearl_core::agent::AgentConfig::greedy_average`], else Q.
///
/// # Errors
/// See [`PolicyDraft::from_abstraction`] and [`PolicyDraft::to_bytes`].
pub fn export_policy<V: Value>(
    agent: &Agent<'_, V>,
    domain: Domain,
    opts: &DomainOptions,
    state: &StateSpace,
    actions: &ActionSpace,
) -> Result<Vec<u8>, ExportError> {
    let cfg = agent.config();
    // The leaves follow the greedy policy's values whichever switch sets them (with Q itself
    // and no `untried`, the same leaves as `from_abstraction`'s).
    let untried = cfg.greedy_tried.then(|| V::from_f64(cfg.q_init));
    let mut draft = PolicyDraft::from_abstraction(
        agent.abstraction(),
        state,
        actions,
        domain.tag(),
        opts.settings_bytes().to_vec(),
        cfg.horizon,
        cfg.sampling,
    )?
    .with_leaves_by(agent.abstraction(), agent.greedy_values(), untried)?;
    draft.stuck_escape = cfg.stuck_escape;
    draft.to_bytes()
}

// ------------------------------------------------------------------------------ wire mirror

/// The postcard mirror of format versions 3 and 4 up to the RFF section and trailer, which
/// [`PolicyDraft::to_bytes`] appends (field order is the wire order; `greedy` is written in
/// version 4 only, as one raw byte).
#[derive(Serialize)]
struct Wire {
    magic: [u8; 4],
    version: u16,
    domain: u8,
    settings: Vec<u8>,
    horizon: u32,
    sampling: u8,
    #[serde(skip_serializing_if = "Option::is_none", serialize_with = "raw_u8")]
    greedy: Option<u8>,
    vars: Vec<WireBound>,
    actions: Vec<Vec<WireBound>>,
    nodes: Vec<WireNode>,
    splits: Vec<WireSplit>,
    boxes: Vec<f32>,
    classifiers: Vec<WireClassifier>,
    cvars: Vec<u8>,
    cvalues: Vec<f32>,
}

/// `Some(b)` as the byte `b` (postcard would tag an `Option`); `None` is skipped before this.
fn raw_u8<S: serde::Serializer>(v: &Option<u8>, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_u8(v.unwrap_or(0))
}

#[derive(Serialize)]
struct WireBound {
    kind: u8,
    low: f32,
    high: f32,
}

#[derive(Serialize)]
struct WireNode {
    tag: u8,
    n: u8,
    a: [u8; 2],
    b: [u8; 4],
}

#[derive(Serialize)]
struct WireSplit {
    var: u8,
    threshold: f32,
}

#[derive(Serialize)]
struct WireRff {
    n_features: u8,
    n_components: u8,
    n_classes: u8,
    vars: [u8; 4],
    values: [u8; 4],
}

#[derive(Serialize)]
struct WireClassifier {
    n_features: u8,
    n_classes: u8,
    vars: [u8; 4],
    values: [u8; 4],
}

/// The configuration of a run directory (`config.toml`); also read by [`crate::resume`].
pub(crate) fn run_config(
    run_dir: &std::path::Path,
) -> Result<crate::config::Config, crate::error::HostError> {
    use crate::error::HostError;
    let path = run_dir.join("config.toml");
    let text = std::fs::read_to_string(&path).map_err(|e| HostError::io("read", &path, e))?;
    let origin = crate::config::Origin::File {
        path: path.clone(),
        line: None,
    };
    Ok(crate::config::Config::from_toml_str(&text, origin)?)
}

/// Refuses `--trial K` unless `run_dir` is a run directory that holds trial K finished: a
/// checkpoint of a trial that was never part of the run would silently re-run a new one.
fn check_trial(run_dir: &std::path::Path, trial: u64) -> Result<(), crate::error::HostError> {
    if !run_dir.join(crate::output::CONFIG_FILE).is_file() {
        return Err(crate::error::HostError::Usage(format!(
            "{} is not a pearl run directory: it has no {}; pass a directory `pearl train` wrote",
            run_dir.display(),
            crate::output::CONFIG_FILE
        )));
    }
    let trials = crate::output::list_trials(run_dir)?;
    if trials.done.iter().any(|&(k, _)| k == trial) {
        return Ok(());
    }
    let list = |ks: Vec<u64>| {
        if ks.is_empty() {
            "none".to_string()
        } else {
            ks.iter().map(u64::to_string).collect::<Vec<_>>().join(", ")
        }
    };
    let done = list(trials.done.iter().map(|&(k, _)| k).collect());
    let state = if trials.unfinished.contains(&trial) {
        "is not finished"
    } else {
        "is not part of the run"
    };
    Err(crate::error::HostError::Usage(format!(
        "--trial {trial}: trial {trial} {state} in {} (finished trials: {done}{}); pass one of \
         the finished trials",
        run_dir.display(),
        if trials.unfinished.is_empty() {
            String::new()
        } else {
            format!("; unfinished: {}", list(trials.unfinished.clone()))
        }
    )))
}

/// `pearl export`: validates the trial's `policy.bin` (or `model.bin`) and writes it to `--out`;
/// with `--kind checkpoint`, re-runs the trial deterministically to the refinement boundary after
/// `--episode` and writes its resumable learning state.
///
/// # Errors
/// A [`crate::error::HostError`] naming the file that is missing, unreadable or invalid, or the
/// episode that is not a refinement boundary.
pub fn run(args: &crate::cli::ExportArgs) -> Result<(), crate::error::HostError> {
    use crate::error::HostError;
    crate::output::check_out_file(&args.out, "--out")?;
    check_trial(&args.run_dir, args.trial)?;
    if args.kind == crate::cli::ExportKind::Checkpoint {
        let cfg = run_config(&args.run_dir)?;
        let b = args
            .episode
            .ok_or_else(|| HostError::Usage("--kind checkpoint needs --episode B".into()))?;
        if cfg.n_refine == 0 || b % cfg.n_refine != 0 || b == 0 || b >= cfg.episodes {
            return Err(HostError::Usage(format!(
                "--episode {b}: a checkpoint is taken at a refinement boundary, a multiple of \
                 n_refine = {} below the trial's {} episodes",
                cfg.n_refine, cfg.episodes
            )));
        }
        let out = crate::trial::run_trial_until(&cfg, args.trial, b, &mut |_| {})
            .map_err(|e| HostError::Usage(e.to_string()))?;
        let (_, bytes) = out
            .artifacts
            .iter()
            .find(|(name, _)| name == crate::trial::MODEL_FILE)
            .ok_or_else(|| HostError::Usage("the trial wrote no model".into()))?;
        eprintln!(
            "checkpoint of trial {} after episode {b}: {} bytes",
            args.trial,
            bytes.len()
        );
        return crate::output::write_atomic(&args.out, bytes);
    }
    let dir = crate::output::trial_dir(&args.run_dir, args.trial);
    let name = match args.kind {
        crate::cli::ExportKind::Policy => crate::trial::POLICY_FILE,
        crate::cli::ExportKind::Model | crate::cli::ExportKind::Checkpoint => {
            crate::trial::MODEL_FILE
        }
    };
    let path = dir.join(name);
    let bytes = std::fs::read(&path).map_err(|e| HostError::io("read", &path, e))?;
    match args.kind {
        crate::cli::ExportKind::Policy => {
            let policy = pearl_core::policy::Policy::from_bytes(&bytes)
                .map_err(|e| HostError::parse(&path, None, e.to_string()))?;
            eprintln!(
                "{}: policy with {} abstract states ({} nodes, depth {}), {} bytes",
                path.display(),
                policy.num_leaves(),
                policy.num_nodes(),
                policy.depth(),
                bytes.len()
            );
        }
        crate::cli::ExportKind::Model | crate::cli::ExportKind::Checkpoint => {
            let model = crate::model::ModelDump::from_bytes(&bytes)
                .map_err(|e| HostError::parse(&path, None, e))?;
            eprintln!(
                "{}: model of {} {} trial {} ({} nodes, {} APT nodes), {} bytes",
                path.display(),
                model.domain,
                model.variant,
                model.trial,
                model.nodes.len(),
                model.apt.len(),
                bytes.len()
            );
        }
    }
    crate::output::write_atomic(&args.out, &bytes)
}
