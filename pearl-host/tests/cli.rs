//! Smoke tests of the `pearl` binary with tiny budgets (CleanRL style): `pearl train` writes
//! its files and a plot, `pearl plot` and `pearl summary` read them, bad input fails cleanly.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const TINY: [&str; 8] = [
    "--set",
    "eval_every=10",
    "--set",
    "eval_episodes=5",
    "--set",
    "n_refine=10",
    "--episodes",
    "30",
];

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("cli-{name}"));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

fn pearl(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pearl"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run pearl")
}

fn ok(o: &Output) -> String {
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "pearl failed: {}\nstdout:\n{stdout}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    stdout
}

fn is_png(path: &Path) -> bool {
    fs::read(path).is_ok_and(|b| b.len() > 1000 && b.starts_with(b"\x89PNG\r\n\x1a\n"))
}

fn is_svg(path: &Path) -> bool {
    fs::read_to_string(path).is_ok_and(|s| s.contains("<svg") && s.contains("</svg>"))
}

#[test]
fn train_writes_every_file_and_a_plot() {
    let dir = scratch("train");
    let mut args = vec![
        "train",
        "--trials",
        "3",
        "--threads",
        "2",
        "--out",
        "run",
        "-q",
    ];
    args.extend_from_slice(&TINY);
    let stdout = ok(&pearl(&args, &dir));
    assert!(stdout.contains("office flexible: 3 trial(s)"), "{stdout}");
    let run = dir.join("run");
    assert!(run.join("config.toml").is_file());
    let cfg = fs::read_to_string(run.join("config.toml")).expect("config");
    assert!(
        cfg.contains("episodes = 30") && cfg.contains("[compat]"),
        "{cfg}"
    );
    for k in 0..3 {
        let t = run.join(format!("trial_{k}"));
        let eps = fs::read_to_string(t.join("episodes.csv")).expect("episodes.csv");
        assert_eq!(eps.lines().count(), 31, "header + 30 episodes");
        assert_eq!(
            eps.lines().next(),
            Some("episode,return,success,steps,abstract_states,abstract_actions,epsilon")
        );
        let ev = fs::read_to_string(t.join("eval.csv")).expect("eval.csv");
        assert_eq!(ev.lines().count(), 4, "header + 3 evaluations");
        let done: serde_json::Value =
            serde_json::from_str(&fs::read_to_string(t.join("done.json")).expect("done"))
                .expect("json");
        for key in [
            "trial",
            "seed",
            "final_success",
            "final_return",
            "abstract_states",
            "abstract_actions",
            "wall_s",
        ] {
            assert!(done.get(key).is_some(), "done.json lacks {key}: {done}");
        }
        assert_eq!(done["trial"], k);
        assert_eq!(done["seed"], k);
    }
    let s: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(run.join("summary.json")).expect("summary"))
            .expect("json");
    assert_eq!(s["n_trials"], 3);
    assert!(s["final_success_mean"].is_number() && s["final_success_std"].is_number());
    assert!(s["git_commit"].as_str().is_some_and(|c| !c.is_empty()));
    assert!(
        s["command"]
            .as_str()
            .is_some_and(|c| c.contains("train") && c.contains("--out run")),
        "{s}"
    );
    assert!(is_png(&run.join("plot.png")), "plot.png");
    assert!(is_svg(&run.join("plot.svg")), "plot.svg");

    // A second shard into the same directory, then --resume of the whole range runs nothing.
    let mut args = vec![
        "train",
        "--first-trial",
        "3",
        "--trials",
        "1",
        "--out",
        "run",
        "-q",
    ];
    args.extend_from_slice(&TINY);
    ok(&pearl(&args, &dir));
    let mut args = vec![
        "train",
        "--trials",
        "4",
        "--out",
        "run",
        "--resume",
        "-q",
        "--no-plot",
    ];
    args.extend_from_slice(&TINY);
    let stdout = ok(&pearl(&args, &dir));
    assert!(stdout.contains("4 trial(s) [0 1 2 3]"), "{stdout}");
    // Without --resume the finished trials are refused.
    let mut args = vec!["train", "--trials", "4", "--out", "run", "-q"];
    args.extend_from_slice(&TINY);
    let o = pearl(&args, &dir);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
}

#[test]
fn plot_and_summary_read_runs_and_shards() {
    let dir = scratch("plot");
    for (out, first, extra) in [
        ("a0", "0", "alpha=0.05"),
        ("a1", "2", "alpha=0.05"),
        ("b", "0", "alpha=0.1"),
    ] {
        let mut args = vec![
            "train",
            "--first-trial",
            first,
            "--trials",
            "2",
            "--out",
            out,
            "-q",
            "--no-plot",
            "--set",
            extra,
        ];
        args.extend_from_slice(&TINY);
        ok(&pearl(&args, &dir));
    }
    // Two runs on one figure; the first is two shards.
    let stdout = ok(&pearl(
        &["plot", "slow=a0,a1", "b", "--out", "cmp.png"],
        &dir,
    ));
    assert!(
        stdout.contains("cmp.png") && stdout.contains("cmp.svg"),
        "{stdout}"
    );
    assert!(is_png(&dir.join("cmp.png")));
    assert!(is_svg(&dir.join("cmp.svg")));
    let svg = fs::read_to_string(dir.join("cmp.svg")).expect("svg");
    assert!(
        svg.contains("slow (n=4)") && svg.contains("b (n=2)"),
        "legend labels"
    );
    // One run: the figure goes into its directory.
    ok(&pearl(&["plot", "b"], &dir));
    assert!(is_png(&dir.join("b/plot.png")));

    // Summary of the shards as one experiment.
    let stdout = ok(&pearl(
        &["summary", "a0", "a1", "--out", "merged.json"],
        &dir,
    ));
    assert!(stdout.contains("4 trial(s) [0 1 2 3]"), "{stdout}");
    let m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(dir.join("merged.json")).expect("merged"))
            .expect("json");
    assert_eq!(m["n_trials"], 4);
    // Mismatched configurations are refused with the key named.
    let o = pearl(&["summary", "a0", "b"], &dir);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("not shards of one experiment") && err.contains("alpha"),
        "{err}"
    );
}

#[test]
fn bad_input_fails_with_the_key_and_writes_nothing() {
    let dir = scratch("bad");
    let o = pearl(&["train", "--set", "alpha=5", "--out", "x"], &dir);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("key `alpha`") && err.contains("(0, 1]"),
        "{err}"
    );
    assert!(!dir.join("x").exists());

    fs::write(dir.join("over.toml"), "gamma = 0.9\nkernal = \"rff\"\n").expect("write");
    let o = pearl(&["train", "--config", "over.toml", "--out", "x"], &dir);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("over.toml: line 2: key `kernal`"), "{err}");

    let o = pearl(&["plot", "nowhere"], &dir);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nowhere"));
}

fn fails(o: &Output) -> String {
    assert!(
        !o.status.success(),
        "pearl succeeded; stdout:\n{}",
        String::from_utf8_lossy(&o.stdout)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// No message shows a Rust debug structure or a hidden temporary file.
fn clean(err: &str) {
    for bad in ["Os {", "IoError(", "ImageError(", "kind:", ".tmp-"] {
        assert!(!err.contains(bad), "`{bad}` in: {err}");
    }
}

#[test]
fn arguments_are_checked_before_any_work() {
    let dir = scratch("args");
    let mut args = vec!["train", "--trials", "2", "--out", "run", "-q", "--no-plot"];
    args.extend_from_slice(&TINY);
    ok(&pearl(&args, &dir));
    let start = std::time::Instant::now();

    // rollout --episodes 0 is refused (it printed success_rate=0.000).
    let err = fails(&pearl(
        &["rollout", "run/trial_0/policy.bin", "--episodes", "0"],
        &dir,
    ));
    assert!(
        err.contains("--episodes 0") && err.contains("at least 1"),
        "{err}"
    );
    // rollout --trace into a missing directory is refused by name; into a file, it writes one
    // row per step and prints the line a rollout without it prints.
    let err = fails(&pearl(
        &[
            "rollout",
            "run/trial_0/policy.bin",
            "--trace",
            "no/such/trace.csv",
        ],
        &dir,
    ));
    assert!(
        err.contains("--trace no/such/trace.csv") && err.contains("does not exist"),
        "{err}"
    );
    let plain = ok(&pearl(
        &["rollout", "run/trial_0/policy.bin", "--episodes", "3"],
        &dir,
    ));
    let traced = ok(&pearl(
        &[
            "rollout",
            "run/trial_0/policy.bin",
            "--episodes",
            "3",
            "--trace",
            "trace.csv",
        ],
        &dir,
    ));
    assert_eq!(plain, traced);
    let steps: usize = plain
        .split_whitespace()
        .find_map(|w| w.strip_prefix("steps="))
        .and_then(|n| n.parse().ok())
        .unwrap();
    let trace = std::fs::read_to_string(dir.join("trace.csv")).unwrap();
    assert!(
        trace.starts_with("episode,step,leaf,escape,label,action,"),
        "{trace}"
    );
    assert_eq!(trace.lines().count(), steps + 1);

    // bench --repeats 0 is refused (it ran once), and bench --out into a missing directory
    // fails before timing anything.
    let err = fails(&pearl(
        &["bench", "--repeats", "0", "--episodes", "5"],
        &dir,
    ));
    assert!(err.contains("--repeats 0"), "{err}");
    let err = fails(&pearl(&["bench", "--out", "bad/path.json"], &dir));
    assert!(
        err.contains("--out bad/path.json") && err.contains("the directory bad does not exist"),
        "{err}"
    );
    assert!(!err.contains("repeat 1"), "the benchmark ran: {err}");
    clean(&err);

    // export --kind checkpoint --trial 9 of a 2-trial run is refused: it re-ran a trial that
    // was never part of the run.
    let err = fails(&pearl(
        &[
            "export",
            "run",
            "--trial",
            "9",
            "--kind",
            "checkpoint",
            "--episode",
            "10",
            "--out",
            "c.bin",
        ],
        &dir,
    ));
    assert!(
        err.contains("trial 9 is not part of the run") && err.contains("finished trials: 0, 1"),
        "{err}"
    );
    assert!(!dir.join("c.bin").exists());
    // export --out into a missing directory names the path given, not a temporary file.
    let err = fails(&pearl(
        &["export", "run", "--trial", "0", "--out", "nodir/p.bin"],
        &dir,
    ));
    assert!(
        err.contains("nodir/p.bin") && err.contains("create it first"),
        "{err}"
    );
    clean(&err);
    // Every refusal above was immediate (a 30-episode trial or a benchmark would take longer).
    assert!(start.elapsed().as_secs_f64() < 20.0);

    // A plot into a missing directory: the path and what to do, no debug structures.
    let err = fails(&pearl(&["plot", "run", "--out", "nodir/fig"], &dir));
    assert!(
        err.contains("nodir/fig.png") && err.contains("does not exist"),
        "{err}"
    );
    clean(&err);
    let err = fails(&pearl(
        &["map", "run", "--trial", "0", "--out", "nodir/map.png"],
        &dir,
    ));
    assert!(
        err.contains("nodir/map.png") && err.contains("does not exist"),
        "{err}"
    );
    clean(&err);
}

#[test]
fn train_says_where_its_configuration_comes_from() {
    let dir = scratch("origin");
    let mut args = vec!["train", "--trials", "1", "--out", "a", "-q", "--no-plot"];
    args.extend_from_slice(&TINY);
    let o = pearl(&args, &dir);
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    // The default family's Office flexible preset, then the flags in the order applied.
    assert!(
        err.contains("(preset ")
            && err.contains(
                "/office_flexible + --episodes 30 + --set eval_every=10 + --set eval_episodes=5 + --set n_refine=10)"
            ),
        "{err}"
    );
    // A reference run's config.toml: the message names that file, not "(paper preset)".
    let o = pearl(
        &[
            "train",
            "--config",
            "a/config.toml",
            "--trials",
            "1",
            "--out",
            "b",
            "-q",
            "--no-plot",
        ],
        &dir,
    );
    ok(&o);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--config a/config.toml"), "{err}");
    assert!(!err.contains("(paper preset)"), "{err}");
}

#[test]
fn help_texts_cite_no_file_outside_the_repository() {
    let dir = scratch("help");
    // The bare names of the development notes and the private specification folder that help
    // texts once cited, assembled so that this file names none of them itself.
    let missing_docs = [
        ["algorithm", ".md"].concat(),
        ["domains", ".md"].concat(),
        ["style", ".md"].concat(),
        ["../sha", "red"].concat(),
    ];
    for cmd in [
        "train", "plot", "summary", "replay", "bench", "export", "rollout", "resume", "report",
        "map", "tree",
    ] {
        let help = ok(&pearl(&[cmd, "--help"], &dir));
        for missing in &missing_docs {
            assert!(
                !help.contains(missing.as_str()),
                "pearl {cmd} --help cites {missing}:\n{help}"
            );
        }
    }
}

#[test]
fn progress_on_a_log_file_comes_as_plain_lines() {
    // Standard error is a pipe here, so no bar: a line per finished trial, and with
    // --log-every 0 a status line after every episode.
    let dir = scratch("log-lines");
    let mut args = vec![
        "train",
        "--trials",
        "2",
        "--threads",
        "1",
        "--out",
        "run",
        "--no-plot",
        "--log-every",
        "0",
    ];
    args.extend_from_slice(&TINY);
    let o = pearl(&args, &dir);
    ok(&o);
    let stderr = String::from_utf8_lossy(&o.stderr);
    for k in 0..2 {
        let line = stderr
            .lines()
            .find(|l| l.contains(&format!("trial {k} finished in ")))
            .unwrap_or_else(|| panic!("no end line for trial {k}:\n{stderr}"));
        assert!(line.contains("final greedy success "), "{line}");
    }
    assert!(stderr.contains("trials 2/2"), "{stderr}");
    let status = stderr
        .lines()
        .filter(|l| l.contains(" episodes, trials "))
        .count();
    assert_eq!(
        status, 60,
        "one status line per episode of 2 x 30:\n{stderr}"
    );
    assert!(stderr.contains("] 60/60 episodes, "), "{stderr}");

    // -q: none of it.
    let q = pearl(
        &[
            "train",
            "--trials",
            "1",
            "--out",
            "quiet",
            "--no-plot",
            "-q",
            "--log-every",
            "0",
            "--episodes",
            "5",
        ],
        &dir,
    );
    ok(&q);
    let stderr = String::from_utf8_lossy(&q.stderr);
    assert!(
        !stderr.contains("finished in") && !stderr.contains(" episodes, "),
        "{stderr}"
    );
}
