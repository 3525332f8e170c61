//! `pearl tree`: a trial's SPA-CAT with its APTs (paper Fig. "spacat3", "Illustration of a
//! SPA-CAT") as a Graphviz DOT graph, from `trial_<k>/model.bin` ([`ModelDump`]).
//!
//! - Internal SPA-CAT nodes (boxes) show their split: the axis variables and thresholds
//!   (`s0 ≥ 0.5`: child bit `i` is set when `s[var_i] ≥ threshold_i`, as
//!   [`pearl_core::tree::Node::Axis`]) or "classifier, n classes" with the classifier's
//!   variables.
//! - SPA-CAT leaves (abstract states) show their state box.
//! - Under each leaf hang its APTs, one per action label (paper §"State and Action
//!   Abstractions"): every APT node with its parameter box, APT leaves (abstract actions) with
//!   their Q value; the greedy abstract action — the first maximum of Q in the leaf's action
//!   order, as the exported policy takes it (`export::greedy_first`), or of the values the
//!   greedy policy plays instead, the Q averages of `plus.greedy_average` or the incumbent of
//!   `plus.guard_episodes` ([`ModelDump::greedy_values`]) — is filled. Where those are not Q,
//!   every abstract action shows its greedy value too.
//!
//! [`AptNode`] keeps its parameter box private (only
//! `AptForest::param_box` reads it, and a forest cannot be rebuilt from a dump), so the boxes
//! are read through the node's serde form ([`apt_view`]).

use std::fmt::Write as _;
use std::fs;
use std::path::Path;

use pearl_core::apt::AptNode;
use pearl_core::math;
use pearl_core::space::{MAX_PARAMS, MAX_STATE_VARS, VarKind};
use pearl_core::tree::{MAX_AXIS_VARS, Node};
use serde::Deserialize;

use crate::cli::TreeArgs;
use crate::error::HostError;
use crate::model::ModelDump;
use crate::output;
use crate::trial::MODEL_FILE;

/// The names of a domain's state variables, as the domains' documentation names them (Office
/// and Transport `s0` horizontal, `s1` vertical), `s<i>` where the domain is unknown.
pub fn var_names(domain: &str, n: usize) -> Vec<String> {
    let named: &[&str] = match domain {
        "office" => &["s0", "s1", "coffee", "mail"],
        "transport" => &["s0", "s1", "package", "city"],
        "pinball" => &["x", "y", "xdot", "ydot"],
        _ => &[],
    };
    (0..n)
        .map(|i| {
            named
                .get(i)
                .map_or_else(|| format!("s{i}"), |s| s.to_string())
        })
        .collect()
}

/// The name of action `label` in the model's domain (`envs::any::Domain::action_name`), or
/// `label <l>` for an unknown domain.
pub fn action_name(domain: &str, label: u8) -> String {
    match envs::any::Domain::from_name(domain) {
        Some(d) => d.action_name(label).to_string(),
        None => format!("label {label}"),
    }
}

/// An APT node's fields, read through its serde form.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
pub struct AptView {
    /// Per parameter: lower bound.
    pub lo: [f32; MAX_PARAMS],
    /// Per parameter: upper bound.
    pub hi: [f32; MAX_PARAMS],
    /// Parent index (`u32::MAX` for a root).
    pub parent: u32,
    /// First child index.
    pub first_child: u32,
    /// The owning SPA-CAT node.
    pub owner: u16,
    /// The action label.
    pub label: u8,
    /// Bits 0–1 split parameters, 2–3 closed upper bounds, 7 used (`pearl_core::apt`).
    pub flags: u8,
}

impl AptView {
    /// Whether parameter `j`'s upper bound is closed.
    pub fn closed(&self, j: usize) -> bool {
        j < MAX_PARAMS && self.flags & (1 << (2 + j)) != 0
    }
}

/// The fields of `node` (its box and links), `None` if its serde form is not the expected one.
pub fn apt_view(node: &AptNode) -> Option<AptView> {
    serde_json::to_value(node)
        .ok()
        .and_then(|v| serde_json::from_value(v).ok())
}

/// A state box: per variable `[lo, hi)`, or `[lo, hi]` where `closed`.
#[derive(Clone, Debug, PartialEq)]
pub struct BoxBounds {
    /// Lower bounds.
    pub lo: Vec<f32>,
    /// Upper bounds.
    pub hi: Vec<f32>,
    /// Closed upper bounds (the space's own bound).
    pub closed: Vec<bool>,
}

impl BoxBounds {
    /// Whether the box holds the value `x` on variable `v`.
    pub fn holds(&self, v: usize, x: f32) -> bool {
        match (self.lo.get(v), self.hi.get(v), self.closed.get(v)) {
            (Some(&lo), Some(&hi), Some(&c)) => x >= lo && (x < hi || (c && x <= hi)),
            _ => false,
        }
    }
}

/// The box of every SPA-CAT node of `model` (index = node id; `None` for empty or unreachable
/// slots), top-down from the root box (the state space, every upper bound closed): child `c`
/// of an axis split gets `[mid, hi)` on variable `vars[i]` where bit `i` of `c` is set and
/// `[lo, mid)` where it is not (`SpaCat::state_box`); classifier children share their parent's
/// box.
pub fn state_boxes(model: &ModelDump) -> Vec<Option<BoxBounds>> {
    let n = model.state_space.len().min(MAX_STATE_VARS);
    let vars = model.state_space.vars();
    let root = BoxBounds {
        lo: vars.iter().take(n).map(|v| v.low as f32).collect(),
        hi: vars.iter().take(n).map(|v| v.high as f32).collect(),
        closed: vec![true; n],
    };
    let mut out: Vec<Option<BoxBounds>> = vec![None; model.nodes.len()];
    if model.nodes.is_empty() {
        return out;
    }
    let mut stack = vec![(0usize, root)];
    while let Some((id, b)) = stack.pop() {
        match model.nodes.get(id) {
            Some(Node::Axis {
                first_child,
                n_vars,
                vars,
                mids,
                ..
            }) => {
                let k = usize::from(*n_vars).min(MAX_AXIS_VARS);
                for c in 0..(1usize << k) {
                    let mut cb = b.clone();
                    for i in 0..k {
                        let v = usize::from(vars[i]);
                        if v >= n {
                            continue;
                        }
                        if c & (1 << i) != 0 {
                            cb.lo[v] = cb.lo[v].max(mids[i]);
                        } else if mids[i] <= cb.hi[v] {
                            cb.hi[v] = mids[i];
                            cb.closed[v] = false;
                        }
                    }
                    let child = first_child.index() + c;
                    if child > id && child < model.nodes.len() {
                        stack.push((child, cb));
                    }
                }
            }
            Some(
                Node::Classifier {
                    first_child,
                    n_children,
                    ..
                }
                | Node::Rff {
                    first_child,
                    n_children,
                    ..
                },
            ) => {
                for c in 0..usize::from(*n_children) {
                    let child = first_child.index() + c;
                    if child > id && child < model.nodes.len() {
                        stack.push((child, b.clone()));
                    }
                }
            }
            _ => {}
        }
        if let Some(slot) = out.get_mut(id) {
            *slot = Some(b);
        }
    }
    out
}

/// The SPA-CAT leaves of `model` (node ids, ascending).
pub fn leaves(model: &ModelDump) -> Vec<usize> {
    (0..model.nodes.len())
        .filter(|&i| model.nodes[i].is_leaf())
        .collect()
}

/// The abstract actions (APT leaves) of SPA-CAT leaf `leaf`: the APTs of its labels in label
/// order, each depth first with children in order (`AptForest::leaves`).
pub fn leaf_actions(model: &ModelDump, leaf: usize) -> Vec<usize> {
    let Some(Node::Leaf { data, .. }) = model.nodes.get(leaf) else {
        return Vec::new();
    };
    if data.first_action.0 == u32::MAX {
        return Vec::new();
    }
    let mut out = Vec::new();
    for l in 0..model.action_space.len() {
        let root = data.first_action.index().saturating_add(l);
        apt_leaves_under(model, root, &mut out);
    }
    out
}

fn apt_leaves_under(model: &ModelDump, root: usize, out: &mut Vec<usize>) {
    let mut stack = vec![root];
    while let Some(a) = stack.pop() {
        let Some(node) = model.apt.get(a) else {
            continue;
        };
        match node.children() {
            Some(ch) => {
                // Push in reverse so that children come out in order.
                let first = ch.first.index();
                for c in (first..first.saturating_add(ch.len as usize)).rev() {
                    if c > a {
                        stack.push(c);
                    }
                }
            }
            None if node.is_leaf() => out.push(a),
            None => {}
        }
    }
}

/// The greedy abstract action of SPA-CAT leaf `leaf`: the first maximum of the model's greedy
/// values ([`ModelDump::greedy_values`]: Q, or its averages under `plus.greedy_average`) over
/// [`leaf_actions`] (as `export::greedy_first`, i.e. the deployed policy's choice).
pub fn greedy_action(model: &ModelDump, leaf: usize) -> Option<usize> {
    first_max(model, leaf, None)
}

/// The greedy abstract action of leaf `leaf` under `plus.greedy_tried` (pearl-core's
/// `Abstraction::greedy_first` with `untried = Some(q_init)`, the exported policy's choice for
/// such a run): the first maximum of Q over the leaf's *tried* actions, those whose Q is not
/// `q_init`; [`greedy_action`] when no action of the leaf is tried.
pub fn greedy_tried_action(model: &ModelDump, leaf: usize, q_init: f32) -> Option<usize> {
    first_max(model, leaf, Some(q_init)).or_else(|| greedy_action(model, leaf))
}

/// The first maximum of the greedy values over the leaf's actions, those with value
/// `untried` left out.
fn first_max(model: &ModelDump, leaf: usize, untried: Option<f32>) -> Option<usize> {
    let values = model.greedy_values();
    let mut best: Option<(usize, f32)> = None;
    for a in leaf_actions(model, leaf) {
        let q = values.get(a).copied().unwrap_or(f32::NAN);
        if untried == Some(q) {
            continue;
        }
        if best.is_none_or(|(_, b)| q > b) {
            best = Some((a, q));
        }
    }
    best.map(|(a, _)| a)
}

/// Options of [`to_dot`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DotOptions {
    /// Keep only the first N SPA-CAT leaves by node id (and their ancestors).
    pub max_leaves: Option<usize>,
    /// Keep only SPA-CAT nodes down to this depth (root 0).
    pub max_depth: Option<usize>,
    /// The run's `plus.q_init` when its `plus.greedy_tried` is on: the highlighted greedy
    /// action is then [`greedy_tried_action`]'s, as in the exported policy. `None`:
    /// [`greedy_action`]'s.
    pub greedy_tried: Option<f32>,
}

/// The DOT graph and what it holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Dot {
    /// The DOT text.
    pub text: String,
    /// SPA-CAT leaves in the model.
    pub leaves: usize,
    /// SPA-CAT leaves drawn.
    pub shown_leaves: usize,
    /// APT leaves (abstract actions) drawn.
    pub shown_actions: usize,
    /// Whether an option cut the tree.
    pub cut: bool,
}

fn fmt_num(x: f32) -> String {
    let s = format!("{x:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

/// `[lo, hi)` (or `[lo, hi]`) as text; for an integer parameter or variable its integers
/// `{first..last}`. The bounds come from a model file, so any `f32` is possible: the float to
/// integer casts saturate (NaN gives 0) and `last` is computed with saturating arithmetic (a
/// bound at or below `i64::MIN` once overflowed here).
fn interval(lo: f32, hi: f32, closed: bool, integer: bool) -> String {
    if integer {
        // The integers of [lo, hi) or [lo, hi].
        let first = math::ceil(f64::from(lo)) as i64;
        let floor_hi = math::floor(f64::from(hi));
        let last = if closed || floor_hi != f64::from(hi) {
            floor_hi as i64
        } else {
            (floor_hi as i64).saturating_sub(1)
        };
        if first == last {
            format!("{{{first}}}")
        } else {
            format!("{{{first}..{last}}}")
        }
    } else {
        format!(
            "[{}, {}{}",
            fmt_num(lo),
            fmt_num(hi),
            if closed { "]" } else { ")" }
        )
    }
}

fn esc(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

/// The DOT graph of `model` under `opts`.
pub fn to_dot(model: &ModelDump, opts: &DotOptions) -> Dot {
    let names = var_names(&model.domain, model.state_space.len());
    let boxes = state_boxes(model);
    let all_leaves = leaves(model);
    let n = model.nodes.len();
    // Depth of every reachable node.
    let mut depth = vec![usize::MAX; n];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
    if n > 0 {
        depth[0] = 0;
    }
    for id in 0..n {
        let range = match model.nodes[id] {
            Node::Axis {
                first_child,
                n_vars,
                ..
            } => Some((
                first_child.index(),
                1usize << usize::from(n_vars).min(MAX_AXIS_VARS),
            )),
            Node::Classifier {
                first_child,
                n_children,
                ..
            }
            | Node::Rff {
                first_child,
                n_children,
                ..
            } => Some((first_child.index(), usize::from(n_children))),
            _ => None,
        };
        if let Some((first, len)) = range {
            for c in first..(first + len).min(n) {
                if c > id {
                    children[id].push(c);
                    if depth[id] != usize::MAX {
                        depth[c] = depth[id] + 1;
                    }
                }
            }
        }
    }
    // Which nodes to keep.
    let mut keep = vec![false; n];
    let mut cut = false;
    let depth_ok = |id: usize| opts.max_depth.is_none_or(|m| depth[id] <= m);
    let reachable_leaves: Vec<usize> = all_leaves
        .iter()
        .copied()
        .filter(|&l| depth[l] != usize::MAX)
        .collect();
    let mut kept_leaves = 0usize;
    for &l in &reachable_leaves {
        if opts.max_leaves.is_some_and(|m| kept_leaves >= m) || !depth_ok(l) {
            cut = true;
            continue;
        }
        kept_leaves += 1;
        // Keep the leaf and its ancestors.
        let mut cur = Some(l);
        while let Some(c) = cur {
            if keep[c] {
                break;
            }
            keep[c] = true;
            cur = model.nodes[c]
                .parent()
                .map(|p| p.index())
                .filter(|&p| p < c);
        }
    }
    if opts.max_depth.is_some() {
        // Internal nodes at the depth limit are kept even without kept leaves below.
        for (id, node) in model.nodes.iter().enumerate() {
            if depth[id] != usize::MAX && depth_ok(id) && !node.is_leaf() {
                let mut cur = Some(id);
                while let Some(c) = cur {
                    keep[c] = true;
                    cur = model.nodes[c]
                        .parent()
                        .map(|p| p.index())
                        .filter(|&p| p < c);
                }
            }
        }
    }

    let mut t = String::new();
    let _ = writeln!(t, "digraph spacat {{");
    let _ = writeln!(
        t,
        "  // pearl tree: {} {} trial {} after {} episodes: {} SPA-CAT nodes, {} leaves",
        model.domain,
        model.variant,
        model.trial,
        model.episodes,
        model
            .nodes
            .iter()
            .filter(|x| !matches!(x, Node::Empty))
            .count(),
        all_leaves.len()
    );
    let _ = writeln!(t, "  rankdir=TB;");
    let _ = writeln!(t, "  node [fontname=\"DejaVu Sans\", fontsize=10];");
    let _ = writeln!(
        t,
        "  label=\"{} {}, trial {}, {} episodes: {} abstract states\"; labelloc=t;",
        esc(&model.domain),
        esc(&model.variant),
        model.trial,
        model.episodes,
        all_leaves.len()
    );
    if cut {
        let _ = writeln!(
            t,
            "  cut [shape=note, label=\"cut: {} of {} leaves shown{}{}\"];",
            kept_leaves,
            all_leaves.len(),
            opts.max_leaves
                .map_or_else(String::new, |m| format!(", --max-leaves {m}")),
            opts.max_depth
                .map_or_else(String::new, |m| format!(", --max-depth {m}"))
        );
    }
    let mut shown_actions = 0usize;
    for id in 0..n {
        if !keep[id] {
            continue;
        }
        match &model.nodes[id] {
            Node::Axis {
                n_vars, vars, mids, ..
            } => {
                let k = usize::from(*n_vars).min(MAX_AXIS_VARS);
                let tests: Vec<String> = (0..k)
                    .map(|i| {
                        let v = usize::from(vars[i]);
                        let name = names.get(v).cloned().unwrap_or_else(|| format!("s{v}"));
                        format!("bit {i}: {name} ≥ {}", fmt_num(mids[i]))
                    })
                    .collect();
                let _ = writeln!(
                    t,
                    "  n{id} [shape=box, label=\"node {id}: axis split\\n{}\"];",
                    esc(&tests.join("\\n")).replace("\\\\n", "\\n")
                );
            }
            Node::Classifier {
                n_children,
                classifier,
                ..
            } => {
                let on = model
                    .classifiers
                    .get(usize::from(*classifier))
                    .map(|c| {
                        c.vars
                            .iter()
                            .take(usize::from(c.n_features))
                            .map(|&v| {
                                names
                                    .get(usize::from(v))
                                    .cloned()
                                    .unwrap_or_else(|| format!("s{v}"))
                            })
                            .collect::<Vec<_>>()
                            .join(", ")
                    })
                    .unwrap_or_default();
                let _ = writeln!(
                    t,
                    "  n{id} [shape=box, style=rounded, label=\"node {id}: classifier, {n_children} classes\\non {}\"];",
                    esc(&on)
                );
            }
            Node::Rff { n_children, .. } => {
                let _ = writeln!(
                    t,
                    "  n{id} [shape=box, style=rounded, label=\"node {id}: RFF classifier (RBF approximation), {n_children} classes\"];"
                );
            }
            Node::Leaf { .. } => {
                let bx = boxes.get(id).and_then(Option::as_ref);
                let mut lines = vec![format!("leaf {id}")];
                if let Some(b) = bx {
                    for (v, var) in model.state_space.vars().iter().enumerate() {
                        let (Some(&lo), Some(&hi), Some(&c)) =
                            (b.lo.get(v), b.hi.get(v), b.closed.get(v))
                        else {
                            continue;
                        };
                        // Whole-range variables are left out to keep labels short.
                        if lo <= var.low as f32 && hi >= var.high as f32 && c {
                            continue;
                        }
                        let integer = !matches!(var.kind, VarKind::Continuous);
                        let name = names.get(v).cloned().unwrap_or_else(|| format!("s{v}"));
                        lines.push(format!("{name} ∈ {}", interval(lo, hi, c, integer)));
                    }
                }
                let _ = writeln!(
                    t,
                    "  n{id} [shape=ellipse, style=filled, fillcolor=\"#dbe9f6\", label=\"{}\"];",
                    esc(&lines.join("\n")).replace('\n', "\\n")
                );
                shown_actions += write_apts(&mut t, model, id, opts.greedy_tried);
            }
            Node::Empty => {}
        }
        for &c in &children[id] {
            if keep[c] {
                let _ = writeln!(t, "  n{id} -> n{c};");
            }
        }
        if !model.nodes[id].is_leaf() && children[id].iter().any(|&c| !keep[c]) {
            let hidden = children[id].iter().filter(|&&c| !keep[c]).count();
            let _ = writeln!(
                t,
                "  cut{id} [shape=plaintext, label=\"… {hidden} subtree(s) cut\"];\n  n{id} -> cut{id} [style=dotted];"
            );
        }
    }
    let _ = writeln!(t, "}}");
    Dot {
        text: t,
        leaves: all_leaves.len(),
        shown_leaves: kept_leaves,
        shown_actions,
        cut,
    }
}

/// Write the APTs of leaf `leaf`; returns the number of APT leaves written.
fn write_apts(t: &mut String, model: &ModelDump, leaf: usize, tried: Option<f32>) -> usize {
    let Some(Node::Leaf { data, .. }) = model.nodes.get(leaf) else {
        return 0;
    };
    if data.first_action.0 == u32::MAX {
        return 0;
    }
    let greedy = match tried {
        Some(q_init) => greedy_tried_action(model, leaf, q_init),
        None => greedy_action(model, leaf),
    };
    let mut count = 0;
    for l in 0..model.action_space.len() {
        let root = data.first_action.index().saturating_add(l);
        let spec = model.action_space.actions().get(l);
        let mut stack = vec![root];
        let mut first = true;
        while let Some(a) = stack.pop() {
            let Some(node) = model.apt.get(a) else {
                continue;
            };
            let view = apt_view(node);
            let name = action_name(&model.domain, node.label());
            let mut label = if first {
                name.to_string()
            } else {
                format!("{name} #{a}")
            };
            if let (Some(v), Some(spec)) = (view, spec) {
                for (j, p) in spec.params.iter().enumerate().take(MAX_PARAMS) {
                    let integer = matches!(p.kind, pearl_core::space::ParamKind::Integer);
                    label.push_str(&format!(
                        "\\n{}",
                        interval(v.lo[j], v.hi[j], v.closed(j), integer)
                    ));
                }
            }
            let leafy = node.is_leaf();
            if leafy {
                count += 1;
                let q = model.q.get(a).copied().unwrap_or(f32::NAN);
                label.push_str(&format!("\\nQ = {q:.3}"));
                if model.greedy_is_not_q() {
                    // The highlighted choice is the arg-max of these, not of Q.
                    let v = model.greedy_values().get(a).copied().unwrap_or(f32::NAN);
                    label.push_str(&format!("\\ngreedy value = {v:.3}"));
                }
            }
            let style = if Some(a) == greedy {
                ", style=\"filled,bold\", fillcolor=\"#f4c542\", penwidth=2"
            } else if leafy {
                ", style=filled, fillcolor=\"#eeeeee\""
            } else {
                ""
            };
            let _ = writeln!(
                t,
                "  a{a} [shape=box, fontsize=9, label=\"{}\"{style}];",
                esc(&label).replace("\\\\n", "\\n")
            );
            if first {
                let _ = writeln!(t, "  n{leaf} -> a{a} [style=dashed, arrowhead=none];");
            } else if let Some(p) = node.parent() {
                let _ = writeln!(t, "  a{} -> a{a};", p.index());
            }
            first = false;
            if let Some(ch) = node.children() {
                let first = ch.first.index();
                for c in (first..first.saturating_add(ch.len as usize)).rev() {
                    if c > a {
                        stack.push(c);
                    }
                }
            }
        }
    }
    count
}

/// Read `RUN/trial_<k>/model.bin` ([`ModelDump::from_bytes`]: checksum, then the structure,
/// so that the walks here run on a tree and end in time linear in the model's size).
///
/// # Errors
/// The file cannot be read or is not a model file.
pub fn read_model(run: &Path, trial: u64) -> Result<ModelDump, HostError> {
    let path = output::trial_dir(run, trial).join(MODEL_FILE);
    let bytes = fs::read(&path).map_err(|e| HostError::io("read", &path, e))?;
    ModelDump::from_bytes(&bytes).map_err(|m| HostError::parse(&path, None, m))
}

/// Run `pearl tree`.
///
/// # Errors
/// The model cannot be read or the DOT file cannot be written.
pub fn run(args: &TreeArgs) -> Result<Dot, HostError> {
    let model = read_model(&args.run, args.trial)?;
    // The run's greedy rule, from its config.toml (a model without one beside it: the plain
    // arg-max).
    let greedy_tried = if args.run.join(output::CONFIG_FILE).is_file() {
        let cfg = output::read_config(&args.run)?;
        cfg.plus.greedy_tried.then_some(cfg.plus.q_init as f32)
    } else {
        None
    };
    let dot = to_dot(
        &model,
        &DotOptions {
            max_leaves: args.max_leaves,
            max_depth: args.max_depth,
            greedy_tried,
        },
    );
    output::write_atomic(&args.out, dot.text.as_bytes())?;
    println!(
        "wrote {}: {} of {} SPA-CAT leaves, {} abstract actions{}",
        args.out.display(),
        dot.shown_leaves,
        dot.leaves,
        dot.shown_actions,
        if dot.cut { " (cut)" } else { "" }
    );
    Ok(dot)
}

#[cfg(test)]
mod tests {
    use super::interval;

    #[test]
    fn integer_intervals_of_any_bounds() {
        assert_eq!(interval(0.0, 3.0, false, true), "{0..2}");
        assert_eq!(interval(0.0, 3.0, true, true), "{0..3}");
        assert_eq!(interval(2.0, 2.5, false, true), "{2}");
        // Bounds at or past i64's range (a crafted model): saturated, no overflow.
        assert_eq!(
            interval(f32::NEG_INFINITY, -1e30, false, true),
            format!("{{{}}}", i64::MIN)
        );
        assert_eq!(
            interval(-1e30, f32::INFINITY, false, true),
            format!("{{{}..{}}}", i64::MIN, i64::MAX - 1)
        );
        assert_eq!(interval(f32::NAN, f32::NAN, false, true), "{0}");
        assert_eq!(interval(0.0, 0.5, false, false), "[0, 0.5)");
    }
}
