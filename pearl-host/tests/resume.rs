//! Resumable learning state (model format version 4, 5 with `plus.alpha_visits`, 6 with
//! `plus.greedy_average` or `plus.refine_after_success`; versions 2 and 3 of older files): a
//! trial
//! stopped at a refinement boundary,
//! saved to `model.bin` bytes, restored into fresh arenas and continued is bit for bit the
//! uninterrupted trial; corrupted model files are errors, never panics.

use pearl_core::tree::Node;
use pearl_host::config::{Config, Domain, Kernel, Variant};
use pearl_host::learner::OwnedStorage;
use pearl_host::model::{
    MODEL_VERSION, MODEL_VERSION_AVERAGE, MODEL_VERSION_GUARD, MODEL_VERSION_GUARD_POOL,
    MODEL_VERSION_LINEAR, MODEL_VERSION_RFF, MODEL_VERSION_VISITS, ModelDump,
};
use pearl_host::presets::{self, Family};
use pearl_host::trial::{
    MODEL_FILE, POLICY_FILE, Progress, TrialOutput, make_env, resume_trial, run_trial,
    run_trial_until, storage_sizes,
};
use proptest::prelude::*;

/// Office with a tiny budget: 600 episodes, refinement and evaluation every 100.
fn config(variant: Variant) -> Config {
    let mut cfg = presets::find(Family::PaperTables, Domain::Office, variant)
        .expect("preset")
        .resolve(&[])
        .expect("valid preset");
    cfg.episodes = 600;
    cfg.n_refine = 100;
    cfg.eval_every = 100;
    cfg.eval_episodes = 20;
    cfg
}

fn artifact<'a>(out: &'a TrialOutput, name: &str) -> &'a [u8] {
    &out.artifacts
        .iter()
        .find(|(n, _)| n == name)
        .expect("artifact")
        .1
}

fn check_resume_is_exact(variant: Variant, trial: u64) {
    check_resume_is_exact_with(config(variant), trial);
}

fn check_resume_is_exact_with(cfg: Config, trial: u64) {
    let variant = cfg.variant;
    let full = run_trial(&cfg, trial, &mut |_: Progress| {}).expect("full run");
    let first = run_trial_until(&cfg, trial, 300, &mut |_: Progress| {}).expect("first half");
    assert_eq!(first.episodes.len(), 300);
    let saved = artifact(&first, MODEL_FILE).to_vec();
    let mut seen = 0u32;
    let second = resume_trial(&cfg, trial, &saved, 300, &mut |p| {
        if let Progress::Episode(_) = p {
            seen += 1;
        }
    })
    .expect("resumed run");
    assert_eq!(seen, 300);
    assert_eq!(second.episodes.first().map(|e| e.episode), Some(301));
    // Every record, bit for bit (PartialEq on f64 fields; compare bits as well for -0.0/NaN).
    let episodes: Vec<_> = first
        .episodes
        .iter()
        .chain(&second.episodes)
        .copied()
        .collect();
    assert_eq!(episodes, full.episodes);
    for (a, b) in episodes.iter().zip(&full.episodes) {
        assert_eq!(a.ret.to_bits(), b.ret.to_bits());
        assert_eq!(a.epsilon.to_bits(), b.epsilon.to_bits());
    }
    let evals: Vec<_> = first.evals.iter().chain(&second.evals).copied().collect();
    assert_eq!(evals.len(), 6);
    assert_eq!(evals, full.evals);
    assert_eq!(
        (
            second.abstract_states,
            second.abstract_actions,
            second.refine_full
        ),
        (
            full.abstract_states,
            full.abstract_actions,
            full.refine_full
        )
    );
    // The abstraction grew after the boundary, so the comparison is not vacuous.
    assert!(full.abstract_states > first.abstract_states);
    eprintln!(
        "{variant:?}: states {} -> {}, actions {} -> {}, model {} bytes, final success {:?}",
        first.abstract_states,
        full.abstract_states,
        first.abstract_actions,
        full.abstract_actions,
        saved.len(),
        full.evals.last().map(|e| e.success_rate)
    );
    // (Not `assert_eq!`: the files are megabytes.)
    for name in [MODEL_FILE, POLICY_FILE] {
        let (a, b) = (artifact(&second, name), artifact(&full, name));
        assert!(a == b, "{name} differs: {} vs {} bytes", a.len(), b.len());
    }
    // The end-of-trial model is not at a boundary (no refinement after the last episode), so
    // it cannot be resumed: a clear error.
    let end = artifact(&full, MODEL_FILE);
    let e = resume_trial(&cfg, trial, end, 600, &mut |_| {}).unwrap_err();
    assert!(e.message.contains("boundary"), "{e}");
}

#[test]
fn office_uniform_resumes_exactly() {
    check_resume_is_exact(Variant::Uniform, 1);
}

#[test]
fn office_flexible_resumes_exactly() {
    check_resume_is_exact(Variant::Flexible, 2);
}

/// With RFF splits: the checkpoint carries the RFF classifiers (in version 4, as in version 3).
#[test]
fn office_flexible_rff_resumes_exactly() {
    let mut cfg = config(Variant::Flexible);
    cfg.kernel = Kernel::Rff;
    let first = run_trial_until(&cfg, 2, 300, &mut |_| {}).expect("first half");
    let m = ModelDump::from_bytes(artifact(&first, MODEL_FILE)).expect("decodes");
    assert_eq!(m.version, MODEL_VERSION);
    assert!(!m.rff.is_empty(), "the first half made RFF splits");
    assert!(m.classifiers.is_empty());
    // A malformed RFF classifier is an error naming it.
    let mut bad = m.clone();
    bad.rff[0].phase[0] = f32::NAN;
    let env = make_env(&cfg).expect("env");
    let mut storage = OwnedStorage::<f32>::new(&storage_sizes(&cfg));
    let bytes = bad.to_bytes().expect("bytes");
    let e = ModelDump::from_bytes(&bytes)
        .expect("decodes")
        .restore(&cfg, &env, &mut storage)
        .err()
        .expect("refused");
    assert!(e.contains("RFF classifier 0"), "{e}");
    // The same model as an older version 3 file (no checksum) still restores.
    let mut v3 = m.clone();
    v3.version = MODEL_VERSION_RFF;
    let mut storage = OwnedStorage::<f32>::new(&storage_sizes(&cfg));
    let back = ModelDump::from_bytes(&v3.to_bytes().expect("bytes")).expect("decodes");
    assert_eq!(back.rff, m.rff);
    assert!(back.restore(&cfg, &env, &mut storage).is_ok());
    // A version 2 file cannot carry them: the RFF nodes then name missing classifiers.
    let mut v2 = m.clone();
    v2.version = MODEL_VERSION_LINEAR;
    let mut storage = OwnedStorage::<f32>::new(&storage_sizes(&cfg));
    let e = ModelDump::from_bytes(&v2.to_bytes().expect("bytes"))
        .expect("decodes")
        .restore(&cfg, &env, &mut storage)
        .err()
        .expect("refused");
    assert!(e.contains("SPA-CAT node"), "{e}");
    check_resume_is_exact_with(cfg, 2);
}

/// With `plus.frozen_params` (the Soccer `plus` preset: kick-to's `y` frozen): a resumed trial
/// is exact, and no kick-to node is ever cut on `y`, before or after the resume (a cut on both
/// parameters would make 4 children, on `x` alone 2).
#[test]
fn soccer_frozen_params_resume_exactly_and_stay_frozen() {
    let mut cfg = presets::find(Family::Plus, Domain::Soccer, Variant::Uniform)
        .expect("preset")
        .resolve(&[])
        .expect("valid preset");
    assert_eq!(cfg.plus.frozen_params, vec![[0, 1]]);
    cfg.episodes = 600;
    cfg.eval_every = 100;
    cfg.eval_episodes = 20;
    check_resume_is_exact_with(cfg.clone(), 1);
    let full = run_trial(&cfg, 1, &mut |_| {}).expect("full run");
    let m = ModelDump::from_bytes(artifact(&full, MODEL_FILE)).expect("decodes");
    let kick_splits: Vec<u32> = m
        .apt
        .iter()
        .filter(|n| n.is_used() && n.label() == 0)
        .filter_map(|n| n.children().map(|c| c.len))
        .collect();
    assert!(
        kick_splits.len() > 512 * 31,
        "the initial bisections and some refinements: {}",
        kick_splits.len()
    );
    assert!(
        kick_splits.iter().all(|&n| n == 2),
        "a kick-to node cut on y"
    );
}

/// With `plus.alpha_visits`: the checkpoint carries every pair's update count (version 5),
/// the trial resumes exactly, and a checkpoint without the counts is refused by name.
#[test]
fn office_alpha_visits_resumes_exactly_with_its_update_counts() {
    let mut cfg = config(Variant::Uniform);
    cfg.plus.alpha_visits = true;
    let first = run_trial_until(&cfg, 4, 300, &mut |_| {}).expect("first half");
    let m = ModelDump::from_bytes(artifact(&first, MODEL_FILE)).expect("decodes");
    assert_eq!(m.version, MODEL_VERSION_VISITS);
    assert_eq!(m.visits.len(), m.apt.len());
    assert!(
        m.visits.iter().any(|&n| n > 1),
        "pairs were updated more than once"
    );
    // Counts dropped (as a version 4 file of the same trial): refused, naming them.
    let mut v4 = m.clone();
    v4.version = MODEL_VERSION;
    v4.visits.clear();
    let e = restore_refusal(&cfg, &v4);
    assert!(e.contains("update counts"), "{e}");
    // Counts of the wrong length: a malformed file.
    let mut short = m.clone();
    short.visits.pop();
    let e = ModelDump::from_bytes(&short.to_bytes().expect("bytes")).unwrap_err();
    assert!(e.contains("update counts"), "{e}");
    check_resume_is_exact_with(cfg.clone(), 4);
    // Resuming with the counts zeroed would not be exact: they matter.
    let mut zeroed = m.clone();
    zeroed.visits.iter_mut().for_each(|n| *n = 0);
    let full = run_trial(&cfg, 4, &mut |_| {}).expect("full run");
    let wrong = resume_trial(
        &cfg,
        4,
        &zeroed.to_bytes().expect("bytes"),
        300,
        &mut |_| {},
    )
    .expect("resumes");
    assert_ne!(wrong.episodes, full.episodes[300..]);
    // explore_visits alone counts the updates too: version 5, and exact.
    let mut ev = config(Variant::Uniform);
    ev.plus.explore_visits = true;
    let first = run_trial_until(&ev, 4, 300, &mut |_| {}).expect("first half");
    let m = ModelDump::from_bytes(artifact(&first, MODEL_FILE)).expect("decodes");
    assert_eq!(
        (m.version, m.visits.len()),
        (MODEL_VERSION_VISITS, m.apt.len())
    );
    check_resume_is_exact_with(ev, 4);
    // So does bootstrap_bonus alone, fading over episodes 200-500 across the resume at 300
    // (the resumed agent must take up the fade at its own episode count).
    let mut bb = config(Variant::Uniform);
    bb.plus.bootstrap_bonus = 0.01;
    bb.plus.bootstrap_bonus_fade = vec![200, 500];
    let first = run_trial_until(&bb, 4, 300, &mut |_| {}).expect("first half");
    let m = ModelDump::from_bytes(artifact(&first, MODEL_FILE)).expect("decodes");
    assert_eq!(
        (m.version, m.visits.len()),
        (MODEL_VERSION_VISITS, m.apt.len())
    );
    check_resume_is_exact_with(bb, 4);
    // Without the switches the model stays version 4, without counts.
    let plain = run_trial_until(&config(Variant::Uniform), 4, 300, &mut |_| {}).expect("plain");
    let p = ModelDump::from_bytes(artifact(&plain, MODEL_FILE)).expect("decodes");
    assert_eq!((p.version, p.visits.len()), (MODEL_VERSION, 0));
}

/// With `plus.greedy_average`: the checkpoint carries every pair's Q average (version 6), the
/// trial resumes exactly, and a checkpoint without the averages, with averages of the wrong
/// length or with a non-finite one is refused by name.
#[test]
fn office_greedy_average_resumes_exactly_with_its_averages() {
    let mut cfg = config(Variant::Uniform);
    cfg.plus.greedy_average = 0.02;
    let first = run_trial_until(&cfg, 4, 300, &mut |_| {}).expect("first half");
    let m = ModelDump::from_bytes(artifact(&first, MODEL_FILE)).expect("decodes");
    assert_eq!(m.version, MODEL_VERSION_AVERAGE);
    assert!(m.visits.is_empty());
    assert_eq!(m.q_average.len(), m.apt.len());
    assert_ne!(m.q_average, m.q, "the averages lag Q");
    // Averages dropped (as a version 4 file of the same trial): refused, naming them.
    let mut v4 = m.clone();
    v4.version = MODEL_VERSION;
    v4.q_average.clear();
    let e = restore_refusal(&cfg, &v4);
    assert!(e.contains("Q averages"), "{e}");
    // Of the wrong length, or not finite: a malformed file.
    let mut short = m.clone();
    short.q_average.pop();
    let e = ModelDump::from_bytes(&short.to_bytes().expect("bytes")).unwrap_err();
    assert!(e.contains("Q averages"), "{e}");
    let mut nan = m.clone();
    nan.q_average[3] = f32::NAN;
    let e = ModelDump::from_bytes(&nan.to_bytes().expect("bytes")).unwrap_err();
    assert!(e.contains("Q average of APT node 3"), "{e}");
    check_resume_is_exact_with(cfg.clone(), 4);
    // Resuming with the averages set to Q would not be exact: they are learning state.
    let mut reset = m.clone();
    reset.q_average = reset.q.clone();
    let full = run_trial(&cfg, 4, &mut |_| {}).expect("full run");
    let wrong = resume_trial(&cfg, 4, &reset.to_bytes().expect("bytes"), 300, &mut |_| {})
        .expect("resumes");
    let last = |out: &TrialOutput| {
        ModelDump::from_bytes(artifact(out, MODEL_FILE))
            .expect("decodes")
            .q_average
    };
    assert_ne!(last(&wrong), last(&full));
    // With update counts as well: both sections, version 6.
    let mut both = cfg.clone();
    both.plus.alpha_visits = true;
    let first = run_trial_until(&both, 4, 300, &mut |_| {}).expect("first half");
    let m = ModelDump::from_bytes(artifact(&first, MODEL_FILE)).expect("decodes");
    assert_eq!(
        (m.version, m.visits.len(), m.q_average.len()),
        (MODEL_VERSION_AVERAGE, m.apt.len(), m.apt.len())
    );
    check_resume_is_exact_with(both, 4);
}

/// With `plus.guard_episodes`: the checkpoint holds the incumbent policy's values and whether
/// there is one (version 7), the trial resumes exactly, and a checkpoint without them is
/// refused by name.
#[test]
fn office_guard_resumes_exactly_with_its_incumbent() {
    let mut cfg = config(Variant::Uniform);
    cfg.plus.greedy_average = 0.02;
    cfg.plus.guard_episodes = 5;
    let first = run_trial_until(&cfg, 4, 300, &mut |_| {}).expect("first half");
    let m = ModelDump::from_bytes(artifact(&first, MODEL_FILE)).expect("decodes");
    assert_eq!(m.version, MODEL_VERSION_GUARD);
    assert!(m.agent.guard_set);
    assert_eq!(m.q_guard.len(), m.apt.len());
    assert_eq!(m.greedy_values(), &m.q_guard[..]);
    // Without the incumbent (as a version 6 file of the same trial): refused, naming it.
    let mut v6 = m.clone();
    v6.version = MODEL_VERSION_AVERAGE;
    v6.q_guard.clear();
    let e = restore_refusal(&cfg, &v6);
    assert!(e.contains("incumbent values"), "{e}");
    // Of the wrong length, or not finite: a malformed file.
    let mut short = m.clone();
    short.q_guard.pop();
    let e = ModelDump::from_bytes(&short.to_bytes().expect("bytes")).unwrap_err();
    assert!(e.contains("incumbent values"), "{e}");
    let mut nan = m.clone();
    nan.q_guard[2] = f32::INFINITY;
    let e = ModelDump::from_bytes(&nan.to_bytes().expect("bytes")).unwrap_err();
    assert!(e.contains("incumbent value of APT node 2"), "{e}");
    check_resume_is_exact_with(cfg.clone(), 4);
    // The restored agent plays the saved incumbent, not Q or the averages: learning state.
    let back = ModelDump::from_bytes(&m.to_bytes().expect("bytes")).expect("decodes");
    let env = make_env(&cfg).expect("env");
    let mut storage = OwnedStorage::<f32>::new(&storage_sizes(&cfg));
    let (agent, _) = back.restore(&cfg, &env, &mut storage).expect("restores");
    assert!(agent.state().guard_set);
    assert_eq!(agent.q_guard(), &m.q_guard[..]);
    assert_eq!(agent.greedy_values(), &m.q_guard[..]);
    assert_ne!(agent.greedy_values(), agent.q_average());
}

/// With `plus.guard_pool`: the checkpoint holds the incumbent's validation record (version
/// 8), the trial resumes exactly, and a checkpoint without the record, or with an impossible
/// one, is refused by name.
#[test]
fn office_guard_pool_resumes_exactly_with_its_record() {
    let mut cfg = config(Variant::Uniform);
    cfg.plus.guard_episodes = 5;
    cfg.plus.guard_pool = true;
    let first = run_trial_until(&cfg, 4, 300, &mut |_| {}).expect("first half");
    let m = ModelDump::from_bytes(artifact(&first, MODEL_FILE)).expect("decodes");
    assert_eq!(m.version, MODEL_VERSION_GUARD_POOL);
    assert!(m.agent.guard_set);
    let record = m.agent.guard_record;
    // Three evaluations (episodes 100, 200, 300) of 5 validation episodes per policy.
    assert!(
        record.episodes >= 5 && record.episodes <= 15 && record.episodes.is_multiple_of(5),
        "{record:?}"
    );
    assert!(record.successes <= record.episodes);
    let back = ModelDump::from_bytes(&m.to_bytes().expect("bytes")).expect("decodes");
    assert_eq!(back.agent.guard_record, record);
    // As a version 7 file (no record): refused, naming the switch.
    let mut v7 = m.clone();
    v7.version = MODEL_VERSION_GUARD;
    let e = restore_refusal(
        &cfg,
        &ModelDump::from_bytes(&v7.to_bytes().expect("bytes")).expect("decodes"),
    );
    assert!(e.contains("plus.guard_pool"), "{e}");
    // More successes than episodes: a malformed file.
    let mut bad = m.clone();
    bad.agent.guard_record.successes = bad.agent.guard_record.episodes + 1;
    let e = ModelDump::from_bytes(&bad.to_bytes().expect("bytes")).unwrap_err();
    assert!(e.contains("validation record"), "{e}");
    check_resume_is_exact_with(cfg.clone(), 4);
    // The record is learning state: restored, the agent holds it.
    let env = make_env(&cfg).expect("env");
    let mut storage = OwnedStorage::<f32>::new(&storage_sizes(&cfg));
    let (agent, _) = back.restore(&cfg, &env, &mut storage).expect("restores");
    assert_eq!(agent.state().guard_record, record);
}

/// With `plus.refine_after_success`: the checkpoint says whether a training episode has
/// succeeded (version 6), the trial resumes exactly, and an older checkpoint is refused by name.
#[test]
fn office_refine_after_success_resumes_exactly_with_its_flag() {
    // Trial 0 first succeeds in training episode 336: at the boundary after 300 it has not,
    // and has refined nothing (16 initial states); after the resume it succeeds and refines.
    let mut cfg = config(Variant::Uniform);
    cfg.plus.refine_after_success = true;
    let first = run_trial_until(&cfg, 0, 300, &mut |_| {}).expect("first half");
    assert_eq!(first.abstract_states, 16);
    let m = ModelDump::from_bytes(artifact(&first, MODEL_FILE)).expect("decodes");
    assert_eq!(m.version, MODEL_VERSION_AVERAGE);
    assert!(m.q_average.is_empty() && m.visits.is_empty());
    assert!(!m.agent.succeeded);
    // The flag survives the file both ways.
    for flag in [false, true] {
        let mut f = m.clone();
        f.agent.succeeded = flag;
        let back = ModelDump::from_bytes(&f.to_bytes().expect("bytes")).expect("decodes");
        assert_eq!(back.agent.succeeded, flag);
    }
    // As a version 4 file of the same trial: refused, naming the switch.
    let mut v4 = m.clone();
    v4.version = MODEL_VERSION;
    let e = restore_refusal(&cfg, &v4);
    assert!(e.contains("plus.refine_after_success"), "{e}");
    check_resume_is_exact_with(cfg.clone(), 0);
    // Trial 1 never succeeds in its 600 episodes and never refines; resumed as if it had
    // succeeded, it refines at the next boundary: the flag is learning state.
    let full = run_trial(&cfg, 1, &mut |_| {}).expect("full run");
    assert_eq!(full.abstract_states, 16);
    let first = run_trial_until(&cfg, 1, 300, &mut |_| {}).expect("first half");
    let mut wrong = ModelDump::from_bytes(artifact(&first, MODEL_FILE)).expect("decodes");
    wrong.agent.succeeded = true;
    let resumed = resume_trial(&cfg, 1, &wrong.to_bytes().expect("bytes"), 300, &mut |_| {})
        .expect("resumes");
    assert!(resumed.abstract_states > 16);
}

/// The boundary model of Office uniform trial 3 after 200 episodes (computed once).
fn boundary_model() -> &'static (Config, Vec<u8>) {
    static M: std::sync::OnceLock<(Config, Vec<u8>)> = std::sync::OnceLock::new();
    M.get_or_init(|| {
        let mut cfg = config(Variant::Uniform);
        cfg.episodes = 400;
        let first = run_trial_until(&cfg, 3, 200, &mut |_| {}).expect("first part");
        (cfg, artifact(&first, MODEL_FILE).to_vec())
    })
}

/// Decodes and restores (no learning): `Ok` when the bytes give an agent.
fn restore(cfg: &Config, bytes: &[u8]) -> Result<u32, String> {
    let model = ModelDump::from_bytes(bytes)?;
    let env = make_env(cfg).map_err(|e| e.message)?;
    let mut storage = OwnedStorage::<f32>::new(&storage_sizes(cfg));
    let (agent, _) = model.restore(cfg, &env, &mut storage)?;
    Ok(agent.episodes())
}

/// The error of restoring `m`, which must decode (the refusal comes from the restore).
fn restore_refusal(cfg: &Config, m: &ModelDump) -> String {
    let back = ModelDump::from_bytes(&m.to_bytes().expect("bytes")).expect("decodes");
    let env = make_env(cfg).expect("env");
    let mut storage = OwnedStorage::<f32>::new(&storage_sizes(cfg));
    back.restore(cfg, &env, &mut storage)
        .err()
        .expect("refused")
}

fn restore_dump(cfg: &Config, m: &ModelDump) -> Result<u32, String> {
    restore(cfg, &m.to_bytes().expect("bytes"))
}

#[test]
fn boundary_model_restores_and_targeted_corruptions_are_errors() {
    let (cfg, bytes) = boundary_model();
    assert_eq!(restore(cfg, bytes), Ok(200));
    let good = ModelDump::from_bytes(bytes).expect("decodes");
    assert!(good.nodes.len() > 1 && !good.memo.is_empty());

    // A model is written as version 4; another version is a clear error.
    assert_eq!(good.version, MODEL_VERSION);
    let mut m = good.clone();
    m.version = 1;
    let e = restore_dump(cfg, &m).unwrap_err();
    assert!(e.contains("version 1"), "{e}");
    let mut m = good.clone();
    m.version = MODEL_VERSION_GUARD_POOL + 1;
    assert!(restore_dump(cfg, &m).unwrap_err().contains("version 9"));
    // A byte appended to a version 4 model: the trailer no longer matches.
    let mut long = bytes.clone();
    long.push(0);
    assert!(
        restore(cfg, &long)
            .unwrap_err()
            .contains("checksum mismatch")
    );
    // The older version 2 layout (no checksum) is still read, and trailing bytes after it are
    // an error.
    let mut m = good.clone();
    m.version = MODEL_VERSION_LINEAR;
    let mut v2 = m.to_bytes().expect("bytes");
    assert_eq!(v2.len(), bytes.len() - 5, "no RFF section, no trailer");
    assert_eq!(restore(cfg, &v2), Ok(200));
    v2.push(0);
    assert!(restore(cfg, &v2).unwrap_err().contains("after its end"));
    // Another configuration.
    let mut other = cfg.clone();
    other.alpha *= 0.5;
    assert!(
        restore(&other, bytes)
            .unwrap_err()
            .contains("configuration")
    );
    // A node whose parent link is wrong.
    let mut m = good.clone();
    let last = m.nodes.len() - 1;
    if let Node::Leaf { parent, .. } = &mut m.nodes[last] {
        parent.0 = last as u16;
    }
    assert!(restore_dump(cfg, &m).unwrap_err().contains("SPA-CAT node"));
    // A leaf whose action count is off.
    let mut m = good.clone();
    let leaf = m.nodes.iter().position(Node::is_leaf).expect("a leaf");
    if let Node::Leaf { data, .. } = &mut m.nodes[leaf] {
        data.actions += 1;
    }
    assert!(restore_dump(cfg, &m).unwrap_err().contains("APT record"));
    // A truncated APT arena (leaves name roots past it).
    let mut m = good.clone();
    m.apt.truncate(m.apt.len() / 2);
    m.q.truncate(m.q.len() / 2);
    assert!(restore_dump(cfg, &m).is_err());
    // A non-finite Q value.
    let mut m = good.clone();
    m.q[0] = f32::NAN;
    assert!(restore_dump(cfg, &m).unwrap_err().contains("Q value 0"));
    // Not saved at a boundary.
    let mut m = good.clone();
    m.agent.at_boundary = false;
    assert!(restore_dump(cfg, &m).unwrap_err().contains("boundary"));
    // Memo slots out of range.
    let mut m = good.clone();
    m.memo.push((u64::MAX, m.memo[0].1));
    assert!(restore_dump(cfg, &m).unwrap_err().contains("memo"));
    // Every truncation is an error.
    for cut in [0, 3, 4, 10, bytes.len() / 2, bytes.len() - 1] {
        assert!(restore(cfg, &bytes[..cut]).is_err(), "cut at {cut}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Random byte flips and truncations never panic: the bytes either restore into an agent
    /// or give an error; a truncation always gives an error.
    #[test]
    fn corrupted_model_files_never_panic(
        flips in proptest::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..6),
        cut in proptest::option::of(any::<prop::sample::Index>()),
    ) {
        let (cfg, bytes) = boundary_model();
        let mut b = bytes.clone();
        for (i, x) in &flips {
            let k = i.index(b.len());
            b[k] ^= x;
        }
        let _ = restore(cfg, &b);
        if let Some(c) = cut {
            let n = c.index(bytes.len());
            prop_assert!(restore(cfg, &bytes[..n]).is_err());
        }
    }
}
