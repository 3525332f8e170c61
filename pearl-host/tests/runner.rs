//! The runner: results independent of the thread count, kill + resume identical to an
//! uninterrupted run, shards merging into the summary of one run, failing trials keeping the
//! others' files.
//!
//! The only field allowed to differ between two runs of the same trials is the measured wall
//! time (`wall_s` in `done.json`, `wall_s*` in `summary.json`): [`assert_same_tree`] compares
//! every other byte.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use pearl_host::config::{Config, Domain, Override, Variant};
use pearl_host::output::{self, Experiment, Summary};
use pearl_host::presets::{self, Family};
use pearl_host::runner::{self, Plan, RunReport};
use pearl_host::trial::{self, Progress, TrialError, TrialOutput};

const COMMAND: &str = "pearl train (test)";

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("runner-{name}"));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// A tiny budget: 30 episodes, an evaluation of 5 greedy episodes every 10.
fn tiny(extra: &[&str]) -> Config {
    let mut args = vec![
        "episodes=30",
        "eval_every=10",
        "eval_episodes=5",
        "n_refine=10",
    ];
    args.extend_from_slice(extra);
    let overrides: Vec<Override> = args
        .iter()
        .map(|a| Override::from_set(a).expect("KEY=VALUE"))
        .collect();
    presets::find(Family::PaperTables, Domain::Office, Variant::Flexible)
        .expect("preset")
        .resolve(&overrides)
        .expect("valid")
}

fn plan(out: &Path, first: u64, trials: u64, threads: usize, resume: bool) -> Plan {
    Plan {
        out: out.to_path_buf(),
        first_trial: first,
        trials,
        threads,
        resume,
        command: COMMAND.into(),
        progress: false,
        log_every: std::time::Duration::from_secs(60),
    }
}

/// The learner under test: the crate's `run_trial` (the stand-in now, the real agent later).
fn real(cfg: &Config, k: u64, p: &mut dyn FnMut(Progress)) -> Result<TrialOutput, TrialError> {
    trial::run_trial(cfg, k, p)
}

fn run(cfg: &Config, plan: &Plan) -> RunReport {
    runner::run(cfg, plan, real).unwrap_or_else(|e| panic!("{e}"))
}

/// Remove the measured wall times from a JSON document.
fn strip_wall(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(m) => {
            m.retain(|k, _| !k.starts_with("wall_s"));
            m.values_mut().for_each(strip_wall);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(strip_wall),
        _ => {}
    }
}

/// Every file under `dir` (relative path → bytes); JSON files without their wall times.
fn tree(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in fs::read_dir(dir).expect("list") {
            let path = e.expect("entry").path();
            if path.is_dir() {
                walk(root, &path, out);
                continue;
            }
            let rel = path.strip_prefix(root).expect("under root").to_path_buf();
            let mut bytes = fs::read(&path).expect("read");
            if path.extension().is_some_and(|x| x == "json") {
                let mut v: serde_json::Value = serde_json::from_slice(&bytes).expect("json");
                strip_wall(&mut v);
                bytes = serde_json::to_vec_pretty(&v).expect("json");
            }
            out.insert(rel, bytes);
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

fn assert_same_tree(a: &Path, b: &Path) {
    let ta = tree(a);
    let tb = tree(b);
    assert_eq!(
        ta.keys().collect::<Vec<_>>(),
        tb.keys().collect::<Vec<_>>(),
        "same files in {} and {}",
        a.display(),
        b.display()
    );
    for (k, va) in &ta {
        assert!(
            va == &tb[k],
            "{} differs between {} and {}",
            k.display(),
            a.display(),
            b.display()
        );
    }
}

#[test]
fn one_and_two_threads_give_identical_files() {
    let root = scratch("threads");
    let cfg = tiny(&[]);
    let (a, b) = (root.join("t1"), root.join("t2"));
    let ra = run(&cfg, &plan(&a, 0, 5, 1, false));
    let rb = run(&cfg, &plan(&b, 0, 5, 2, false));
    assert_eq!(ra.ran, vec![0, 1, 2, 3, 4]);
    assert_eq!(rb.ran, ra.ran);
    assert!(ra.failed.is_empty() && rb.failed.is_empty());
    // The files are there, with the promised columns.
    let eps = output::read_episodes(&a.join("trial_3/episodes.csv")).expect("episodes");
    assert_eq!(eps.len(), 30);
    assert_eq!(
        eps.iter().map(|e| e.episode).collect::<Vec<_>>(),
        (1..=30).collect::<Vec<_>>()
    );
    assert_eq!(
        output::read_evals(&a.join("trial_3/eval.csv"))
            .expect("evals")
            .len(),
        3
    );
    let head = fs::read_to_string(a.join("trial_0/episodes.csv")).expect("csv");
    assert!(
        head.starts_with("episode,return,success,steps,abstract_states,abstract_actions,epsilon\n")
    );
    let head = fs::read_to_string(a.join("trial_0/eval.csv")).expect("csv");
    assert!(head.starts_with("episode,success_rate,mean_return\n"));
    // Different trials differ (seed = trial index), so the comparison below is not vacuous.
    assert_ne!(
        fs::read(a.join("trial_0/episodes.csv")).expect("csv"),
        fs::read(a.join("trial_1/episodes.csv")).expect("csv")
    );
    assert_same_tree(&a, &b);
    // The summary: every trial, mean and std of the final success, the git commit, the command.
    let s: Summary = serde_json::from_slice(&fs::read(a.join("summary.json")).expect("summary"))
        .expect("summary json");
    assert_eq!(s.n_trials, 5);
    assert_eq!(
        s.trials
            .iter()
            .map(|t| (t.trial, t.seed))
            .collect::<Vec<_>>(),
        (0..5).map(|k| (k, k)).collect::<Vec<_>>()
    );
    let finals: Vec<f64> = s
        .trials
        .iter()
        .map(|t| t.final_success.expect("evaluated"))
        .collect();
    let mean = finals.iter().sum::<f64>() / 5.0;
    let std = (finals.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / 5.0).sqrt();
    assert!((s.final_success_mean.expect("mean") - mean).abs() < 1e-12);
    assert!((s.final_success_std.expect("std") - std).abs() < 1e-12);
    assert!(!s.git_commit.is_empty());
    assert_eq!(s.command, COMMAND);
    // The written configuration is the one run.
    assert_eq!(output::read_config(&a).expect("config.toml"), cfg);
}

/// A fake learner that counts its calls, so resume can be shown to skip finished trials.
fn counting<'a>(
    calls: &'a AtomicUsize,
) -> impl Fn(&Config, u64, &mut dyn FnMut(Progress)) -> Result<TrialOutput, TrialError> + Sync + 'a
{
    move |cfg, k, p| {
        calls.fetch_add(1, Ordering::SeqCst);
        trial::run_trial(cfg, k, p)
    }
}

#[test]
fn killed_and_resumed_run_equals_uninterrupted_run() {
    let root = scratch("resume");
    let cfg = tiny(&[]);
    let (a, b) = (root.join("whole"), root.join("killed"));
    run(&cfg, &plan(&a, 0, 4, 2, false));
    run(&cfg, &plan(&b, 0, 4, 2, false));

    // Simulate a kill during trials 2 and 3: trial 2 has a truncated CSV and a temporary file
    // of an interrupted atomic write, but no done.json; trial 3 never started; the summary was
    // never written.
    let t2 = b.join("trial_2");
    fs::remove_file(t2.join("done.json")).expect("rm done");
    let csv = fs::read(t2.join("episodes.csv")).expect("csv");
    fs::write(t2.join("episodes.csv"), &csv[..csv.len() / 2]).expect("truncate");
    fs::write(t2.join(".eval.csv.tmp-999-0"), b"partial").expect("temp");
    fs::remove_dir_all(b.join("trial_3")).expect("rm trial 3");
    fs::remove_file(b.join("summary.json")).expect("rm summary");

    // Without --resume, finished trials are not silently overwritten.
    let e = runner::run(&cfg, &plan(&b, 0, 4, 2, false), real).unwrap_err();
    assert!(e.to_string().contains("--resume"), "{e}");

    let calls = AtomicUsize::new(0);
    let r = runner::run(&cfg, &plan(&b, 0, 4, 1, true), counting(&calls)).expect("resume");
    assert_eq!(r.skipped, vec![0, 1]);
    assert_eq!(r.ran, vec![2, 3]);
    assert_eq!(
        calls.load(Ordering::SeqCst),
        2,
        "finished trials are not rerun"
    );
    assert_same_tree(&a, &b);

    // A resume with another configuration is refused, naming the key.
    let other = tiny(&["alpha=0.2"]);
    let e = runner::run(&other, &plan(&b, 0, 4, 1, true), real).unwrap_err();
    assert!(e.to_string().contains("alpha"), "{e}");
}

#[test]
fn shards_merge_into_the_summary_of_one_run() {
    let root = scratch("shards");
    let cfg = tiny(&[]);
    let whole = root.join("whole");
    let (s1, s2) = (root.join("shard_a"), root.join("shard_b"));
    run(&cfg, &plan(&whole, 0, 5, 2, false));
    run(&cfg, &plan(&s1, 0, 2, 1, false));
    run(&cfg, &plan(&s2, 2, 3, 2, false));

    let merged = Experiment::open(&[s2.clone(), s1.clone()]).expect("merge");
    assert_eq!(
        merged
            .trials
            .iter()
            .map(|(r, _)| r.trial)
            .collect::<Vec<_>>(),
        vec![0, 1, 2, 3, 4]
    );
    let mut m = serde_json::to_value(merged.summary(COMMAND.into())).expect("json");
    let mut w: serde_json::Value =
        serde_json::from_slice(&fs::read(whole.join("summary.json")).expect("summary"))
            .expect("json");
    strip_wall(&mut m);
    strip_wall(&mut w);
    assert_eq!(m, w);
    // Each trial's files are the same wherever it ran.
    for k in 0..5u64 {
        let shard = if k < 2 { &s1 } else { &s2 };
        for f in ["episodes.csv", "eval.csv"] {
            assert_eq!(
                fs::read(whole.join(format!("trial_{k}/{f}"))).expect("whole"),
                fs::read(shard.join(format!("trial_{k}/{f}"))).expect("shard"),
                "trial {k} {f}"
            );
        }
    }

    // Shards of another configuration are refused, naming both directories and the key.
    let odd = root.join("odd");
    run(&tiny(&["k_cap=3"]), &plan(&odd, 5, 1, 1, false));
    let e = Experiment::open(&[s1.clone(), odd.clone()])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("k_cap") && e.contains("shard_a") && e.contains("odd"),
        "{e}"
    );
    // The same trial twice is refused.
    let e = Experiment::open(&[whole.clone(), s1.clone()])
        .unwrap_err()
        .to_string();
    assert!(e.contains("trial 0 is in two directories"), "{e}");
    // One directory given twice is one directory.
    assert_eq!(
        Experiment::open(&[s1.clone(), s1.clone()])
            .expect("dedup")
            .trials
            .len(),
        2
    );
    // Shards may also share one directory: the summary covers every finished trial in it.
    let shared = root.join("shared");
    run(&cfg, &plan(&shared, 3, 2, 1, false));
    let r = run(&cfg, &plan(&shared, 0, 3, 2, false));
    assert_eq!(r.summary.n_trials, 5);
    assert_same_tree(&whole, &shared);
}

#[test]
fn failing_trials_keep_the_others_files() {
    let root = scratch("failing");
    let cfg = tiny(&[]);
    let out = root.join("run");
    let flaky = |cfg: &Config, k: u64, p: &mut dyn FnMut(Progress)| match k {
        1 => Err(TrialError {
            message: "arena exhausted on purpose".into(),
        }),
        2 => panic!("trial 2 blew up"),
        _ => trial::run_trial(cfg, k, p),
    };
    let r = runner::run(&cfg, &plan(&out, 0, 4, 2, false), flaky).expect("run");
    assert_eq!(r.ran, vec![0, 3]);
    assert_eq!(r.failed.len(), 2);
    assert_eq!(r.failed[0], (1, "arena exhausted on purpose".to_string()));
    assert_eq!(r.failed[1].0, 2);
    assert!(
        r.failed[1].1.contains("trial 2 blew up"),
        "{:?}",
        r.failed[1]
    );
    assert!(out.join("trial_0/done.json").is_file());
    assert!(out.join("trial_3/done.json").is_file());
    assert!(!out.join("trial_1/done.json").exists());
    assert_eq!(r.summary.n_trials, 2);
    // Resuming with a working learner completes the run, identical to a clean one.
    let r = runner::run(&cfg, &plan(&out, 0, 4, 2, true), real).expect("resume");
    assert_eq!((r.skipped, r.ran), (vec![0, 3], vec![1, 2]));
    let clean = root.join("clean");
    run(&cfg, &plan(&clean, 0, 4, 1, false));
    assert_same_tree(&clean, &out);
}

#[test]
fn resume_removes_the_temporary_files_a_kill_left() {
    let root = scratch("temp-cleanup");
    let cfg = tiny(&[]);
    let (a, b) = (root.join("whole"), root.join("killed"));
    run(&cfg, &plan(&a, 0, 2, 1, false));
    run(&cfg, &plan(&b, 0, 2, 1, false));

    // A kill while config.toml was written leaves its temporary file in DIR (two minutes ago);
    // one of a finished trial's files likewise; a temporary file written just now may belong
    // to another shard writing into DIR at this moment, and stays.
    let two_minutes_ago = std::time::SystemTime::now() - std::time::Duration::from_secs(120);
    let stale = [
        b.join(".config.toml.tmp-4242-0"),
        b.join(".summary.json.tmp-4242-1"),
        b.join("trial_1").join(".policy.bin.tmp-4242-2"),
    ];
    for p in &stale {
        fs::write(p, b"partial").expect("temp");
        fs::File::options()
            .write(true)
            .open(p)
            .and_then(|f| f.set_modified(two_minutes_ago))
            .expect("mtime");
    }
    let young = b.join(".summary.json.tmp-777-0");
    fs::write(&young, b"being written").expect("temp");

    let r = runner::run(&cfg, &plan(&b, 0, 2, 1, true), real).expect("resume");
    assert_eq!(r.skipped, vec![0, 1]);
    for p in &stale {
        assert!(!p.exists(), "{} was kept", p.display());
    }
    assert!(
        young.exists(),
        "a young temporary file of another writer was removed"
    );
    fs::remove_file(&young).expect("rm");
    assert_same_tree(&a, &b);
}

#[test]
fn a_drawn_progress_bar_ends_with_a_newline_and_a_hidden_one_writes_nothing() {
    use indicatif::{ProgressBar, ProgressDrawTarget, TermLike};
    use std::sync::{Arc, Mutex};

    /// A terminal that records what is drawn on it.
    #[derive(Debug, Clone, Default)]
    struct Screen(Arc<Mutex<String>>);
    impl TermLike for Screen {
        fn width(&self) -> u16 {
            80
        }
        fn move_cursor_up(&self, _: usize) -> std::io::Result<()> {
            Ok(())
        }
        fn move_cursor_down(&self, _: usize) -> std::io::Result<()> {
            Ok(())
        }
        fn move_cursor_right(&self, _: usize) -> std::io::Result<()> {
            Ok(())
        }
        fn move_cursor_left(&self, _: usize) -> std::io::Result<()> {
            Ok(())
        }
        fn write_line(&self, s: &str) -> std::io::Result<()> {
            self.0.lock().unwrap().push_str(&format!("{s}\n"));
            Ok(())
        }
        fn write_str(&self, s: &str) -> std::io::Result<()> {
            self.0.lock().unwrap().push_str(s);
            Ok(())
        }
        fn clear_line(&self) -> std::io::Result<()> {
            Ok(())
        }
        fn flush(&self) -> std::io::Result<()> {
            Ok(())
        }
    }

    let screen = Screen::default();
    let bar = ProgressBar::with_draw_target(
        Some(10),
        ProgressDrawTarget::term_like(Box::new(screen.clone())),
    );
    bar.inc(10);
    let mut after = Vec::new();
    runner::finish_bar(&bar, &mut after);
    assert!(bar.is_finished());
    let drawn = screen.0.lock().unwrap().clone();
    // The bar was drawn, and its last line is left open: the summary would follow on it.
    assert!(!drawn.is_empty() && !drawn.ends_with('\n'), "{drawn:?}");
    // The bar's own last line has no newline; finish_bar closes it.
    assert_eq!(after, b"\n");

    let hidden = ProgressBar::hidden();
    let mut after = Vec::new();
    runner::finish_bar(&hidden, &mut after);
    assert!(after.is_empty());
}
