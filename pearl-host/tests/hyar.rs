//! `pearl train --algo hyar` with tiny budgets: the files of a PEARL run with the warm-up in
//! done.json and not in the episode axis, determinism across thread counts, resume, bad keys,
//! and the host trial being pearl-baselines' loop.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// Small networks, a short warm-up and pre-training, and an early first update, so that a few
/// episodes exercise every part.
const SMALL: [&str; 20] = [
    "--set",
    "hyar.hidden=[16, 16]",
    "--set",
    "hyar.vae_hidden=16",
    "--set",
    "hyar.batch_size=8",
    "--set",
    "hyar.vae_batch=8",
    "--set",
    "hyar.learning_starts=8",
    "--set",
    "hyar.warmup_episodes=6",
    "--set",
    "hyar.vae_initial_steps=10",
    "--set",
    "hyar.c_rate_samples=100",
    "--set",
    "hyar.vae_update_after=2",
    "--set",
    "eval_episodes=3",
];

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("hyar-{name}"));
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

/// `pearl train --algo hyar` on `domain` into `out` with the small budget and `extra` flags.
fn train(cwd: &Path, out: &Path, domain: &str, extra: &[&str]) -> Output {
    let out = out.to_str().expect("utf-8 path");
    let mut args = vec![
        "train",
        "--algo",
        "hyar",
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

fn read(p: &Path) -> String {
    fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn hyar_writes_the_files_of_a_pearl_run_and_the_warmup_in_done_json() {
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
            "20",
            "--set",
            "eval_every=10",
        ],
    );
    ok(&o);
    let config = read(&out.join("config.toml"));
    assert!(config.contains("algo = \"hyar\""), "{config}");
    assert!(config.contains("[hyar]"), "{config}");
    let cfg = pearl_host::config::Config::from_toml_str(
        &config,
        pearl_host::config::Origin::Preset("test".into()),
    )
    .expect("config.toml reads back");
    let hy = cfg.hyar.as_ref().expect("[hyar]");
    assert_eq!((cfg.episodes, hy.episodes), (20, 20));
    assert_eq!((cfg.eval_episodes, hy.eval_episodes), (3, 3));
    assert_eq!(u64::from(cfg.horizon), u64::from(hy.horizon));
    assert_eq!(hy.hidden, vec![16, 16]);
    assert_eq!((hy.train_steps, hy.periodic_eval_every), (0, 0));
    for k in 0..2 {
        let t = out.join(format!("trial_{k}"));
        for f in [
            "episodes.csv",
            "eval.csv",
            "done.json",
            "warmup.json",
            "networks.json",
        ] {
            assert!(t.join(f).is_file(), "trial {k}: {f} missing");
        }
        let episodes = read(&t.join("episodes.csv"));
        let lines: Vec<&str> = episodes.lines().collect();
        assert_eq!(
            lines[0],
            "episode,return,success,steps,abstract_states,abstract_actions,epsilon"
        );
        // The warm-up is not in the episode axis: 20 TD3 episodes and the header.
        assert_eq!(lines.len(), 21);
        for (i, l) in lines[1..].iter().enumerate() {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f[0], (i + 1).to_string());
            assert_eq!((f[4], f[5]), ("0", "0"), "no abstraction: {l}");
        }
        // The exploration std starts at 1 and falls over the authors' 1000 episodes.
        assert_eq!(lines[1].rsplit(',').next(), Some("1"));
        let e2: f64 = lines[2].rsplit(',').next().unwrap().parse().unwrap();
        assert!((e2 - (1.0 - 0.9 / 1000.0)).abs() < 1e-12, "{e2}");
        let eval = read(&t.join("eval.csv"));
        let at: Vec<&str> = eval
            .lines()
            .skip(1)
            .map(|l| l.split(',').next().unwrap())
            .collect();
        assert_eq!(at, ["10", "20"], "{eval}");
        let done: serde_json::Value = serde_json::from_str(&read(&t.join("done.json"))).unwrap();
        assert_eq!(done["trial"], k);
        assert_eq!(done["episodes"], 20);
        assert_eq!(done["warmup_episodes"], 6);
        let steps = done["warmup_steps"].as_u64().unwrap();
        assert!(steps >= 6, "{done}");
        let w: serde_json::Value = serde_json::from_str(&read(&t.join("warmup.json"))).unwrap();
        assert_eq!(w["warmup_steps"].as_u64(), Some(steps));
        assert!(w["vae_pretrain_steps"].as_u64().unwrap() >= 10, "{w}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&read(&out.join("summary.json"))).unwrap();
    assert_eq!(summary["n_trials"], 2);
    assert_eq!(summary["algo"], "hyar");
}

#[test]
fn hyar_is_bit_identical_on_one_and_two_threads() {
    let dir = scratch("threads");
    let flags = [
        "--trials",
        "3",
        "--episodes",
        "10",
        "--set",
        "horizon=30",
        "--set",
        "eval_every=5",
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
        for f in ["episodes.csv", "eval.csv", "warmup.json"] {
            let a = fs::read(runs[0].join(format!("trial_{k}/{f}"))).unwrap();
            let b = fs::read(runs[1].join(format!("trial_{k}/{f}"))).unwrap();
            assert_eq!(a, b, "trial {k} {f} differs between 1 and 2 threads");
        }
        first.push(read(&runs[0].join(format!("trial_{k}/episodes.csv"))));
    }
    for l in first[0].lines().skip(1) {
        let steps: u32 = l.split(',').nth(3).unwrap().parse().unwrap();
        assert!((1..=30).contains(&steps), "{l}");
    }
    assert_ne!(first[0], first[1]);
    assert_ne!(first[1], first[2]);
}

#[test]
fn hyar_resume_keeps_finished_trials_and_refuses_changes() {
    let dir = scratch("resume");
    let out = dir.join("run");
    let flags = [
        "--trials",
        "2",
        "--threads",
        "1",
        "--episodes",
        "6",
        "--set",
        "horizon=30",
        "--set",
        "eval_every=3",
    ];
    ok(&train(&dir, &out, "office", &flags));
    let done0 = fs::read(out.join("trial_0/done.json")).unwrap();
    let episodes1 = fs::read(out.join("trial_1/episodes.csv")).unwrap();
    fs::remove_file(out.join("trial_1/done.json")).unwrap();
    fs::write(out.join("trial_1/episodes.csv"), b"partial").unwrap();
    let mut again = flags.to_vec();
    again.push("--resume");
    let o = train(&dir, &out, "office", &again);
    ok(&o);
    assert_eq!(fs::read(out.join("trial_0/done.json")).unwrap(), done0);
    assert!(String::from_utf8_lossy(&o.stderr).contains("kept 1 finished trial"));
    assert_eq!(
        fs::read(out.join("trial_1/episodes.csv")).unwrap(),
        episodes1
    );
    assert!(out.join("trial_1/done.json").is_file());
    // HyAR with another hyperparameter: refused, naming it.
    let mut other = again.clone();
    other.extend(["--set", "hyar.gamma=0.9"]);
    let e = failed(&train(&dir, &out, "office", &other));
    assert!(e.contains("hyar.gamma"), "{e}");
    assert_eq!(fs::read(out.join("trial_0/done.json")).unwrap(), done0);
}

#[test]
fn hyar_bad_keys_and_values_are_named() {
    let dir = scratch("keys");
    let out = dir.join("run");
    let e = failed(&train(&dir, &out, "office", &["--set", "hyar.gama=0.9"]));
    assert!(e.contains("hyar.gama") && e.contains("hyar.gamma"), "{e}");
    let e = failed(&train(&dir, &out, "office", &["--set", "hyar.gamma=1.5"]));
    assert!(e.contains("hyar.gamma") && e.contains("1.5"), "{e}");
    let e = failed(&train(
        &dir,
        &out,
        "office",
        &["--set", "hyar.c_rate_percent=60.0"],
    ));
    assert!(e.contains("hyar.c_rate_percent"), "{e}");
    // The authors' step budget and in-training evaluation are not PEARL's protocol.
    let e = failed(&train(
        &dir,
        &out,
        "office",
        &["--set", "hyar.train_steps=1000"],
    ));
    assert!(
        e.contains("hyar.train_steps") && e.contains("episodes"),
        "{e}"
    );
    let e = failed(&train(
        &dir,
        &out,
        "office",
        &["--set", "hyar.periodic_eval_every=500"],
    ));
    assert!(e.contains("hyar.periodic_eval_every"), "{e}");
    // A HyAR key without --algo hyar, and an MP-DQN key with it.
    let o = pearl(
        &[
            "train",
            "--out",
            out.to_str().unwrap(),
            "--set",
            "hyar.gamma=0.9",
        ],
        &dir,
    );
    let e = failed(&o);
    assert!(e.contains("hyar.gamma") && e.contains("--algo hyar"), "{e}");
    let e = failed(&train(&dir, &out, "office", &["--set", "mpdqn.gamma=0.9"]));
    assert!(
        e.contains("mpdqn.gamma") && e.contains("--algo mpdqn"),
        "{e}"
    );
    assert!(!out.join("trial_0").exists());
}

/// The host's HyAR trial on gym-goal is pearl-baselines' own loop episode for episode: the
/// warm-up, the pre-training, the TD3 episodes; PEARL's evaluations in between change nothing.
#[test]
fn the_host_trial_is_the_baselines_loop() {
    use baselines::hyar::{Hyar, HyarRunner, streams};
    use pearl_host::config::{Config, Origin, Override};
    use pearl_host::presets::{self, Family};

    let base = presets::find(
        Family::Reference,
        pearl_host::config::Domain::Soccer,
        pearl_host::config::Variant::Uniform,
    )
    .unwrap();
    let hp = pearl_host::hyar::find_preset(pearl_host::config::Domain::Soccer).unwrap();
    let sets = [
        "episodes=30",
        "eval_every=10",
        "eval_episodes=4",
        "env.soccer_variant=gym-goal",
        "hyar.reward_scale=1",
        "hyar.hidden=[32, 32]",
        "hyar.vae_hidden=32",
        "hyar.batch_size=16",
        "hyar.vae_batch=16",
        "hyar.learning_starts=16",
        "hyar.warmup_episodes=50",
        "hyar.vae_initial_steps=20",
        "hyar.c_rate_samples=200",
        "hyar.vae_update_after=5",
    ];
    let overrides: Vec<Override> = sets
        .iter()
        .map(|s| Override::from_set(s).unwrap())
        .collect();
    let cfg = Config::resolve(
        &hp.over(base).unwrap(),
        Origin::Preset("test".into()),
        &overrides,
    )
    .unwrap();
    let trial = 3;
    let host = pearl_host::hyar::run_hyar_trial(&cfg, trial, &mut |_| {}).unwrap();
    assert_eq!(host.evals.len(), 3);

    let h = cfg.hyar.clone().unwrap();
    let mut env = baselines::wrap::gym_goal();
    let mut agent = Hyar::new(&h, env.obs_dim(), env.param_sizes(), trial).unwrap();
    let mut runner = HyarRunner::new(env.obs_dim());
    let mut rng = pearl_core::rng::Pcg32::from_seed_stream(trial, streams::ENV);
    for _ in 0..h.warmup_episodes {
        runner.warmup_episode(&mut agent, &mut env, &mut rng);
    }
    agent.pretrain_vae();
    for (i, rec) in host.episodes.iter().enumerate() {
        let te = runner.train_episode(&mut agent, &mut env, &mut rng);
        agent.end_episode();
        let ep = te.episode;
        assert_eq!(
            (rec.ret, rec.success, rec.steps),
            (ep.ret, ep.success, ep.steps),
            "episode {}",
            i + 1
        );
    }
    assert_eq!(host.episodes.len(), 30);
    assert!(agent.updates() > 0 && agent.vae_steps() > 20);
}

#[test]
fn networks_json_reproduces_the_final_evaluation() {
    use baselines::hyar::{HyarRunner, streams};
    use pearl_core::rng::Pcg32;
    use pearl_host::hyar::{HYAR_NETWORKS_FORMAT, HyarNetworksFile};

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
    let file: HyarNetworksFile =
        serde_json::from_str(&read(&t.join("networks.json"))).expect("networks.json parses");
    assert_eq!(file.format, HYAR_NETWORKS_FORMAT);
    assert_eq!(file.episodes, 12);
    let k = file.param_sizes.len();
    assert_eq!(file.embedding.len(), k * file.emb_dim);
    assert_eq!(file.latent_bounds.len(), file.latent_dim);
    assert_eq!(
        file.actor.sizes,
        vec![file.obs_dim, 16, 16, file.emb_dim + file.latent_dim]
    );
    assert_eq!(file.actor.output, "tanh");
    assert_eq!(file.dec_se.sizes, vec![file.obs_dim + file.emb_dim, 16]);
    assert_eq!(file.dec_z.sizes, vec![file.latent_dim, 16]);
    assert_eq!(
        file.dec_c.sizes,
        vec![16, *file.param_sizes.iter().max().unwrap()]
    );

    // An agent given these weights plays the trial's final evaluation again.
    let cfg = pearl_host::config::Config::from_toml_str(
        &read(&out.join("config.toml")),
        pearl_host::config::Origin::Preset("test".into()),
    )
    .unwrap();
    let (mut env, _) = pearl_host::mpdqn::make_scaled_env(&cfg).unwrap();
    let mut agent = pearl_host::hyar::make_agent(&cfg, &env, 0).unwrap();
    assert_ne!(
        agent.actor.params, file.actor.params,
        "training changed the actor"
    );
    assert_ne!(agent.vae.emb, file.embedding, "training changed the table");
    agent.actor.params.clone_from(&file.actor.params);
    agent.vae.emb.clone_from(&file.embedding);
    agent.vae.dec_se.params.clone_from(&file.dec_se.params);
    agent.vae.dec_z.params.clone_from(&file.dec_z.params);
    agent.vae.dec.params.clone_from(&file.dec.params);
    agent.vae.dec_c.params.clone_from(&file.dec_c.params);
    let recon_s = agent.recon_s();
    agent.set_bounds(&file.latent_bounds, recon_s);
    let mut runner = HyarRunner::new(env.obs_dim());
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
