//! `pearl train --algo mpdqn` with tiny budgets: the files of a PEARL run, determinism across
//! thread counts, resume, and bad keys.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Small networks and an early first update, so that a few episodes exercise learning.
const SMALL: [&str; 8] = [
    "--set",
    "mpdqn.hidden=[16]",
    "--set",
    "mpdqn.batch_size=8",
    "--set",
    "mpdqn.learning_starts=8",
    "--set",
    "eval_episodes=3",
];

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("mpdqn-{name}"));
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

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "pearl failed: {}\nstdout:\n{}\nstderr:\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn failed(o: &Output) -> String {
    assert!(!o.status.success(), "pearl should have failed");
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `pearl train --algo mpdqn` on `domain` into `out` with the small budget and `extra` flags.
fn train(cwd: &Path, out: &Path, domain: &str, extra: &[&str]) -> Output {
    let out = out.to_str().expect("utf-8 path");
    let mut args = vec![
        "train",
        "--algo",
        "mpdqn",
        "--domain",
        domain,
        "--out",
        out,
        "--no-plot",
        "-q",
    ];
    args.extend_from_slice(&SMALL);
    args.extend_from_slice(extra);
    pearl(&args, cwd)
}

/// PEARL-flexible on Office into `out`, 3 evaluation episodes, then `extra`.
fn train_pearl_office(cwd: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "train",
        "--domain",
        "office",
        "--out",
        out.to_str().expect("utf-8 path"),
        "--no-plot",
        "-q",
        "--set",
        "eval_episodes=3",
    ];
    args.extend_from_slice(extra);
    pearl(&args, cwd)
}

fn read(p: &Path) -> String {
    fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn mpdqn_writes_the_files_of_a_pearl_run() {
    let dir = scratch("files");
    let out = dir.join("run");
    let o = train(
        &dir,
        &out,
        "soccer",
        &[
            "--trials",
            "2",
            "--threads",
            "2",
            "--episodes",
            "30",
            "--set",
            "eval_every=10",
        ],
    );
    ok(&o);
    for f in ["config.toml", "summary.json"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let config = read(&out.join("config.toml"));
    assert!(config.contains("algo = \"mpdqn\""), "{config}");
    assert!(config.contains("[mpdqn]"), "{config}");
    // --episodes sets the [mpdqn] twin as well: one budget.
    let cfg = pearl_host::config::Config::from_toml_str(
        &config,
        pearl_host::config::Origin::Preset("test".into()),
    )
    .expect("config.toml reads back");
    let mp = cfg.mpdqn.as_ref().expect("[mpdqn]");
    assert_eq!((cfg.episodes, mp.episodes), (30, 30));
    assert_eq!((cfg.eval_episodes, mp.eval_episodes), (3, 3));
    assert_eq!(mp.hidden, vec![16]);
    assert_eq!(mp.init, baselines::config::InitMode::Zero);
    for k in 0..2 {
        let t = out.join(format!("trial_{k}"));
        for f in ["episodes.csv", "eval.csv", "done.json"] {
            assert!(t.join(f).is_file(), "trial {k}: {f} missing");
        }
        let episodes = read(&t.join("episodes.csv"));
        let lines: Vec<&str> = episodes.lines().collect();
        assert_eq!(
            lines[0],
            "episode,return,success,steps,abstract_states,abstract_actions,epsilon"
        );
        assert_eq!(lines.len(), 31, "30 episodes and the header");
        for (i, l) in lines[1..].iter().enumerate() {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f[0], (i + 1).to_string());
            assert_eq!((f[4], f[5]), ("0", "0"), "no abstraction: {l}");
        }
        // ε starts at 1 and falls linearly over the authors' 1000 episodes.
        assert_eq!(lines[1].rsplit(',').next(), Some("1"));
        let e2: f64 = lines[2].rsplit(',').next().unwrap().parse().unwrap();
        assert!((e2 - (1.0 - 0.99 / 1000.0)).abs() < 1e-12, "{e2}");
        // PEARL's evaluation schedule: after episodes 10, 20 and 30.
        let eval = read(&t.join("eval.csv"));
        let at: Vec<&str> = eval
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap())
            .collect();
        assert_eq!(at, ["10", "20", "30"], "{eval}");
        let done: serde_json::Value = serde_json::from_str(&read(&t.join("done.json"))).unwrap();
        assert_eq!(done["trial"], k);
        assert_eq!(done["episodes"], 30);
    }
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert_eq!(summary["n_trials"], 2);
    assert_eq!(summary["algo"], "mpdqn");
}

#[test]
fn mpdqn_is_bit_identical_on_one_and_two_threads() {
    let dir = scratch("threads");
    let flags = [
        "--trials",
        "3",
        "--episodes",
        "12",
        "--set",
        "horizon=40",
        "--set",
        "eval_every=6",
    ];
    let mut runs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.join(format!("t{threads}"));
        let mut args = flags.to_vec();
        args.extend(["--threads", threads]);
        ok(&train(&dir, &out, "office", &args));
        runs.push(out);
    }
    let mut first = Vec::new();
    for k in 0..3 {
        for f in ["episodes.csv", "eval.csv"] {
            let a = fs::read(runs[0].join(format!("trial_{k}/{f}"))).unwrap();
            let b = fs::read(runs[1].join(format!("trial_{k}/{f}"))).unwrap();
            assert_eq!(a, b, "trial {k} {f} differs between 1 and 2 threads");
        }
        first.push(read(&runs[0].join(format!("trial_{k}/episodes.csv"))));
    }
    // The horizon reached the agent: no episode is longer.
    for l in first[0].lines().skip(1) {
        let steps: u32 = l.split(',').nth(3).unwrap().parse().unwrap();
        assert!((1..=40).contains(&steps), "{l}");
    }
    // Seeds differ: so do the trials.
    assert_ne!(first[0], first[1]);
    assert_ne!(first[1], first[2]);
}

#[test]
fn mpdqn_resume_keeps_finished_trials_and_refuses_another_algo() {
    let dir = scratch("resume");
    let out = dir.join("run");
    let flags = [
        "--trials",
        "2",
        "--threads",
        "1",
        "--episodes",
        "8",
        "--set",
        "horizon=30",
        "--set",
        "eval_every=4",
    ];
    ok(&train(&dir, &out, "office", &flags));
    let done0 = fs::read(out.join("trial_0/done.json")).unwrap();
    let episodes1 = fs::read(out.join("trial_1/episodes.csv")).unwrap();
    // Trial 1 is unfinished (killed before its done.json).
    fs::remove_file(out.join("trial_1/done.json")).unwrap();
    fs::write(out.join("trial_1/episodes.csv"), b"partial").unwrap();
    let mut again = flags.to_vec();
    again.push("--resume");
    let o = train(&dir, &out, "office", &again);
    ok(&o);
    // Trial 0 kept as it was (its done.json holds its wall time: a rerun would change it).
    assert_eq!(fs::read(out.join("trial_0/done.json")).unwrap(), done0);
    assert!(String::from_utf8_lossy(&o.stderr).contains("kept 1 finished trial"));
    // Trial 1 rerun from scratch: the same episodes.
    assert_eq!(
        fs::read(out.join("trial_1/episodes.csv")).unwrap(),
        episodes1
    );
    assert!(out.join("trial_1/done.json").is_file());

    // PEARL in an MP-DQN run directory: refused, naming `algo`.
    let o = pearl(
        &[
            "train",
            "--domain",
            "office",
            "--out",
            out.to_str().unwrap(),
            "--trials",
            "2",
            "--episodes",
            "8",
            "--set",
            "horizon=30",
            "--set",
            "eval_every=4",
            "--set",
            "eval_episodes=3",
            "--resume",
            "--no-plot",
            "-q",
        ],
        &dir,
    );
    let e = failed(&o);
    assert!(
        e.contains("algo") && e.contains("another configuration"),
        "{e}"
    );
    // MP-DQN with another hyperparameter: refused, naming it.
    let mut other = again.clone();
    other.extend(["--set", "mpdqn.gamma=0.9"]);
    let e = failed(&train(&dir, &out, "office", &other));
    assert!(e.contains("mpdqn.gamma"), "{e}");
    // Neither touched the kept trials.
    assert_eq!(fs::read(out.join("trial_0/done.json")).unwrap(), done0);
}

#[test]
fn mpdqn_bad_keys_and_values_are_named() {
    let dir = scratch("keys");
    let out = dir.join("run");
    let e = failed(&train(&dir, &out, "office", &["--set", "mpdqn.gama=0.9"]));
    assert!(e.contains("mpdqn.gama") && e.contains("mpdqn.gamma"), "{e}");
    let e = failed(&train(&dir, &out, "office", &["--set", "mpdqn.gamma=1.5"]));
    assert!(e.contains("mpdqn.gamma") && e.contains("1.5"), "{e}");
    let e = failed(&train(
        &dir,
        &out,
        "office",
        &["--set", "mpdqn.init=kaiming"],
    ));
    assert!(e.contains("mpdqn.init") && e.contains("kaiming"), "{e}");
    // The hand-crafted passthrough is gym-goal's only.
    let e = failed(&train(
        &dir,
        &out,
        "office",
        &["--set", "mpdqn.init=authors"],
    ));
    assert!(e.contains("mpdqn.init") && e.contains("gym-goal"), "{e}");
    // An MP-DQN key without --algo mpdqn.
    let o = pearl(
        &[
            "train",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "mpdqn.gamma=0.9",
        ],
        &dir,
    );
    let e = failed(&o);
    assert!(
        e.contains("mpdqn.gamma") && e.contains("--algo mpdqn"),
        "{e}"
    );
    // Nothing was run.
    assert!(!out.join("trial_0").exists());
}

#[test]
fn mpdqn_runs_gym_goal_with_the_authors_passthrough() {
    let dir = scratch("gym-goal");
    let out = dir.join("run");
    let o = train(
        &dir,
        &out,
        "soccer",
        &[
            "--trials",
            "1",
            "--episodes",
            "4",
            "--set",
            "eval_every=2",
            "--set",
            "env.soccer_variant=gym-goal",
            "--set",
            "mpdqn.init=authors",
            "--set",
            "mpdqn.reward_scale=0.02",
        ],
    );
    ok(&o);
    let eval = read(&out.join("trial_0/eval.csv"));
    assert_eq!(eval.lines().count(), 3, "{eval}");
}

/// The host's MP-DQN trial on gym-goal is pearl-baselines' own loop (the authors' setting of
/// `examples/goal_mpdqn.rs`) episode for episode: the evaluations in between change nothing.
#[test]
fn the_host_trial_is_the_baselines_loop() {
    use baselines::mpdqn::{Mpdqn, streams};
    use baselines::train::Runner;
    use pearl_host::config::{Config, Origin, Override};
    use pearl_host::presets::{self, Family};

    let base = presets::find(
        Family::Reference,
        pearl_host::config::Domain::Soccer,
        pearl_host::config::Variant::Uniform,
    )
    .unwrap();
    let mp = presets::find_mpdqn(pearl_host::config::Domain::Soccer).unwrap();
    let sets = [
        "episodes=40",
        "eval_every=10",
        "eval_episodes=4",
        "env.soccer_variant=gym-goal",
        "mpdqn.init=authors",
        "mpdqn.reward_scale=0.02",
        "mpdqn.hidden=[32]",
        "mpdqn.batch_size=16",
        "mpdqn.learning_starts=16",
    ];
    let overrides: Vec<Override> = sets
        .iter()
        .map(|s| Override::from_set(s).unwrap())
        .collect();
    let cfg = Config::resolve(
        &mp.over(base).unwrap(),
        Origin::Preset("test".into()),
        &overrides,
    )
    .unwrap();
    let trial = 3;
    let host = pearl_host::mpdqn::run_mpdqn_trial(&cfg, trial, &mut |_| {}).unwrap();
    assert_eq!(host.evals.len(), 4);

    let m = cfg.mpdqn.clone().unwrap();
    let mut env = baselines::wrap::gym_goal();
    let mut agent = Mpdqn::new(&m, env.obs_dim(), env.param_sizes(), true, trial).unwrap();
    let mut runner = Runner::new(env.obs_dim(), agent.param_dim());
    let mut rng = pearl_core::rng::Pcg32::from_seed_stream(trial, streams::ENV);
    let mut long = 0;
    for (i, rec) in host.episodes.iter().enumerate() {
        let ep = runner.train_episode(&mut agent, &mut env, &mut rng);
        assert_eq!(
            (rec.ret, rec.success, rec.steps),
            (ep.ret, ep.success, ep.steps),
            "episode {}",
            i + 1
        );
        long += u32::from(ep.steps > 1);
    }
    assert_eq!(host.episodes.len(), 40);
    // Episodes of several steps, and updates ran: the comparison is not vacuous.
    assert!(long > 0);
    assert!(agent.updates() > 0);
}

#[test]
fn bench_mpdqn_reports_the_cost_of_a_decision() {
    let dir = scratch("bench");
    let json = dir.join("bench.json");
    let mut reports = Vec::new();
    for algo in ["mpdqn", "pearl"] {
        let o = pearl(
            &[
                "bench",
                "--algo",
                algo,
                "--domain",
                "office",
                "--preset",
                "reference",
                "--episodes",
                "2",
                "--repeats",
                "2",
                "--out",
                json.to_str().unwrap(),
                "-q",
            ],
            &dir,
        );
        ok(&o);
        let r: serde_json::Value = serde_json::from_str(&read(&json)).unwrap();
        reports.push((r, String::from_utf8_lossy(&o.stdout).into_owned()));
    }
    let (mp, text) = &reports[0];
    assert_eq!(mp["algo"], "mpdqn");
    let steps = mp["train_steps"].as_u64().unwrap();
    assert!(steps > 0);
    let ms = mp["decision_ms"].as_f64().unwrap();
    assert!(ms > 0.0 && ms.is_finite());
    // The median of the repeats' training time per decision.
    let per: Vec<f64> = mp["repeats"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| 1e3 * t["act_learn_s"].as_f64().unwrap() / steps as f64)
        .collect();
    assert!((ms - 0.5 * (per[0] + per[1])).abs() < 1e-9, "{ms} {per:?}");
    assert!(text.contains("ms per decision"), "{text}");
    // PEARL's report has no such field.
    let (pearl_report, _) = &reports[1];
    assert_eq!(pearl_report["algo"], "pearl");
    assert!(pearl_report.get("decision_ms").is_none());
}

#[test]
fn report_and_compact_put_mpdqn_beside_pearl() {
    let dir = scratch("report");
    let (mp, pf) = (dir.join("mp"), dir.join("pf"));
    let short = [
        "--trials",
        "2",
        "--episodes",
        "20",
        "--set",
        "eval_every=10",
    ];
    ok(&train(&dir, &mp, "office", &short));
    ok(&train_pearl_office(&dir, &pf, &short));
    // A baseline has no abstraction: no size means in its summary, none in its text.
    let summary: serde_json::Value = serde_json::from_str(&read(&mp.join("summary.json"))).unwrap();
    assert!(summary["abstract_states_mean"].is_null(), "{summary}");
    assert!(summary["abstract_actions_mean"].is_null(), "{summary}");
    let o = pearl(&["summary", mp.to_str().unwrap()], &dir);
    ok(&o);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("office MP-DQN: 2 trial(s)"), "{text}");
    assert!(!text.contains("abstract states"), "{text}");

    let report = dir.join("report");
    let o = pearl(
        &[
            "report",
            pf.to_str().unwrap(),
            mp.to_str().unwrap(),
            "--out",
            report.to_str().unwrap(),
        ],
        &dir,
    );
    ok(&o);
    let md = read(&report.join("README.md"));
    // One row per method in the runs table; MP-DQN has no β, and its label says how its
    // hyperparameters differ from its preset's.
    let label = "MP-DQN (mpdqn.batch_size=8, mpdqn.hidden=[16], mpdqn.learning_starts=8)";
    assert!(
        md.contains("| office | flexible | TD-to-V | 2 | 20 | 0 |"),
        "{md}"
    );
    assert!(
        md.contains(&format!("| office | {label} | — | 2 | 20 | 0 |")),
        "{md}"
    );
    // The figure names the methods it draws.
    assert!(
        md.contains("greedy success rate, PEARL-flexible, MP-DQN:"),
        "{md}"
    );
    // The paper's MP-DQN runtime beside ours, and the side-by-side table.
    assert!(
        md.lines().any(
            |l| l.starts_with(&format!("| office | {label} | — | 2 | 20 |"))
                && l.ends_with("| > 345600.0 |")
        ),
        "{md}"
    );
    assert!(md.contains("| domain | PEARL-flexible: ours | PEARL-flexible: paper | PEARL-uniform: ours | PEARL-uniform: paper | MP-DQN: ours | MP-DQN: paper | HyAR: ours | HyAR: paper |"), "{md}");
    // No abstraction sizes for MP-DQN.
    let sizes = md
        .split("## Final abstraction sizes")
        .nth(1)
        .and_then(|s| s.split("## Wall time").next())
        .unwrap();
    assert!(!sizes.contains("MP-DQN"), "{sizes}");
    // The paired test of the method.
    assert!(
        md.contains(&format!(
            "| office | PEARL-flexible TD-to-V vs MP-DQN [{}] | final greedy success | 2 |",
            &label[8..label.len() - 1]
        )),
        "{md}"
    );
    // Missing settings name the other domains' baselines, not office's.
    assert!(md.contains("pinball MP-DQN"), "{md}");
    assert!(!md.contains("office MP-DQN,"), "{md}");

    // The compact copy gives the same report, byte for byte.
    let compact = dir.join("compact");
    let o = pearl(
        &[
            "compact",
            pf.to_str().unwrap(),
            mp.to_str().unwrap(),
            "--out",
            compact.to_str().unwrap(),
        ],
        &dir,
    );
    ok(&o);
    let copies: Vec<String> = fs::read_dir(&compact)
        .unwrap()
        .map(|e| e.unwrap().path().to_str().unwrap().to_string())
        .collect();
    assert_eq!(copies.len(), 2, "{copies:?}");
    let again = dir.join("report2");
    let mut args = vec!["report"];
    args.extend(copies.iter().map(String::as_str));
    args.extend(["--out", again.to_str().unwrap()]);
    ok(&pearl(&args, &dir));
    assert_eq!(md, read(&again.join("README.md")));
}

#[test]
fn networks_json_reproduces_the_final_evaluation() {
    use baselines::mpdqn::streams;
    use pearl_core::rng::Pcg32;
    use pearl_host::mpdqn::{NETWORKS_FILE, NETWORKS_FORMAT, NetworksFile};

    let dir = scratch("networks");
    let out = dir.join("run");
    // One evaluation, at the end: its episodes come from a fresh evaluation stream.
    let o = train(
        &dir,
        &out,
        "office",
        &[
            "--trials",
            "1",
            "--episodes",
            "12",
            "--set",
            "eval_every=12",
            "--set",
            "eval_episodes=4",
            "--set",
            "horizon=40",
        ],
    );
    ok(&o);
    let t = out.join("trial_0");
    let file: NetworksFile =
        serde_json::from_str(&read(&t.join(NETWORKS_FILE))).expect("networks.json parses");
    assert_eq!(file.format, NETWORKS_FORMAT);
    assert_eq!(file.episodes, 12);
    assert!(file.multipass);
    assert_eq!(
        file.q.sizes,
        vec![
            file.obs_dim + file.param_sizes.iter().sum::<usize>(),
            16,
            file.param_sizes.len()
        ]
    );
    assert_eq!(
        (file.q.hidden.as_str(), file.q.output.as_str()),
        ("relu", "identity")
    );

    // An agent given these weights plays the trial's final evaluation again.
    let cfg = pearl_host::config::Config::from_toml_str(
        &read(&out.join("config.toml")),
        pearl_host::config::Origin::Preset("test".into()),
    )
    .unwrap();
    let (mut env, goal) = pearl_host::mpdqn::make_scaled_env(&cfg).unwrap();
    let mut agent = pearl_host::mpdqn::make_agent(&cfg, &env, goal, 0).unwrap();
    assert_eq!(agent.q.params.len(), file.q.params.len());
    assert_ne!(
        agent.q.params, file.q.params,
        "training changed the Q-network"
    );
    agent.q.params.clone_from(&file.q.params);
    agent.x.params.clone_from(&file.x.params);
    agent
        .passthrough
        .weight
        .clone_from(&file.passthrough_weight);
    agent.passthrough.bias.clone_from(&file.passthrough_bias);
    let mut runner = baselines::train::Runner::new(env.obs_dim(), agent.param_dim());
    let mut rng = Pcg32::from_seed_stream(0, streams::EVAL);
    let (mut successes, mut total) = (0u32, 0.0f64);
    for _ in 0..4 {
        let e = runner.eval_episode(&mut agent, &mut env, &mut rng);
        successes += u32::from(e.success);
        total += e.ret;
    }
    let eval = read(&t.join("eval.csv"));
    let last: Vec<f64> = eval
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(last[0], 12.0);
    assert_eq!(last[1], f64::from(successes) / 4.0);
    assert_eq!(last[2], total / 4.0, "{eval}");
}

#[test]
fn report_compares_a_shortened_baseline_with_pearl_at_its_budget() {
    use pearl_host::report;
    let dir = scratch("shortened");
    let (mp, pf) = (dir.join("mp"), dir.join("pf"));
    // PEARL: 20 episodes, evaluated at 10 and 20; MP-DQN: 10 episodes (a shortened budget).
    let every = ["--trials", "2", "--set", "eval_every=10"];
    let mut mp_args = every.to_vec();
    mp_args.extend(["--episodes", "10"]);
    ok(&train(&dir, &mp, "office", &mp_args));
    let mut pf_args = every.to_vec();
    pf_args.extend(["--episodes", "20"]);
    ok(&train_pearl_office(&dir, &pf, &pf_args));

    let groups = report::load_groups(&[pf.clone(), mp.clone()]).unwrap_or_else(|e| panic!("{e}"));
    let cmps = report::comparisons(&groups);
    assert_eq!(cmps.len(), 1, "{cmps:?}");
    let c = &cmps[0];
    assert_eq!(c.differs.0, "method");
    assert_eq!(
        c.differs.1,
        "PEARL-flexible TD-to-V [episodes=20] at episode 10"
    );
    assert!(
        c.differs.2.starts_with("MP-DQN [episodes=10"),
        "{:?}",
        c.differs
    );
    assert_eq!(c.tests.len(), 1);
    let t = &c.tests[0];
    assert_eq!(t.metric, report::AT_BUDGET_METRIC);
    assert_eq!(t.n_common, 2);
    // The differences, from the files: PEARL's evaluation at episode 10 (not its final one at
    // 20) minus MP-DQN's final success.
    let at = |run: &Path, k: u64, episode: &str| -> f64 {
        let csv = read(&run.join(format!("trial_{k}/eval.csv")));
        let row = csv
            .lines()
            .find(|l| l.split(',').next() == Some(episode))
            .unwrap_or_else(|| panic!("no evaluation at {episode} in\n{csv}"));
        row.split(',').nth(1).unwrap().parse().unwrap()
    };
    let d: Vec<f64> = (0..2)
        .map(|k| at(&pf, k, "10") - at(&mp, k, "10"))
        .collect();
    let r = t.result.as_ref().expect("tested");
    assert!((r.mean - (d[0] + d[1]) / 2.0).abs() < 1e-12, "{r:?} {d:?}");
    assert_eq!(r.w.n, 2);
    let g = &groups[0];
    assert!(!g.key.is_baseline(), "PEARL first: {:?}", g.key);
    for k in 0..2 {
        assert_eq!(g.trials[&k].success_at(10), Some(at(&pf, k, "10")));
        assert_eq!(g.trials[&k].success_at(20), g.trials[&k].final_success);
        assert_eq!(g.trials[&k].success_at(15), None);
    }

    // The report's table has the row.
    let out = dir.join("report");
    report::write_report(&[pf, mp], &out).unwrap_or_else(|e| panic!("{e}"));
    let md = read(&out.join("README.md"));
    assert!(
        md.lines().any(|l| l.starts_with(
            "| office | PEARL-flexible TD-to-V [episodes=20] at episode 10 vs MP-DQN [episodes=10"
        ) && l.contains(&format!("| {} | 2 |", report::AT_BUDGET_METRIC))),
        "{md}"
    );
}
