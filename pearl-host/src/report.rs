//! `pearl report`: the paper's results section from finished run directories — a Markdown
//! report (`OUT/README.md`) with the learning-curve figure (paper Fig. "result_supp"), the β
//! ablation figure (Fig. "results_ablation"), the final abstraction sizes beside the paper's
//! table "Abstraction sizes" (`tab:abstraction_sizes`), the wall time per trial beside the
//! paper's "Runtime comparison" (`tab:runtimes`), and the episodes needed to reach greedy
//! success 0.5 and 0.9.
//!
//! Run directories (or their compact copies, [`crate::compact`]) are grouped by their full
//! `config.toml`: directories with equal configurations are shards of one experiment, merged by
//! trial index with [`Experiment::open`]. Experiments of different configurations may stand side
//! by side (two preset families, a `--set` override): each is labelled by what its configuration
//! changes that the others do not share ([`labels`]). A section of paired tests compares, per
//! domain, every two experiments that differ in one thing (the variant, β, the preset family or
//! one key) by the Wilcoxon signed-rank test over trials paired by index ([`crate::stats`]).
//! Whatever is missing — a domain without runs, an ablation not run — is said in the report,
//! never filled in.
//!
//! Everything in the report comes from the per-trial data (`done.json`, `eval.csv`, the
//! episodes in blocks of 100, `summary.json`'s git commit): nothing depends on the machine, the
//! paths or the time of generation, so the report made from a compact copy is byte-identical.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::cli::ReportArgs;
use crate::config::{
    Algo, BetaMode, Config, Domain, HYAR_SHARED_KEYS, MPDQN_SHARED_KEYS, Origin, Variant,
};
use crate::error::HostError;
use crate::output::{self, Experiment};
use crate::plot::{self, Curve, Figure, Series};
use crate::presets::{self, Family};
use crate::stats;
use crate::trial::EvalRecord;

/// The paper's table "Abstraction sizes across domains and PEARL-flexible variants"
/// (`tab:abstraction_sizes`, appendix "Additional Evaluations"): per domain the final
/// abstraction size of PEARL-flexible with β annealed from TD to V, TD only (β = 1) and V only
/// (β = 0). The paper does not say whether the size counts abstract states or abstract actions;
/// the report puts it beside the abstract states.
pub const PAPER_ABSTRACTION_SIZES: [(Domain, [u32; 3]); 4] = [
    (Domain::Office, [480, 475, 232]),
    (Domain::Pinball, [1768, 1752, 1102]),
    (Domain::Transport, [254, 248, 196]),
    (Domain::Soccer, [544, 532, 521]),
];

/// The paper's table "Runtime comparison across methods" (`tab:runtimes`): time in seconds of
/// PEARL-flexible, PEARL-uniform, MP-DQN and HyAR per domain (the baselines as printed, with
/// their "> " bounds). The paper does not say whether a time is per trial or for all 50 trials,
/// nor on which CPU.
pub const PAPER_RUNTIMES: [(Domain, f64, f64, &str, &str); 4] = [
    (Domain::Office, 3411.12, 3764.67, "> 345600.0", "> 345600.0"),
    (Domain::Pinball, 7851.85, 6558.59, "> 345600.0", "335715.66"),
    (
        Domain::Transport,
        2691.96,
        2943.12,
        "> 345600.0",
        "> 345600.0",
    ),
    (Domain::Soccer, 1354.66, 4090.35, "17844.40", "155729.82"),
];

/// The number of trials of the paper's experiments.
pub const PAPER_TRIALS: usize = 50;

/// The greedy success rates whose first crossing the report tabulates.
pub const SUCCESS_THRESHOLDS: [f64; 2] = [0.5, 0.9];

/// The greedy success rate after which the report watches a trial for a fall ([`falls`]), and
/// that it counts trials ending at or above (the Office target of docs/results/PLUS.md).
pub const STABLE_LEVEL: f64 = 0.9;

/// How far below its running best an evaluation must be, after the trial first reached
/// [`STABLE_LEVEL`], to count as a fall ([`falls`]).
pub const FALL_DROP: f64 = 0.3;

/// The identity of an experiment in the report: domain, learner, variant, β and the label of
/// what else its configuration changes (empty when nothing distinguishes it from the others).
///
/// A baseline's (MP-DQN's, HyAR's) variant and β are those of the PEARL preset whose protocol
/// it ran under (budget, horizon, evaluation); they say nothing about the baseline, and the
/// report shows neither for it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GroupKey {
    /// The domain.
    pub domain: Domain,
    /// The learner (`pearl train --algo`).
    pub algo: Algo,
    /// The variant.
    pub variant: Variant,
    /// How β evolves (the ablation).
    pub beta: BetaMode,
    /// What else the configuration changes, e.g. `preset=paper-tables` or `kernel=rff` (see
    /// [`labels`]); empty for a report of one configuration per setting.
    pub label: String,
}

fn domain_rank(d: Domain) -> usize {
    Domain::ALL
        .iter()
        .position(|x| *x == d)
        .unwrap_or(usize::MAX)
}

fn beta_rank(b: BetaMode) -> usize {
    match b {
        BetaMode::TdToV => 0,
        BetaMode::Td => 1,
        BetaMode::V => 2,
    }
}

/// PEARL first, then the baselines in the paper's order (MP-DQN, HyAR).
fn algo_rank(a: Algo) -> usize {
    Algo::ALL.iter().position(|x| *x == a).unwrap_or(usize::MAX)
}

fn variant_rank(v: Variant) -> usize {
    match v {
        Variant::Flexible => 0,
        Variant::Uniform => 1,
    }
}

impl GroupKey {
    /// A key of PEARL without a label.
    pub fn plain(domain: Domain, variant: Variant, beta: BetaMode) -> GroupKey {
        GroupKey {
            domain,
            algo: Algo::Pearl,
            variant,
            beta,
            label: String::new(),
        }
    }

    /// A key of a baseline (`algo` is not PEARL) without a label; its variant and β are
    /// those of the reference protocol's preset (flexible, TD-to-V), which
    /// `pearl train --algo` uses by default.
    pub fn baseline(domain: Domain, algo: Algo) -> GroupKey {
        GroupKey {
            domain,
            algo,
            variant: Variant::Flexible,
            beta: BetaMode::TdToV,
            label: String::new(),
        }
    }

    /// Whether the key is a baseline's (not PEARL's).
    pub fn is_baseline(&self) -> bool {
        self.algo != Algo::Pearl
    }

    /// Sort key: paper order of domains, then PEARL before the baselines, then β (TD-to-V,
    /// TD, V), then flexible before uniform, then the label.
    fn rank(&self) -> (usize, usize, usize, usize, &str) {
        (
            domain_rank(self.domain),
            algo_rank(self.algo),
            beta_rank(self.beta),
            variant_rank(self.variant),
            &self.label,
        )
    }

    /// Whether the key is PEARL's setting `(domain, variant, beta)`, whatever its label.
    fn is(&self, domain: Domain, variant: Variant, beta: BetaMode) -> bool {
        self.algo == Algo::Pearl
            && self.domain == domain
            && self.variant == variant
            && self.beta == beta
    }

    /// Whether the key is the baseline `algo` on `domain`, whatever its label.
    fn is_algo(&self, domain: Domain, algo: Algo) -> bool {
        self.algo == algo && self.domain == domain
    }

    /// `office flexible TD-to-V` (PEARL) or `office MP-DQN` (a baseline), with ` [label]`
    /// when there is one.
    pub fn name(&self) -> String {
        let mut n = if self.is_baseline() {
            format!("{} {}", self.domain, self.algo.display_name())
        } else {
            format!("{} {} {}", self.domain, self.variant, beta_name(self.beta))
        };
        if !self.label.is_empty() {
            let _ = write!(n, " [{}]", self.label);
        }
        n
    }

    /// The variant column of the tables: `flexible` or `MP-DQN`, with ` (label)` when there
    /// is one.
    fn variant_cell(&self) -> String {
        let what = if self.is_baseline() {
            self.algo.display_name().to_string()
        } else {
            self.variant.to_string()
        };
        if self.label.is_empty() {
            what
        } else {
            format!("{what} ({})", self.label)
        }
    }

    /// The β column of the tables: "—" for a baseline, which has none.
    fn beta_cell(&self) -> &'static str {
        if self.is_baseline() {
            "—"
        } else {
            beta_name(self.beta)
        }
    }
}

impl PartialOrd for GroupKey {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for GroupKey {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.rank().cmp(&other.rank())
    }
}

/// The paper's name of a β setting (Fig. "results_ablation": TD+V, TD, V; table "Abstraction
/// sizes": TD-to-V, TD, V).
pub fn beta_name(b: BetaMode) -> &'static str {
    match b {
        BetaMode::TdToV => "TD-to-V",
        BetaMode::Td => "TD",
        BetaMode::V => "V",
    }
}

/// Mean, population standard deviation and count of a statistic over trials.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Population standard deviation (ddof = 0, as [`output::mean_std`]).
    pub std: f64,
    /// How many values.
    pub n: usize,
}

impl Stat {
    /// The statistic of `xs`, `None` when empty.
    pub fn of(xs: &[f64]) -> Option<Stat> {
        output::mean_std(xs).map(|(mean, std)| Stat {
            mean,
            std,
            n: xs.len(),
        })
    }
}

/// How many trials reached a greedy success rate, and when.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reach {
    /// The success rate threshold.
    pub threshold: f64,
    /// Episodes (the evaluation's episode number) at the first evaluation with success rate
    /// ≥ threshold, over the trials that reach it.
    pub episodes: Option<Stat>,
    /// Trials that reach it.
    pub reached: usize,
    /// Trials in the group.
    pub trials: usize,
}

/// What the paired tests need of one trial.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialData {
    /// Final greedy success rate (`done.json`).
    pub final_success: Option<f64>,
    /// Episodes to the first evaluation with success ≥ 0.9, if any.
    pub to_0_9: Option<u32>,
    /// The bytes of `eval.csv` (two trials with equal bytes learned the same greedy curve).
    pub eval_bytes: Vec<u8>,
    /// Every evaluation: (training episode, greedy success rate).
    pub evals: Vec<(u32, f64)>,
}

impl TrialData {
    /// The greedy success of the evaluation at training episode `episode`, if there is one.
    pub fn success_at(&self, episode: u32) -> Option<f64> {
        self.evals
            .iter()
            .find(|(e, _)| *e == episode)
            .map(|&(_, s)| s)
    }
}

/// One experiment of the report: its key, directories, curves and statistics over trials.
#[derive(Clone, Debug)]
pub struct Group {
    /// Domain, variant, β, label.
    pub key: GroupKey,
    /// The merged experiment.
    pub exp: Experiment,
    /// Its learning curves (mean ± std over trials).
    pub series: Series,
    /// Final abstract states (`done.json`).
    pub states: Option<Stat>,
    /// Final abstract actions.
    pub actions: Option<Stat>,
    /// Wall time per trial in seconds.
    pub wall_s: Option<Stat>,
    /// Final greedy success rate.
    pub final_success: Option<Stat>,
    /// Per [`SUCCESS_THRESHOLDS`], when it is reached.
    pub reach: Vec<Reach>,
    /// Trials whose final greedy success is at least [`STABLE_LEVEL`].
    pub ended_stable: usize,
    /// Trials that fall ([`falls`] with [`STABLE_LEVEL`] and [`FALL_DROP`]).
    pub falling: usize,
    /// Per trial index, what the paired tests need.
    pub trials: BTreeMap<u64, TrialData>,
    /// The git commits of its `summary.json` files (split at ","), and whether any was dirty.
    pub commits: (Vec<String>, bool),
}

/// The episode of the first evaluation in `evals` whose success rate is at least `threshold`.
pub fn episodes_to_reach(evals: &[EvalRecord], threshold: f64) -> Option<u32> {
    evals
        .iter()
        .find(|e| e.success_rate >= threshold)
        .map(|e| e.episode)
}

/// Whether a trial's greedy curve falls: an evaluation more than `drop` below the best
/// evaluation before it, after an evaluation first reached `level` (the report uses
/// [`STABLE_LEVEL`] and [`FALL_DROP`]). The evaluation that first reaches `level` is not itself
/// a fall, and success rates that are multiples of 1/100 apart compare exactly (a tolerance of
/// 1e-9 absorbs the decimal parse: a best of 1.0 then 0.7 is not a fall of more than 0.3).
pub fn falls(evals: &[EvalRecord], level: f64, drop: f64) -> bool {
    let mut best = f64::NEG_INFINITY;
    let mut reached = false;
    for e in evals {
        if reached && e.success_rate < best - drop - 1e-9 {
            return true;
        }
        best = best.max(e.success_rate);
        reached |= best >= level;
    }
    false
}

fn series_label(key: &GroupKey) -> String {
    let mut label = match key.variant {
        _ if key.is_baseline() => key.algo.display_name().to_string(),
        Variant::Flexible => format!("PEARL-flexible {}", beta_name(key.beta)),
        Variant::Uniform if key.beta == BetaMode::TdToV => "PEARL-uniform".to_string(),
        Variant::Uniform => format!("PEARL-uniform {}", beta_name(key.beta)),
    };
    if !key.label.is_empty() {
        let _ = write!(label, " [{}]", key.label);
    }
    label
}

impl Group {
    /// Load the experiment in `dirs` (shards of one experiment) under `key`.
    ///
    /// # Errors
    /// See [`Experiment::open`]; a trial's CSV file is missing or malformed.
    pub fn load(dirs: &[PathBuf], key: GroupKey) -> Result<Group, HostError> {
        let exp = Experiment::open(dirs)?;
        let series = Series::load(Some(series_label(&key)), dirs)?;
        let recs: Vec<&output::DoneRecord> = exp.trials.iter().map(|(r, _)| r).collect();
        let f = |g: fn(&output::DoneRecord) -> Option<f64>| {
            Stat::of(&recs.iter().filter_map(|r| g(r)).collect::<Vec<_>>())
        };
        let mut first: Vec<Vec<f64>> = vec![Vec::new(); SUCCESS_THRESHOLDS.len()];
        let mut trials = BTreeMap::new();
        let mut falling = 0;
        for (rec, tdir) in &exp.trials {
            let path = tdir.join(output::EVAL_FILE);
            let evals = output::read_evals(&path)?;
            falling += usize::from(falls(&evals, STABLE_LEVEL, FALL_DROP));
            for (i, &t) in SUCCESS_THRESHOLDS.iter().enumerate() {
                if let Some(e) = episodes_to_reach(&evals, t) {
                    first[i].push(f64::from(e));
                }
            }
            let eval_bytes = fs::read(&path).map_err(|e| HostError::io("read", &path, e))?;
            trials.insert(
                rec.trial,
                TrialData {
                    final_success: rec.final_success,
                    to_0_9: episodes_to_reach(&evals, 0.9),
                    eval_bytes,
                    evals: evals.iter().map(|e| (e.episode, e.success_rate)).collect(),
                },
            );
        }
        let reach = SUCCESS_THRESHOLDS
            .iter()
            .zip(&first)
            .map(|(&threshold, xs)| Reach {
                threshold,
                episodes: Stat::of(xs),
                reached: xs.len(),
                trials: exp.trials.len(),
            })
            .collect();
        let mut commits: Vec<String> = Vec::new();
        let mut dirty = false;
        for d in &exp.dirs {
            let Some(s) = fs::read_to_string(d.join(output::SUMMARY_FILE))
                .ok()
                .and_then(|t| serde_json::from_str::<output::Summary>(&t).ok())
            else {
                continue;
            };
            for c in s.git_commit.split(',') {
                if !commits.iter().any(|x| x == c) {
                    commits.push(c.to_string());
                }
            }
            dirty |= s.git_dirty == Some(true);
        }
        commits.sort();
        Ok(Group {
            key,
            states: f(|r| Some(f64::from(r.abstract_states))),
            actions: f(|r| Some(f64::from(r.abstract_actions))),
            wall_s: f(|r| Some(r.wall_s)),
            final_success: f(|r| r.final_success),
            ended_stable: recs
                .iter()
                .filter(|r| r.final_success.is_some_and(|x| x >= STABLE_LEVEL))
                .count(),
            falling,
            reach,
            trials,
            commits: (commits, dirty),
            exp,
            series,
        })
    }
}

/// Group run directories by their full `config.toml`: one entry per distinct configuration,
/// with its directories (the shards of one experiment), in the order first seen.
///
/// # Errors
/// A directory is not a run directory (no `config.toml`) or its configuration is invalid.
pub fn group_by_config(dirs: &[PathBuf]) -> Result<Vec<(Config, Vec<PathBuf>)>, HostError> {
    let mut groups: Vec<(Config, Vec<PathBuf>)> = Vec::new();
    for d in dirs {
        let c = output::read_config(d)?;
        match groups.iter_mut().find(|(g, _)| *g == c) {
            Some((_, ds)) => ds.push(d.clone()),
            None => groups.push((c, vec![d.clone()])),
        }
    }
    Ok(groups)
}

/// Every key of `c` as `(dotted key, value)`, strings without quotes.
fn flat(c: &Config) -> Vec<(String, String)> {
    fn walk(prefix: &str, t: &toml::Table, out: &mut Vec<(String, String)>) {
        for (k, v) in t {
            let key = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(t) => walk(&key, t, out),
                toml::Value::String(s) => out.push((key, s.clone())),
                other => out.push((key, other.to_string())),
            }
        }
    }
    // Every key, those `config.toml` leaves out at their default included, with that default.
    let mut out = Vec::new();
    walk("", &c.complete_table(), &mut out);
    out
}

/// A configuration described against the closest embedded preset: `("preset", family)` then
/// `(key, value)` for every key where it differs from that preset (with its β; `episodes` is
/// listed when it is not the preset's budget). The closest family is the one with the fewest
/// differing keys (ties: `reference`).
pub fn describe(c: &Config) -> Vec<(String, String)> {
    let values = flat(c);
    let mut best: Option<(Family, Vec<String>)> = None;
    for family in Family::ALL {
        let Some(mut base) = preset_config(family, c) else {
            continue;
        };
        base.beta_mode = c.beta_mode;
        let diff = base.diff(c);
        if best.as_ref().is_none_or(|(_, d)| diff.len() < d.len()) {
            best = Some((family, diff));
        }
    }
    let Some((family, mut diff)) = best else {
        return Vec::new();
    };
    // A baseline's copies of the protocol's keys (`mpdqn.episodes`, `hyar.horizon`, …) always equal the
    // top-level ones, which are listed already.
    diff.retain(|k| {
        !k.split_once('.').is_some_and(|(table, key)| {
            table == c.algo.as_str()
                && match c.algo {
                    Algo::Hyar => HYAR_SHARED_KEYS.contains(&key),
                    _ => MPDQN_SHARED_KEYS.contains(&key),
                }
        })
    });
    diff.sort();
    let mut out = vec![("preset".to_string(), family.as_str().to_string())];
    for k in diff {
        let v = values
            .iter()
            .find(|(key, _)| *key == k)
            .map_or_else(String::new, |(_, v)| v.clone());
        out.push((k, v));
    }
    out
}

/// The configuration `pearl train` makes for `c`'s domain, variant and learner from the preset
/// family `family` with no overrides: the PEARL preset, or for a baseline its preset over the
/// PEARL preset's protocol (as `pearl train --algo` does). `None` when the family has no such
/// preset.
fn preset_config(family: Family, c: &Config) -> Option<Config> {
    let pearl = presets::find(family, c.domain, c.variant)?;
    match c.algo {
        Algo::Pearl => pearl.resolve(&[]).ok(),
        Algo::Mpdqn => {
            let mp = presets::find_mpdqn(c.domain)?;
            let text = mp.over(pearl).ok()?;
            let origin = Origin::Preset(format!("{} + {}", pearl.name(), mp.name()));
            Config::resolve(&text, origin, &[]).ok()
        }
        Algo::Hyar => {
            let hy = crate::hyar::find_preset(c.domain)?;
            let text = hy.over(pearl).ok()?;
            let origin = Origin::Preset(format!("{} + {}", pearl.name(), hy.name()));
            Config::resolve(&text, origin, &[]).ok()
        }
    }
}

/// The label of each configuration in `configs`: the `key=value` pairs of its [`describe`]
/// that not every configuration shares, joined by ", " (empty when it has none). Two different
/// configurations of one (domain, variant, β) always get different labels.
pub fn labels(configs: &[&Config]) -> Vec<String> {
    let described: Vec<Vec<(String, String)>> = configs.iter().map(|c| describe(c)).collect();
    described
        .iter()
        .map(|d| {
            d.iter()
                .filter(|pair| !described.iter().all(|other| other.contains(pair)))
                .map(|(k, v)| format!("{k}={v}"))
                .collect::<Vec<_>>()
                .join(", ")
        })
        .collect()
}

/// Group run directories by their full configuration ([`group_by_config`]), label each group
/// by what differs ([`labels`]), and load each (its directories merged as shards of one
/// experiment), sorted in paper order.
///
/// # Errors
/// A directory is not a run directory; shards of one configuration hold the same trial; a file
/// is malformed.
pub fn load_groups(dirs: &[PathBuf]) -> Result<Vec<Group>, HostError> {
    let by_config = group_by_config(dirs)?;
    let configs: Vec<&Config> = by_config.iter().map(|(c, _)| c).collect();
    let labels = labels(&configs);
    let mut groups = by_config
        .iter()
        .zip(labels)
        .map(|((c, d), label)| {
            let key = GroupKey {
                domain: c.domain,
                algo: c.algo,
                variant: c.variant,
                beta: c.beta_mode,
                label,
            };
            Group::load(d, key)
        })
        .collect::<Result<Vec<_>, _>>()?;
    groups.sort_by(|a, b| a.key.cmp(&b.key));
    Ok(groups)
}

// ------------------------------------------------------------------------------ paired tests

/// The significance level of the verdicts.
pub const ALPHA: f64 = 0.05;

/// Which way a metric is better.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Better {
    /// Higher is better (success).
    Higher,
    /// Lower is better (episodes to a threshold).
    Lower,
}

/// One paired test of a [`Comparison`].
#[derive(Clone, Debug, PartialEq)]
pub struct PairedTest {
    /// The metric's name.
    pub metric: &'static str,
    /// Trial indices present in both experiments.
    pub n_common: usize,
    /// The test on the differences A − B over the pairs where both values exist, or why there
    /// is none.
    pub result: Result<PairedResult, String>,
}

/// The numbers of a paired test.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairedResult {
    /// The Wilcoxon test on the differences.
    pub w: stats::Wilcoxon,
    /// Mean of the differences A − B.
    pub mean: f64,
    /// Median of the differences A − B.
    pub median: f64,
    /// Which way the metric is better.
    pub better: Better,
}

impl PairedResult {
    /// "better" / "worse" (A against B) when p < [`ALPHA`], else "no significant difference".
    pub fn verdict(&self) -> &'static str {
        let w = &self.w;
        if w.n_nonzero == 0 || w.p.is_nan() {
            return "no significant difference (every pair equal)";
        }
        if w.p >= ALPHA {
            return "no significant difference";
        }
        let a_higher = w.r_plus > w.r_minus;
        match (a_higher, self.better) {
            (true, Better::Higher) | (false, Better::Lower) => "better",
            _ => "worse",
        }
    }
}

/// Two experiments of one domain that differ in one thing, and their paired tests.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// The domain.
    pub domain: Domain,
    /// A's key.
    pub a: GroupKey,
    /// B's key.
    pub b: GroupKey,
    /// What differs: (`what`, A's value, B's value), e.g. ("variant", "flexible", "uniform").
    pub differs: (String, String, String),
    /// Common trial indices whose `eval.csv` are byte-identical.
    pub identical: usize,
    /// Final greedy success, then episodes to greedy success 0.9.
    pub tests: Vec<PairedTest>,
}

/// A group's full description: the method, PEARL's variant and β, then [`describe`].
fn full_description(g: &Group) -> Vec<(String, String)> {
    let mut d = vec![("method".to_string(), series_label(&g.key))];
    if !g.key.is_baseline() {
        d.push(("variant".to_string(), g.key.variant.to_string()));
        d.push(("β".to_string(), beta_name(g.key.beta).to_string()));
    }
    d.extend(describe(&g.exp.config));
    d
}

/// The one key in which `a` and `b` differ, with both values, or `None`.
///
/// The method (`PEARL-flexible TD-to-V`, `MP-DQN`, …) is one of the keys, so two PEARL
/// experiments that differ in their variant or β differ in two (the method's name says both):
/// those are reported as differing in the variant or β alone. A PEARL experiment and a
/// baseline's differ in the method when nothing else differs; the PEARL one must be at β =
/// TD-to-V (the paper's main comparison), and neither the variant and β of the baseline's
/// protocol preset nor the baseline's own hyperparameters (its table's keys, which are part of
/// its method) are compared.
fn one_difference(a: &Group, b: &Group) -> Option<(String, String, String)> {
    match differences(a, b)?.as_slice() {
        [one] => Some(one.clone()),
        _ => None,
    }
}

/// Every key in which `a` and `b` differ (as [`one_difference`] counts them), with both
/// values; `None` for a PEARL experiment at another β than TD-to-V against a baseline.
fn differences(a: &Group, b: &Group) -> Option<Vec<(String, String, String)>> {
    let cross = a.key.algo != b.key.algo;
    if cross
        && [&a.key, &b.key]
            .iter()
            .any(|k| !k.is_baseline() && k.beta != BetaMode::TdToV)
    {
        return None;
    }
    let (da, db) = (full_description(a), full_description(b));
    let mut keys: Vec<&String> = da
        .iter()
        .chain(&db)
        .map(|(k, _)| k)
        .filter(|k| !cross || (k.as_str() != "variant" && k.as_str() != "β"))
        // A baseline's own hyperparameters (its `[mpdqn]` or `[hyar]` table) are part of its
        // method.
        .filter(|k| {
            !cross
                || !k.split_once('.').is_some_and(|(table, _)| {
                    [a.key.algo, b.key.algo]
                        .iter()
                        .any(|x| !x.is_pearl() && x.as_str() == table)
                })
        })
        .filter(|k| cross || k.as_str() != "method")
        .collect();
    keys.sort();
    keys.dedup();
    let value = |d: &[(String, String)], g: &Group, k: &str| {
        d.iter()
            .find(|(key, _)| key == k)
            .map(|(_, v)| v.clone())
            .or_else(|| {
                flat(&g.exp.config)
                    .into_iter()
                    .find(|(key, _)| key == k)
                    .map(|(_, v)| v)
            })
            .unwrap_or_default()
    };
    let differing: Vec<(String, String, String)> = keys
        .into_iter()
        .map(|k| (k.clone(), value(&da, a, k), value(&db, b, k)))
        .filter(|(_, va, vb)| va != vb)
        .collect();
    Some(differing)
}

/// When `b` is a baseline's experiment that differs from PEARL's `a` in the method and a
/// shorter budget alone: `b`'s number of training episodes, at which `a` is then compared.
fn shortened_budget(a: &Group, b: &Group) -> Option<u32> {
    if a.key.is_baseline() || !b.key.is_baseline() || b.exp.config.episodes >= a.exp.config.episodes
    {
        return None;
    }
    let d = differences(a, b)?;
    let keys: Vec<&str> = d.iter().map(|(k, _, _)| k.as_str()).collect();
    (keys == ["episodes", "method"]).then_some(b.exp.config.episodes)
}

/// A per-trial value of a paired test (A's and B's may differ).
type Metric<'a> = &'a dyn Fn(&TrialData) -> Option<f64>;

fn paired_test(
    metric: &'static str,
    a: &Group,
    b: &Group,
    get: (Metric<'_>, Metric<'_>),
    better: Better,
    require_all: bool,
) -> PairedTest {
    let (get_a, get_b) = get;
    let common: Vec<(&TrialData, &TrialData)> = a
        .trials
        .iter()
        .filter_map(|(k, ta)| b.trials.get(k).map(|tb| (ta, tb)))
        .collect();
    let n_common = common.len();
    let missing_a = common.iter().filter(|(ta, _)| get_a(ta).is_none()).count();
    let missing_b = common.iter().filter(|(_, tb)| get_b(tb).is_none()).count();
    if require_all && (missing_a > 0 || missing_b > 0) {
        return PairedTest {
            metric,
            n_common,
            result: Err(format!(
                "not tested: defined for {} of {n_common} trials of A and {} of B",
                n_common - missing_a,
                n_common - missing_b
            )),
        };
    }
    let d: Vec<f64> = common
        .iter()
        .filter_map(|(ta, tb)| Some(get_a(ta)? - get_b(tb)?))
        .collect();
    let result = match (stats::wilcoxon(&d), output::mean_std(&d), stats::median(&d)) {
        (Some(w), Some((mean, _)), Some(median)) => Ok(PairedResult {
            w,
            mean,
            median,
            better,
        }),
        _ => Err("not tested: no pair has both values".into()),
    };
    PairedTest {
        metric,
        n_common,
        result,
    }
}

/// The metric names of the paired tests.
pub const PAIRED_METRICS: [&str; 2] = ["final greedy success", "episodes to success 0.9"];

/// The metric of a comparison at a baseline's shortened budget: A's greedy success at the
/// evaluation at B's last training episode against B's final greedy success.
pub const AT_BUDGET_METRIC: &str = "greedy success at B's budget";

/// Every pair of experiments of one domain that differ in exactly one thing (variant, β, preset
/// family or one key) and share trial indices, with their paired tests; A is the one first in
/// paper order (flexible before uniform, TD-to-V before TD before V).
pub fn comparisons(groups: &[Group]) -> Vec<Comparison> {
    let mut out = Vec::new();
    for (i, a) in groups.iter().enumerate() {
        for b in groups.iter().skip(i + 1) {
            if a.key.domain != b.key.domain {
                continue;
            }
            if let Some(e) = shortened_budget(a, b) {
                out.push(Comparison {
                    domain: a.key.domain,
                    a: a.key.clone(),
                    b: b.key.clone(),
                    differs: (
                        "method".into(),
                        format!("{} at episode {e}", series_label(&a.key)),
                        series_label(&b.key),
                    ),
                    identical: 0,
                    tests: vec![paired_test(
                        AT_BUDGET_METRIC,
                        a,
                        b,
                        (&|t| t.success_at(e), &|t| t.final_success),
                        Better::Higher,
                        false,
                    )],
                });
                continue;
            }
            let Some(differs) = one_difference(a, b) else {
                continue;
            };
            let identical = a
                .trials
                .iter()
                .filter(|(k, ta)| {
                    b.trials
                        .get(k)
                        .is_some_and(|tb| tb.eval_bytes == ta.eval_bytes)
                })
                .count();
            let tests = vec![
                paired_test(
                    PAIRED_METRICS[0],
                    a,
                    b,
                    (&|t| t.final_success, &|t| t.final_success),
                    Better::Higher,
                    false,
                ),
                paired_test(
                    PAIRED_METRICS[1],
                    a,
                    b,
                    (&|t| t.to_0_9.map(f64::from), &|t| t.to_0_9.map(f64::from)),
                    Better::Lower,
                    true,
                ),
            ];
            out.push(Comparison {
                domain: a.key.domain,
                a: a.key.clone(),
                b: b.key.clone(),
                differs,
                identical,
                tests,
            });
        }
    }
    out
}

// ------------------------------------------------------------------------------ figures

/// File stem of the learning-curve figure in the output directory.
pub const CURVES_FIGURE: &str = "learning_curves";
/// File stem of the β-ablation figure.
pub const ABLATION_FIGURE: &str = "beta_ablation";

/// A grid of panels: one column per domain, rows training return and greedy success; each
/// panel's curves are the groups listed for its domain.
struct CurvesFigure<'a> {
    title: String,
    columns: Vec<(Domain, Vec<&'a Group>)>,
    /// Distinct labels of the report, for the colours.
    labels: Vec<String>,
}

const ROWS: [(&str, &str, bool); 2] = [
    ("training return (mean per 100 ep.)", "return", false),
    ("greedy success rate", "success rate", true),
];

impl CurvesFigure<'_> {
    /// The palette index of a method: a fixed one per PEARL (variant, β) and per baseline, so
    /// that one method has one colour in every figure.
    fn method_colour(k: &GroupKey) -> usize {
        match (k.variant, k.beta) {
            _ if k.is_baseline() => 5 + algo_rank(k.algo),
            (Variant::Flexible, BetaMode::TdToV) => 0,
            (Variant::Uniform, BetaMode::TdToV) => 1,
            (Variant::Flexible, BetaMode::Td) => 2,
            (Variant::Flexible, BetaMode::V) => 3,
            (Variant::Uniform, BetaMode::Td) => 4,
            (Variant::Uniform, BetaMode::V) => 5,
        }
    }

    /// A curve's colour. With several methods in the figure, the method's colour
    /// ([`CurvesFigure::method_colour`]), and the groups of a second, third, … label (another
    /// preset family, a changed key) get lighter tints of it ([`plot::tint`]), never another
    /// method's colour. With one method only (a sweep of one setting's keys), the labels walk
    /// the palette backwards from the method's colour, so that up to ten labels stay apart.
    fn colour(&self, k: &GroupKey) -> plotters::style::RGBColor {
        let base = Self::method_colour(k);
        let shift = self.labels.iter().position(|l| *l == k.label).unwrap_or(0);
        let one_method = self
            .columns
            .iter()
            .flat_map(|(_, gs)| gs.iter())
            .all(|g| Self::method_colour(&g.key) == base);
        if one_method {
            plot::colour(base + (plot::COLOURS.len() - 1) * shift)
        } else {
            plot::tint(plot::colour(base), shift)
        }
    }

    /// The figure's title with what the bands are over how many trials.
    fn titled(what: &str, groups: &[&Group]) -> String {
        let first = groups.first().map(|g| g.series.n_trials);
        let same = groups.iter().all(|g| Some(g.series.n_trials) == first);
        format!("{what}: {}", plot::band_caption(first.filter(|_| same)))
    }
}

impl Figure for CurvesFigure<'_> {
    fn draw_on<DB: DrawingBackend>(
        &self,
        root: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        root.fill(&WHITE)?;
        let root = root.titled(&self.title, ("sans-serif", 24))?;
        let n = self.columns.len().max(1);
        let areas = root.split_evenly((ROWS.len(), n));
        let span = |groups: &[&Group]| {
            groups
                .iter()
                .flat_map(|g| g.series.ret.x.iter().chain(&g.series.success.x))
                .copied()
                .fold(1.0f64, f64::max)
        };
        // Panels without runs get the widest x range of the figure.
        let widest = self
            .columns
            .iter()
            .map(|(_, g)| span(g))
            .fold(1.0f64, f64::max);
        for (c, (domain, groups)) in self.columns.iter().enumerate() {
            let x_max = if groups.is_empty() {
                widest
            } else {
                span(groups)
            };
            for (r, (what, ylabel, unit)) in ROWS.iter().enumerate() {
                let curves: Vec<Curve<'_>> = groups
                    .iter()
                    .map(|g| Curve {
                        label: &g.series.label,
                        band: if *unit {
                            &g.series.success
                        } else {
                            &g.series.ret
                        },
                        range: if *unit {
                            plot::SUCCESS_RANGE
                        } else {
                            plot::RETURN_RANGE
                        },
                        colour: self.colour(&g.key),
                    })
                    .collect();
                let Some(area) = areas.get(r * n + c) else {
                    continue;
                };
                let title = format!("{domain}: {what}");
                plot::draw_panel(area, &title, ylabel, &curves, x_max, *unit, *unit)?;
            }
        }
        Ok(())
    }
}

// ------------------------------------------------------------------------------ Markdown

fn pm(s: Option<Stat>, digits: usize) -> String {
    match s {
        Some(s) => format!("{:.*} ± {:.*}", digits, s.mean, digits, s.std),
        None => "—".into(),
    }
}

fn find_all(groups: &[Group], domain: Domain, variant: Variant, beta: BetaMode) -> Vec<&Group> {
    groups
        .iter()
        .filter(|g| g.key.is(domain, variant, beta))
        .collect()
}

/// What `pearl report` wrote.
#[derive(Clone, Debug)]
pub struct ReportOutput {
    /// `OUT/README.md`.
    pub markdown: PathBuf,
    /// The figures written (PNG and SVG of each).
    pub figures: Vec<PathBuf>,
    /// The experiments of the report.
    pub groups: Vec<GroupKey>,
    /// The `(domain, variant, β)` settings of the full experiment (`scripts/sweep.sh`) that
    /// have no run.
    pub missing: Vec<GroupKey>,
}

/// The settings of the full experiment: every domain flexible and uniform, the β ablations
/// TD and V of flexible, and every baseline (`scripts/sweep.sh`).
pub fn expected_groups() -> Vec<GroupKey> {
    let mut out = Vec::new();
    for domain in Domain::ALL {
        for (variant, beta) in [
            (Variant::Flexible, BetaMode::TdToV),
            (Variant::Uniform, BetaMode::TdToV),
            (Variant::Flexible, BetaMode::Td),
            (Variant::Flexible, BetaMode::V),
        ] {
            out.push(GroupKey::plain(domain, variant, beta));
        }
        for algo in Algo::ALL.into_iter().filter(|a| !a.is_pearl()) {
            out.push(GroupKey::baseline(domain, algo));
        }
    }
    out
}

fn missing_settings(groups: &[Group]) -> Vec<GroupKey> {
    expected_groups()
        .into_iter()
        .filter(|k| {
            !groups.iter().any(|g| {
                if k.is_baseline() {
                    g.key.is_algo(k.domain, k.algo)
                } else {
                    g.key.is(k.domain, k.variant, k.beta)
                }
            })
        })
        .collect()
}

fn p_cell(p: f64) -> String {
    if p.is_nan() {
        "—".into()
    } else if p >= 0.001 {
        format!("{p:.4}")
    } else {
        format!("{p:.2e}")
    }
}

/// "Paired tests": every two experiments of one domain that differ in one thing, Wilcoxon
/// signed-rank test per metric ([`comparisons`]).
fn paired_section(w: &mut String, groups: &[Group]) {
    let _ = writeln!(w, "\n## Paired tests\n");
    let _ = writeln!(
        w,
        "Every two experiments of one domain that differ in one thing (the variant, β, the \
         preset family or one key), trials paired by index (= seed). Wilcoxon signed-rank test \
         on the differences A − B, two-sided; zero differences dropped (scipy's \
         `zero_method=\"wilcox\"`); the exact null distribution for n ≤ 50 pairs without ties or \
         zeros, the exact permutation test over all sign flips for n ≤ 13 otherwise, else the \
         normal approximation with tie and continuity correction — `scipy.stats.wilcoxon(a, b, \
         correction=True, method=\"auto\")` of scipy 1.17.1. The verdict says how A compares \
         with B: \"better\" or \"worse\" at p < {ALPHA}, else \"no significant difference\". \
         Episodes to success 0.9 are tested only when every paired trial of both reaches it. \
         A PEARL experiment at β = TD-to-V and a baseline's (MP-DQN, HyAR) under the same \
         protocol are compared as differing in the method; when the baseline ran a shortened \
         budget (fewer training episodes), on PEARL's greedy success at the evaluation at the \
         baseline's last episode against the baseline's final one (\"{AT_BUDGET_METRIC}\"). \
         Their trials are paired by index \
         as well; for two different learners that pairs independent runs, for which the test \
         is still valid (under equal distributions the differences are symmetric about 0) but \
         less powerful than an unpaired one. With n pairs the smallest p the exact test can give is 2/2ⁿ (0.25 for 3 \
         pairs), so a few trials cannot show a difference. \
         \"identical\": paired trials whose `eval.csv` are byte-identical.\n"
    );
    let cmps = comparisons(groups);
    if cmps.is_empty() {
        let _ = writeln!(
            w,
            "No two experiments of one domain differ in exactly one thing."
        );
        return;
    }
    let _ = writeln!(
        w,
        "| domain | A vs B | metric | n pairs | n non-zero | mean A − B | median A − B | W | p | test | verdict (A) | identical |"
    );
    let _ = writeln!(
        w,
        "|---|---|---|---:|---:|---:|---:|---:|---:|---|---|---:|"
    );
    for c in &cmps {
        let (what, va, vb) = &c.differs;
        let name = match what.as_str() {
            "variant" | "β" | "method" => format!("{va} vs {vb}"),
            _ => format!("{what}={va} vs {what}={vb}"),
        };
        let context = {
            // The setting both share, when it is not said by `name`.
            let mut parts = Vec::new();
            if c.a.is_baseline() && what != "method" {
                parts.push(c.a.algo.display_name().to_string());
            }
            if what != "variant" && what != "method" && !c.a.is_baseline() {
                parts.push(c.a.variant.to_string());
            }
            if what != "β" && what != "method" && !c.a.is_baseline() {
                parts.push(beta_name(c.a.beta).to_string());
            }
            let shared: Vec<&str> =
                c.a.label
                    .split(", ")
                    .filter(|p| !p.is_empty() && c.b.label.split(", ").any(|q| q == *p))
                    .collect();
            parts.extend(shared.iter().map(|s| (*s).to_string()));
            parts.join(", ")
        };
        for t in &c.tests {
            let digits = if t.metric == PAIRED_METRICS[1] { 1 } else { 3 };
            let cells = match &t.result {
                Ok(r) => format!(
                    "{} | {} | {:+.*} | {:+.*} | {} | {} | {} | {}",
                    r.w.n,
                    r.w.n_nonzero,
                    digits,
                    r.mean,
                    digits,
                    r.median,
                    r.w.statistic,
                    p_cell(r.w.p),
                    r.w.route.as_str(),
                    r.verdict()
                ),
                Err(why) => format!("{} | — | — | — | — | — | — | {why}", t.n_common),
            };
            let what = if context.is_empty() {
                name.clone()
            } else {
                format!("{name} ({context})")
            };
            let _ = writeln!(
                w,
                "| {} | {what} | {} | {cells} | {}/{} |",
                c.domain, t.metric, c.identical, t.n_common
            );
        }
    }
}

/// The Markdown text of the report on `groups`. `figures` says which figures exist
/// (learning curves, ablation). One function per section, in the report's order.
pub fn markdown(groups: &[Group], figures: (bool, bool)) -> String {
    let mut md = String::new();
    let w = &mut md;
    intro_section(w);
    runs_section(w, groups);
    curves_section(w, groups, figures.0);
    ablation_section(w, figures.1);
    sizes_section(w, groups);
    wall_time_section(w, groups);
    success_section(w, groups);
    paired_section(w, groups);
    md
}

/// The title and what the report is made from.
fn intro_section(w: &mut String) {
    let _ = writeln!(w, "# PEARL in Rust: results\n");
    let _ = writeln!(
        w,
        "Generated by `pearl report` from the per-trial data of the experiments listed below \
         (each trial's `done.json`, `eval.csv`, and its training episodes in blocks of 100: \
         computed from `episodes.csv` in a run directory, read from `curve.csv` in a compact \
         copy written by `pearl compact`; both give this file exactly). The paper's numbers \
         (AAAI 2026, section \"Empirical Results\" and appendix \"Additional Evaluations\") are \
         copied beside ours. Means ± population standard deviations over trials.\n"
    );
}

/// The "git commit" cell of a group: its commits' first 10 characters, "(dirty)" when a
/// trial ran from a modified tree, "unknown" when none is recorded.
fn commit_cell(g: &Group) -> String {
    let (commits, dirty) = &g.commits;
    let short: Vec<String> = commits
        .iter()
        .map(|c| c.chars().take(10).collect())
        .collect();
    if short.is_empty() {
        "unknown".to_string()
    } else if *dirty {
        format!("{} (dirty)", short.join(", "))
    } else {
        short.join(", ")
    }
}

/// "Runs": one row per experiment, then the experiments with fewer trials than the paper's
/// and the expected settings with no runs.
fn runs_section(w: &mut String, groups: &[Group]) {
    let _ = writeln!(w, "## Runs\n");
    let labelled = groups.iter().any(|g| !g.key.label.is_empty());
    if labelled {
        let _ = writeln!(
            w,
            "The experiments differ in more than domain, variant and β; each is labelled (in \
             the variant column) by what its configuration changes that the others do not \
             share: the preset family it is closest to, and each key where it differs from \
             that preset.\n"
        );
    }
    let _ = writeln!(
        w,
        "| domain | variant | β | trials | episodes | unfinished | git commit |"
    );
    let _ = writeln!(w, "|---|---|---|---:|---:|---:|---|");
    for g in groups {
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {} |",
            g.key.domain,
            g.key.variant_cell(),
            g.key.beta_cell(),
            g.exp.trials.len(),
            g.exp.config.episodes,
            g.exp.unfinished.len(),
            commit_cell(g)
        );
    }
    if groups.is_empty() {
        let _ = writeln!(w, "\nNo finished runs were given.");
    }
    let few: Vec<String> = groups
        .iter()
        .filter(|g| g.exp.trials.len() < PAPER_TRIALS)
        .map(|g| format!("{} ({})", g.key.name(), g.exp.trials.len()))
        .collect();
    if !few.is_empty() {
        let _ = writeln!(
            w,
            "\nThe paper averages over {PAPER_TRIALS} trials; these experiments have fewer: {}. \
             Their statistics are not comparable in precision.",
            few.join(", ")
        );
    }
    let missing: Vec<String> = missing_settings(groups)
        .iter()
        .map(GroupKey::name)
        .collect();
    if !missing.is_empty() {
        let _ = writeln!(
            w,
            "\n**Missing:** no runs for {}. Nothing below stands in for them.",
            missing.join(", ")
        );
    }
}

/// "Learning curves": the figure (when `figure`) and the domains with no flexible or uniform
/// runs.
fn curves_section(w: &mut String, groups: &[Group], figure: bool) {
    let _ = writeln!(w, "\n## Learning curves (paper: main results figure)\n");
    if figure {
        let methods = methods_shown(groups);
        let absent: Vec<&str> = Algo::ALL
            .iter()
            .filter(|a| !a.is_pearl() && !groups.iter().any(|g| g.key.algo == **a))
            .map(|a| a.display_name())
            .collect();
        let _ = writeln!(
            w,
            "Training return (mean of each block of 100 episodes) and greedy success rate, {}: \
             lines are the mean over trials, bands ± 1 (population) standard deviation over \
             trials, clipped to [0, 1] for success; the legend gives each curve's number of \
             trials.{}{}\n",
            methods.join(", "),
            if groups.iter().any(|g| g.key.is_baseline()) {
                " A baseline's training return is that of its exploring policy, on the domain's \
                 own reward scale (before the baseline's reward scaling)."
            } else {
                ""
            },
            if absent.is_empty() {
                String::new()
            } else {
                format!(
                    " The paper's figure also shows {}, which this report has no runs of.",
                    absent.join(" and ")
                )
            }
        );
        let _ = writeln!(
            w,
            "![learning curves]({CURVES_FIGURE}.png) ([SVG]({CURVES_FIGURE}.svg))"
        );
    }
    let no_main: Vec<&str> = Domain::ALL
        .iter()
        .filter(|d| {
            find_all(groups, **d, Variant::Flexible, BetaMode::TdToV).is_empty()
                && find_all(groups, **d, Variant::Uniform, BetaMode::TdToV).is_empty()
                && !groups
                    .iter()
                    .any(|g| g.key.is_baseline() && g.key.domain == **d)
        })
        .map(|d| d.name())
        .collect();
    if !no_main.is_empty() {
        let _ = writeln!(
            w,
            "\nNo flexible, uniform or baseline runs for: {} (their panels say \"no runs\").",
            no_main.join(", ")
        );
    }
}

/// The methods of the learning-curve figure present in `groups`, in the figure's order:
/// PEARL-flexible and PEARL-uniform (at β = TD-to-V), then each baseline.
fn methods_shown(groups: &[Group]) -> Vec<&'static str> {
    let mut out = Vec::new();
    for (name, has) in [
        (
            "PEARL-flexible",
            groups
                .iter()
                .any(|g| g.key.is(g.key.domain, Variant::Flexible, BetaMode::TdToV)),
        ),
        (
            "PEARL-uniform",
            groups
                .iter()
                .any(|g| g.key.is(g.key.domain, Variant::Uniform, BetaMode::TdToV)),
        ),
    ] {
        if has {
            out.push(name);
        }
    }
    for a in Algo::ALL.into_iter().filter(|a| !a.is_pearl()) {
        if groups.iter().any(|g| g.key.algo == a) {
            out.push(a.display_name());
        }
    }
    out
}

/// "β ablation": the figure, when `figure`.
fn ablation_section(w: &mut String, figure: bool) {
    let _ = writeln!(w, "\n## β ablation (paper: ablation figure)\n");
    if figure {
        let _ = writeln!(
            w,
            "PEARL-flexible with β annealed from TD to V (TD-to-V; the paper's \"TD+V\": β = 1 \
             falling by 0.02 per refinement), TD only (β = 1) and V only (β = 0), for the \
             domains that have ablation runs; mean ± 1 standard deviation over trials as \
             above.\n"
        );
        let _ = writeln!(
            w,
            "![beta ablation]({ABLATION_FIGURE}.png) ([SVG]({ABLATION_FIGURE}.svg))"
        );
    } else {
        let _ = writeln!(w, "No ablation runs (β = TD or V) were given.");
    }
}

/// The rows of the sizes table: every experiment given, and every PEARL-flexible setting of
/// the paper's table, in [`GroupKey`] order.
fn size_rows(groups: &[Group]) -> Vec<GroupKey> {
    let mut keys: Vec<GroupKey> = groups
        .iter()
        .filter(|g| !g.key.is_baseline())
        .map(|g| g.key.clone())
        .collect();
    for (domain, _) in PAPER_ABSTRACTION_SIZES {
        for beta in [BetaMode::TdToV, BetaMode::Td, BetaMode::V] {
            if !keys.iter().any(|k| k.is(domain, Variant::Flexible, beta)) {
                keys.push(GroupKey::plain(domain, Variant::Flexible, beta));
            }
        }
    }
    keys.sort();
    keys
}

/// "Final abstraction sizes": ours beside the paper's table.
fn sizes_section(w: &mut String, groups: &[Group]) {
    let _ = writeln!(
        w,
        "\n## Final abstraction sizes (paper: table \"Abstraction sizes\")\n"
    );
    let _ = writeln!(
        w,
        "Abstract states (SPA-CAT leaves) and abstract actions (APT leaves over all abstract \
         states) at the end of training, for PEARL (the baselines have no abstraction). The \
         paper's table lists one size per PEARL-flexible setting without saying what it \
         counts; it is shown beside the abstract states.\n"
    );
    let _ = writeln!(
        w,
        "| domain | variant | β | trials | abstract states | abstract actions | paper |"
    );
    let _ = writeln!(w, "|---|---|---|---:|---:|---:|---:|");
    for k in size_rows(groups) {
        let paper = PAPER_ABSTRACTION_SIZES
            .iter()
            .find(|(d, _)| *d == k.domain)
            .filter(|_| k.variant == Variant::Flexible)
            .map_or_else(
                || "— (not in the paper)".to_string(),
                |(_, v)| v[beta_rank(k.beta)].to_string(),
            );
        let g = groups.iter().find(|g| g.key == k);
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {} |",
            k.domain,
            k.variant_cell(),
            beta_name(k.beta),
            g.map_or(0, |g| g.exp.trials.len()),
            g.map_or_else(|| "no runs".into(), |g| pm(g.states, 1)),
            g.map_or_else(|| "no runs".into(), |g| pm(g.actions, 1)),
            paper
        );
    }
}

/// The paper's runtime of an experiment's method in its domain (PEARL of its variant, MP-DQN
/// or HyAR, as printed), "—" unless the paper has it (a PEARL experiment at β = TD-to-V, or a
/// baseline).
fn paper_runtime(key: &GroupKey) -> String {
    let Some(r) = PAPER_RUNTIMES.iter().find(|r| r.0 == key.domain) else {
        return "—".into();
    };
    match key.algo {
        Algo::Pearl if key.beta != BetaMode::TdToV => "—".into(),
        Algo::Pearl if key.variant == Variant::Flexible => format!("{:.2}", r.1),
        Algo::Pearl => format!("{:.2}", r.2),
        Algo::Mpdqn => r.3.to_string(),
        Algo::Hyar => r.4.to_string(),
    }
}

/// A method column of the runtime comparison: PEARL of a variant (β = TD-to-V), or a
/// baseline.
#[derive(Clone, Copy)]
enum MethodColumn {
    Pearl(Variant),
    Baseline(Algo),
}

impl MethodColumn {
    /// PEARL-flexible, PEARL-uniform, then each baseline.
    fn all() -> Vec<MethodColumn> {
        let mut cols = vec![
            MethodColumn::Pearl(Variant::Flexible),
            MethodColumn::Pearl(Variant::Uniform),
        ];
        cols.extend(
            Algo::ALL
                .into_iter()
                .filter(|a| !a.is_pearl())
                .map(MethodColumn::Baseline),
        );
        cols
    }

    fn name(self) -> String {
        match self {
            MethodColumn::Pearl(v) => format!("PEARL-{v}"),
            MethodColumn::Baseline(a) => a.display_name().to_string(),
        }
    }

    /// Whether `k` is an experiment of this method in `domain`.
    fn holds(self, k: &GroupKey, domain: Domain) -> bool {
        match self {
            MethodColumn::Pearl(v) => k.is(domain, v, BetaMode::TdToV),
            MethodColumn::Baseline(a) => k.is_algo(domain, a),
        }
    }
}

/// "Wall time per trial": ours beside the paper's runtime table, per experiment and then per
/// domain and method side by side.
fn wall_time_section(w: &mut String, groups: &[Group]) {
    let _ = writeln!(
        w,
        "\n## Wall time per trial (paper: table \"Runtime comparison\")\n"
    );
    let _ = writeln!(
        w,
        "Ours: `wall_s` of each trial's `done.json` (one trial on one thread; trials of a run \
         may have run in parallel and shared the machine), its mean over trials and its sum \
         over trials. The run directories do not record their machine, so the report names \
         none. The paper's times are as printed, on a machine it does not name, without saying \
         whether they are per trial or per 50 trials; its baselines' \"> 345600\" are runs it \
         stopped after 4 days. A run with fewer episodes than the paper's budget (its label \
         says `episodes=`) costs less in proportion, and a baseline that fails runs every \
         episode to the horizon.\n"
    );
    let _ = writeln!(
        w,
        "| domain | method | β | trials | episodes | ours: s per trial | ours: s, all trials | paper (s) |"
    );
    let _ = writeln!(w, "|---|---|---|---:|---:|---:|---:|---:|");
    for g in groups {
        let total: f64 = g.exp.trials.iter().map(|(r, _)| r.wall_s).sum();
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} | {:.1} | {} |",
            g.key.domain,
            g.key.variant_cell(),
            g.key.beta_cell(),
            g.exp.trials.len(),
            g.exp.config.episodes,
            pm(g.wall_s, 2),
            total,
            paper_runtime(&g.key),
        );
    }
    // Side by side, as the paper's table: the unlabelled experiment of each method (else the
    // first in report order).
    let cols = MethodColumn::all();
    let _ = writeln!(
        w,
        "\nSide by side, as in the paper's table: ours (mean s per trial, and the episodes per \
         trial) / the paper's (s). Where a method has several experiments in a domain, the \
         unlabelled one (else the first above).\n"
    );
    let mut header = String::from("| domain |");
    let mut rule = String::from("|---|");
    for name in cols.iter().map(|c| c.name()) {
        let _ = write!(header, " {name}: ours | {name}: paper |");
        rule.push_str("---:|---:|");
    }
    let _ = writeln!(w, "{header}\n{rule}");
    for d in Domain::ALL {
        let mut row = format!("| {d} |");
        for col in &cols {
            let of: Vec<&Group> = groups.iter().filter(|g| col.holds(&g.key, d)).collect();
            let g = of
                .iter()
                .find(|g| g.key.label.is_empty())
                .or_else(|| of.first())
                .copied();
            let ours = g.map_or_else(
                || "no runs".to_string(),
                |g| match g.wall_s {
                    Some(s) => format!("{:.1} ({} ep.)", s.mean, g.exp.config.episodes),
                    None => "—".into(),
                },
            );
            let paper = match g {
                Some(g) => paper_runtime(&g.key),
                None => {
                    // The paper's cell of the column's method, without a run of ours.
                    let key = groups
                        .iter()
                        .map(|g| g.key.clone())
                        .chain(expected_groups())
                        .find(|k| col.holds(k, d));
                    key.map_or_else(|| "—".into(), |k| paper_runtime(&k))
                }
            };
            let _ = write!(row, " {ours} | {paper} |");
        }
        let _ = writeln!(w, "{row}");
    }
}

/// "Greedy success": final success and episodes to success 0.5 and 0.9.
fn success_section(w: &mut String, groups: &[Group]) {
    let _ = writeln!(w, "\n## Greedy success\n");
    let _ = writeln!(
        w,
        "Final greedy success rate (last evaluation), and the training episodes at the first \
         evaluation whose greedy success rate reaches 0.5 and 0.9: mean ± std over the trials \
         that reach it, and how many do. The paper reports these only as curves. \"end ≥ 0.9\": \
         trials whose final success is at least 0.9; \"fell\": trials with an evaluation more \
         than 0.3 below their best so far after they first reached 0.9 (a collapse the final \
         number can hide).\n"
    );
    let _ = writeln!(
        w,
        "| domain | variant | β | trials | final success | episodes to 0.5 | reached 0.5 | episodes to 0.9 | reached 0.9 | end ≥ 0.9 | fell |"
    );
    let _ = writeln!(w, "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    for g in groups {
        let mut cells = Vec::new();
        for r in &g.reach {
            cells.push(pm(r.episodes, 0));
            cells.push(format!("{}/{}", r.reached, r.trials));
        }
        let n = g.exp.trials.len();
        cells.push(format!("{}/{n}", g.ended_stable));
        cells.push(format!("{}/{n}", g.falling));
        let _ = writeln!(
            w,
            "| {} | {} | {} | {} | {} | {} |",
            g.key.domain,
            g.key.variant_cell(),
            g.key.beta_cell(),
            g.exp.trials.len(),
            pm(g.final_success, 3),
            cells.join(" | ")
        );
    }
}

/// Write the report on the runs in `dirs` (run directories or compact copies) into `out`
/// (created): `README.md` and the figures.
///
/// # Errors
/// Loading a group fails (see [`load_groups`]); writing a file or drawing fails.
pub fn write_report(dirs: &[PathBuf], out: &Path) -> Result<ReportOutput, HostError> {
    let groups = load_groups(dirs)?;
    fs::create_dir_all(out).map_err(|e| HostError::io("create directory", out, e))?;
    let mut figures = Vec::new();
    let mut labels: Vec<String> = groups.iter().map(|g| g.key.label.clone()).collect();
    labels.sort();
    labels.dedup();
    // Learning curves: all four domains, PEARL flexible and uniform, and the baselines.
    let columns: Vec<(Domain, Vec<&Group>)> = Domain::ALL
        .iter()
        .map(|&d| {
            let gs = groups
                .iter()
                .filter(|g| {
                    g.key.domain == d && (g.key.is_baseline() || g.key.beta == BetaMode::TdToV)
                })
                .collect();
            (d, gs)
        })
        .collect();
    let shown: Vec<&Group> = columns
        .iter()
        .flat_map(|(_, g)| g.iter().copied())
        .collect();
    let have_curves = !shown.is_empty();
    if have_curves {
        let curves = CurvesFigure {
            title: CurvesFigure::titled(&methods_shown(&groups).join(" vs "), &shown),
            columns,
            labels: labels.clone(),
        };
        let stem = out.join(CURVES_FIGURE);
        plot::render(&curves, &stem, (1800, 860))?;
        figures.push(stem.with_extension("png"));
        figures.push(stem.with_extension("svg"));
    }
    // Ablation: the domains with a TD or V run.
    let columns: Vec<(Domain, Vec<&Group>)> = Domain::ALL
        .iter()
        .filter(|&&d| {
            !find_all(&groups, d, Variant::Flexible, BetaMode::Td).is_empty()
                || !find_all(&groups, d, Variant::Flexible, BetaMode::V).is_empty()
        })
        .map(|&d| {
            let gs = groups
                .iter()
                .filter(|g| {
                    g.key.domain == d && !g.key.is_baseline() && g.key.variant == Variant::Flexible
                })
                .collect();
            (d, gs)
        })
        .collect();
    let have_ablation = !columns.is_empty();
    if have_ablation {
        let n = u32::try_from(columns.len()).unwrap_or(4);
        let shown: Vec<&Group> = columns
            .iter()
            .flat_map(|(_, g)| g.iter().copied())
            .collect();
        let ablation = CurvesFigure {
            title: CurvesFigure::titled(
                "PEARL-flexible, β ablation: TD-to-V, TD (β = 1), V (β = 0)",
                &shown,
            ),
            columns,
            labels,
        };
        let stem = out.join(ABLATION_FIGURE);
        plot::render(&ablation, &stem, ((450 * n).max(900), 860))?;
        figures.push(stem.with_extension("png"));
        figures.push(stem.with_extension("svg"));
    }
    let md = markdown(&groups, (have_curves, have_ablation));
    let path = out.join("README.md");
    output::write_atomic(&path, md.as_bytes())?;
    Ok(ReportOutput {
        markdown: path,
        figures,
        groups: groups.iter().map(|g| g.key.clone()).collect(),
        missing: missing_settings(&groups),
    })
}

/// Run `pearl report`.
///
/// # Errors
/// See [`write_report`].
pub fn run(args: &ReportArgs) -> Result<ReportOutput, HostError> {
    let report = write_report(&args.runs, &args.out)?;
    println!("wrote {}", report.markdown.display());
    for f in &report.figures {
        println!("wrote {}", f.display());
    }
    if !report.missing.is_empty() {
        let names: Vec<String> = report.missing.iter().map(GroupKey::name).collect();
        eprintln!("note: no runs for {}", names.join(", "));
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reach_is_first_crossing() {
        let e = |episode, success_rate| EvalRecord {
            episode,
            success_rate,
            mean_return: 0.0,
        };
        let evals = [e(100, 0.2), e(200, 0.5), e(300, 0.4), e(400, 0.95)];
        assert_eq!(episodes_to_reach(&evals, 0.5), Some(200));
        assert_eq!(episodes_to_reach(&evals, 0.9), Some(400));
        assert_eq!(episodes_to_reach(&evals, 0.99), None);
    }

    #[test]
    fn a_fall_is_more_than_the_drop_after_the_level() {
        let curve = |xs: &[f64]| -> Vec<EvalRecord> {
            xs.iter()
                .zip(1..)
                .map(|(&success_rate, k)| EvalRecord {
                    episode: 100 * k,
                    success_rate,
                    mean_return: 0.0,
                })
                .collect()
        };
        let f = |xs: &[f64]| falls(&curve(xs), STABLE_LEVEL, FALL_DROP);
        // Dropping before reaching 0.9 is not watched.
        assert!(!f(&[0.8, 0.1, 0.95, 0.9]));
        // After 0.9: more than 0.3 below the running best falls, exactly 0.3 does not.
        assert!(f(&[0.2, 0.95, 0.64]));
        assert!(!f(&[0.2, 1.0, 0.7, 1.0]));
        assert!(f(&[0.2, 1.0, 0.69]));
        // The running best counts, not the first value at the level.
        assert!(f(&[0.9, 1.0, 0.65]));
        assert!(!f(&[0.9, 0.61]));
        assert!(!f(&[]));
    }

    #[test]
    fn keys_sort_in_paper_order() {
        let mut k = expected_groups();
        k.reverse();
        k.sort();
        assert_eq!(k, expected_groups());
        assert_eq!(k[0].domain, Domain::Office);
        assert_eq!(k[0].variant, Variant::Flexible);
    }

    fn preset(family: Family, overrides: &[&str]) -> Config {
        preset_of(family, Domain::Office, overrides)
    }

    /// The flexible preset of `family` and `domain` with `overrides`.
    fn preset_of(family: Family, domain: Domain, overrides: &[&str]) -> Config {
        let o: Vec<crate::config::Override> = overrides
            .iter()
            .map(|s| crate::config::Override::from_set(s).unwrap())
            .collect();
        presets::find(family, domain, Variant::Flexible)
            .unwrap()
            .resolve(&o)
            .unwrap()
    }

    #[test]
    fn labels_say_what_differs() {
        let r = preset(Family::Reference, &["episodes=300"]);
        let p = preset(Family::PaperTables, &["episodes=300"]);
        let rff = preset(Family::Reference, &["episodes=300", "kernel=\"rff\""]);
        assert_eq!(
            describe(&p),
            vec![
                ("preset".to_string(), "paper-tables".to_string()),
                ("episodes".to_string(), "300".to_string())
            ]
        );
        assert_eq!(
            labels(&[&r, &p, &rff]),
            vec![
                "preset=reference",
                "preset=paper-tables",
                "preset=reference, kernel=rff"
            ]
        );
        // One configuration per setting: no labels.
        assert_eq!(labels(&[&r]), vec![""]);
        // A [plus] switch on the reference preset is described against the reference by that
        // key alone (config.toml leaves out a [plus] table at its defaults, and some keys at
        // theirs; neither counts as a difference).
        let av = preset(
            Family::Reference,
            &["episodes=300", "plus.alpha_visits=true"],
        );
        assert_eq!(
            describe(&av),
            vec![
                ("preset".to_string(), "reference".to_string()),
                ("episodes".to_string(), "300".to_string()),
                ("plus.alpha_visits".to_string(), "true".to_string())
            ]
        );
        assert_eq!(labels(&[&r, &av]), vec!["", "plus.alpha_visits=true"]);
        // A key left out at its default is named with that default, not an empty value: the
        // Soccer plus preset without its bonus fade.
        let soccer_plus = |o: &[&str]| preset_of(Family::Plus, Domain::Soccer, o);
        let unfaded = soccer_plus(&["plus.bootstrap_bonus_fade=[]"]);
        assert_eq!(
            describe(&unfaded),
            vec![
                ("preset".to_string(), "plus".to_string()),
                ("plus.bootstrap_bonus_fade".to_string(), "[]".to_string())
            ]
        );
        assert_eq!(
            labels(&[&soccer_plus(&[]), &unfaded]),
            vec!["", "plus.bootstrap_bonus_fade=[]"]
        );
        // β is its own column, not a label.
        let td = preset(Family::Reference, &["episodes=300", "beta_mode=\"td\""]);
        assert_eq!(labels(&[&r, &td]), vec!["", ""]);
    }

    /// Office's MP-DQN configuration over the reference protocol, with `overrides`.
    fn mpdqn(overrides: &[&str]) -> Config {
        let o: Vec<crate::config::Override> = overrides
            .iter()
            .map(|s| crate::config::Override::from_set(s).unwrap())
            .collect();
        let pearl = presets::find(Family::Reference, Domain::Office, Variant::Flexible).unwrap();
        let text = presets::find_mpdqn(Domain::Office)
            .unwrap()
            .over(pearl)
            .unwrap();
        Config::resolve(&text, Origin::Preset("test".into()), &o).unwrap()
    }

    #[test]
    fn a_baseline_is_described_against_its_own_preset() {
        let mp = mpdqn(&["episodes=300"]);
        assert_eq!(mp.algo, Algo::Mpdqn);
        // Not `algo`, not the [mpdqn] table, not its copy of `episodes`.
        assert_eq!(
            describe(&mp),
            vec![
                ("preset".to_string(), "reference".to_string()),
                ("episodes".to_string(), "300".to_string())
            ]
        );
        let changed = mpdqn(&["episodes=300", "mpdqn.gamma=0.9"]);
        assert_eq!(labels(&[&mp, &changed]), vec!["", "mpdqn.gamma=0.9"]);
        // Beside PEARL's run of the same protocol, neither needs a label.
        let r = preset(Family::Reference, &["episodes=300"]);
        assert_eq!(labels(&[&r, &mp]), vec!["", ""]);
    }

    #[test]
    fn verdicts_follow_direction_and_level() {
        let w = |r_plus: f64, r_minus: f64, p: f64| stats::Wilcoxon {
            n: 10,
            n_nonzero: 10,
            r_plus,
            r_minus,
            statistic: r_plus.min(r_minus),
            p,
            route: stats::Route::Exact,
        };
        let r = |w, better| PairedResult {
            w,
            mean: 0.0,
            median: 0.0,
            better,
        };
        assert_eq!(r(w(50.0, 5.0, 0.01), Better::Higher).verdict(), "better");
        assert_eq!(r(w(50.0, 5.0, 0.01), Better::Lower).verdict(), "worse");
        assert_eq!(r(w(5.0, 50.0, 0.01), Better::Lower).verdict(), "better");
        assert_eq!(
            r(w(50.0, 5.0, 0.06), Better::Higher).verdict(),
            "no significant difference"
        );
        let mut zero = w(0.0, 0.0, f64::NAN);
        zero.n_nonzero = 0;
        assert!(
            r(zero, Better::Higher)
                .verdict()
                .contains("every pair equal")
        );
    }
}
