//! Presets and configuration overrides: every preset parses and validates; unknown keys and
//! out-of-range values are errors that name the key.

use std::path::{Path, PathBuf};

use clap::Parser;
use pearl_host::cli::{Cli, Command};
use pearl_host::config::{Config, Domain, Kernel, Origin, Override, Variant};
use pearl_host::presets::{self, Family, MPDQN_PRESETS, PRESETS};

fn preset(family: Family, domain: Domain, variant: Variant) -> Config {
    let p = presets::find(family, domain, variant).expect("preset exists");
    p.resolve(&[])
        .unwrap_or_else(|e| panic!("{}: {e}", p.name()))
}

fn set(args: &[&str]) -> Result<Config, pearl_host::config::ConfigError> {
    resolve_with(Family::PaperTables, Domain::Office, args)
}

/// The flexible preset of `family` and `domain` with the `--set` overrides `args`.
fn resolve_with(
    family: Family,
    domain: Domain,
    args: &[&str],
) -> Result<Config, pearl_host::config::ConfigError> {
    let overrides: Vec<Override> = args
        .iter()
        .map(|a| Override::from_set(a).expect("KEY=VALUE"))
        .collect();
    presets::find(family, domain, Variant::Flexible)
        .expect("preset")
        .resolve(&overrides)
}

#[test]
fn every_preset_parses_and_validates() {
    assert_eq!(PRESETS.len(), 24, "3 families x 4 domains x 2 variants");
    for family in Family::ALL {
        for domain in Domain::ALL {
            for variant in Variant::ALL {
                let p = presets::find(family, domain, variant)
                    .unwrap_or_else(|| panic!("no preset {family}/{domain}_{variant}"));
                let cfg = Config::from_toml_str(p.text, Origin::Preset(p.name()))
                    .unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(cfg.domain, domain, "{}", p.name());
                assert_eq!(cfg.variant, variant, "{}", p.name());
                cfg.validate()
                    .unwrap_or_else(|e| panic!("{}: {e}", p.name()));
            }
        }
    }
}

#[test]
fn every_preset_file_is_embedded() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("presets");
    let mut files: Vec<PathBuf> = Vec::new();
    let mut mpdqn: Vec<PathBuf> = Vec::new();
    let mut hyar: Vec<PathBuf> = Vec::new();
    for family in std::fs::read_dir(&root).expect("pearl-host/presets/") {
        let family = family.expect("entry").path();
        // `presets/mpdqn/` and `presets/hyar/` hold the baselines' `[mpdqn]` and `[hyar]`
        // tables, not PEARL configurations.
        let into = if family.ends_with("mpdqn") {
            &mut mpdqn
        } else if family.ends_with("hyar") {
            &mut hyar
        } else {
            &mut files
        };
        for f in std::fs::read_dir(&family).expect("family dir") {
            into.push(f.expect("entry").path());
        }
    }
    assert_eq!(mpdqn.len(), MPDQN_PRESETS.len());
    for f in mpdqn {
        let text = std::fs::read_to_string(&f).expect("read preset");
        assert!(
            MPDQN_PRESETS.iter().any(|p| p.text == text),
            "{} is not embedded (or differs from the embedded text)",
            f.display()
        );
    }
    let hyar_presets = pearl_host::hyar::HYAR_PRESETS;
    assert_eq!(hyar.len(), hyar_presets.len());
    for f in hyar {
        let text = std::fs::read_to_string(&f).expect("read preset");
        assert!(
            hyar_presets.iter().any(|p| p.text == text),
            "{} is not embedded (or differs from the embedded text)",
            f.display()
        );
    }
    assert_eq!(files.len(), PRESETS.len());
    for f in files {
        let text = std::fs::read_to_string(&f).expect("read preset");
        assert!(
            PRESETS.iter().any(|p| p.text == text),
            "{} is not embedded (or differs from the embedded text)",
            f.display()
        );
    }
}

#[test]
fn paper_and_reference_values() {
    use Domain::*;
    use Family::*;
    use Variant::*;
    // Paper table 1 vs the reference YAML for Office flexible.
    let p = preset(PaperTables, Office, Flexible);
    assert_eq!((p.k_cap, p.k_cap_actions, p.max_clusters), (2, 3, 3));
    let r = preset(Reference, Office, Flexible);
    assert_eq!((r.k_cap, r.k_cap_actions, r.max_clusters), (8, 8, 4));
    // Pinball: the paper's decay 0.9997; the reference's 0.998 / ε_min 0 (flexible), 0.999.
    assert_eq!(preset(PaperTables, Pinball, Flexible).epsilon_decay, 0.9997);
    let r = preset(Reference, Pinball, Flexible);
    assert_eq!((r.epsilon_decay, r.epsilon_min), (0.998, 0.0));
    // Both families keep the linear SVM (rbf is approximated only on request: kernel = "rff").
    assert_eq!(r.kernel, Kernel::Linear);
    assert_eq!(
        preset(PaperTables, Pinball, Flexible).kernel,
        Kernel::Linear
    );
    assert_eq!(preset(Reference, Pinball, Uniform).epsilon_decay, 0.999);
    // Transport uniform γ: paper 0.99, reference 0.9989 (its typo).
    assert_eq!(preset(PaperTables, Transport, Uniform).gamma, 0.99);
    assert_eq!(preset(Reference, Transport, Uniform).gamma, 0.9989);
    // Soccer: λ = 0, horizon 150, 8 intervals per parameter, 9 initial split variables.
    let s = preset(PaperTables, Soccer, Uniform);
    assert_eq!(
        (s.lambda, s.horizon, s.initial_action_bisections),
        (0.0, 150, 3)
    );
    assert_eq!(s.initial_split, vec![vec![0, 1, 2, 3, 4, 10, 11, 12, 13]]);
    assert_eq!(
        (s.k_cap, s.k_cap_actions, s.variables_to_split),
        (10, 10, 2)
    );
    // Uniform variables_to_split (paper table 2), and the reference bug switch.
    for (d, v) in [(Office, 4), (Pinball, 2), (Transport, 4), (Soccer, 2)] {
        assert_eq!(preset(PaperTables, d, Uniform).variables_to_split, v, "{d}");
        assert!(
            !preset(PaperTables, d, Uniform)
                .compat
                .variables_to_split_bug
        );
        assert!(preset(Reference, d, Uniform).compat.variables_to_split_bug);
    }
    assert_eq!(
        preset(PaperTables, Transport, Flexible).initial_split,
        vec![vec![0, 1, 2, 3], vec![2, 3]]
    );
}

#[test]
fn unknown_key_is_an_error_naming_it() {
    let e = set(&["alhpa=0.1"]).unwrap_err();
    assert_eq!(e.key.as_deref(), Some("alhpa"));
    let text = e.to_string();
    assert!(text.contains("--set alhpa=0.1"), "{text}");
    assert!(text.contains("did you mean `alpha`"), "{text}");

    let e = set(&["compat.nonsense=true"]).unwrap_err();
    assert_eq!(e.key.as_deref(), Some("compat.nonsense"));
    assert!(e.to_string().contains("known keys in [compat]"), "{e}");

    // In a --config file: the file, the line and the key.
    let path = Path::new("override.toml");
    let text = "alpha = 0.1\n\n[capacity]\nstate_nodes = 100\nbogus = 3\n";
    let overrides = Override::from_file_text(path, text).expect("valid TOML");
    let e = presets::find(Family::PaperTables, Domain::Office, Variant::Uniform)
        .expect("preset")
        .resolve(&overrides)
        .unwrap_err();
    assert_eq!(e.key.as_deref(), Some("capacity.bogus"));
    assert!(
        e.to_string()
            .starts_with("override.toml: line 5: key `capacity.bogus`"),
        "{e}"
    );

    // A complete file (a run's config.toml) with an extra key: deny_unknown_fields.
    let p = presets::find(Family::PaperTables, Domain::Office, Variant::Uniform).expect("preset");
    let text = p.text.replace("[capacity]", "surprise0 = 1\n[capacity]");
    let e = Config::from_toml_str(
        &text,
        Origin::File {
            path: "config.toml".into(),
            line: None,
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("unknown field `surprise0`"), "{e}");
    assert!(e.to_string().contains("config.toml: line"), "{e}");
}

#[test]
fn out_of_range_values_are_errors_naming_the_key() {
    let cases: &[(&str, &str)] = &[
        ("alpha=1.5", "alpha"),
        ("alpha=0", "alpha"),
        ("gamma=-0.1", "gamma"),
        ("lambda=2", "lambda"),
        ("epsilon_decay=0", "epsilon_decay"),
        ("epsilon_min=nan", "epsilon_min"),
        ("episodes=0", "episodes"),
        ("eval_every=0", "eval_every"),
        ("beta_min=1.5", "beta_min"),
        ("max_clusters=1", "max_clusters"),
        ("variables_to_split=5", "variables_to_split"),
        ("min_width=0", "min_width"),
        ("initial_split=[[0, 7]]", "initial_split"),
        ("initial_split=[[0, 0]]", "initial_split"),
        ("capacity.state_nodes=70000", "capacity.state_nodes"),
        ("capacity.samples_per_state=1", "capacity.samples_per_state"),
    ];
    for (arg, key) in cases {
        let e = set(&[arg]).expect_err(arg);
        assert_eq!(e.key.as_deref(), Some(*key), "{arg}: {e}");
        assert!(
            e.to_string().contains(&format!("--set {arg}")),
            "{arg}: {e}"
        );
    }
    // Wrong types name the key too.
    for (arg, key) in [
        ("k_cap=-1", "k_cap"),
        ("kernel=rbf", "kernel"),
        ("alpha=fast", "alpha"),
    ] {
        let e = set(&[arg]).expect_err(arg);
        assert_eq!(e.key.as_deref(), Some(key), "{arg}: {e}");
    }
    // In range: accepted, and later overrides win.
    let cfg = set(&["alpha=0.5", "alpha=0.25", "compat.bootstrap=gamma-k"]).expect("valid");
    assert_eq!(cfg.alpha, 0.25);
}

#[test]
fn train_without_flags_is_office_flexible_reference() {
    let cli = Cli::try_parse_from(["pearl", "train"]).expect("parses");
    let Command::Train(args) = cli.command else {
        panic!("not train")
    };
    assert_eq!(args.trials, 10);
    assert_eq!(args.first_trial, 0);
    let cfg = pearl_host::train::resolve_config(&args).expect("default config");
    assert_eq!(args.preset, Family::Reference);
    assert_eq!(
        cfg,
        preset(Family::Reference, Domain::Office, Variant::Flexible)
    );
    let out = pearl_host::train::default_out(&cfg);
    let name = out
        .file_name()
        .expect("name")
        .to_string_lossy()
        .into_owned();
    assert!(out.starts_with("runs"), "{}", out.display());
    assert!(name.starts_with("office__flexible__"), "{name}");
    assert!(
        name["office__flexible__".len()..].parse::<u64>().is_ok(),
        "{name}"
    );
}

#[test]
fn flags_override_the_preset_and_domain_cannot_be_overridden() {
    let cli = Cli::try_parse_from([
        "pearl",
        "train",
        "--domain",
        "soccer",
        "--variant",
        "uniform",
        "--preset",
        "reference",
        "--episodes",
        "7",
        "--set",
        "eval_every=7",
    ])
    .expect("parses");
    let Command::Train(args) = cli.command else {
        panic!("not train")
    };
    let cfg = pearl_host::train::resolve_config(&args).expect("valid");
    assert_eq!(
        (cfg.domain, cfg.variant, cfg.episodes),
        (Domain::Soccer, Variant::Uniform, 7)
    );
    assert!(cfg.compat.merge_close_clusters, "reference family");

    let cli = Cli::try_parse_from(["pearl", "train", "--set", "domain=pinball"]).expect("parses");
    let Command::Train(args) = cli.command else {
        panic!("not train")
    };
    let e = pearl_host::train::resolve_config(&args).unwrap_err();
    assert!(e.to_string().contains("`domain`"), "{e}");
}

#[test]
fn every_size_and_count_has_an_upper_bound_naming_key_bound_and_memory() {
    use pearl_host::config::{
        MAX_APT_NODES, MAX_EPISODES, MAX_EVAL_EPISODES, MAX_HORIZON, MAX_SAMPLES_PER_STATE,
    };
    // (override, key, text the message must hold)
    let cases: Vec<(String, &str, Vec<String>)> = vec![
        (
            "capacity.apt_nodes=4294967295".into(),
            "capacity.apt_nodes",
            vec![
                format!("must be at most {MAX_APT_NODES}"),
                "MB of arenas at".into(),
                "GB would be allocated".into(),
            ],
        ),
        (
            format!("capacity.apt_nodes={}", MAX_APT_NODES + 1),
            "capacity.apt_nodes",
            vec![format!("got {}", MAX_APT_NODES + 1)],
        ),
        (
            "capacity.samples_per_state=100000".into(),
            "capacity.samples_per_state",
            vec![
                format!("must be at most {MAX_SAMPLES_PER_STATE}"),
                "of sample storage for 2048 abstract states".into(),
                "GB would be allocated".into(),
            ],
        ),
        (
            "eval_episodes=4294967295".into(),
            "eval_episodes",
            vec![format!("must be at most {MAX_EVAL_EPISODES}")],
        ),
        (
            "episodes=4294967295".into(),
            "episodes",
            vec![format!("must be at most {MAX_EPISODES}")],
        ),
        (
            "horizon=4294967295".into(),
            "horizon",
            vec![format!("must be at most {MAX_HORIZON}")],
        ),
        (
            "max_clusters=1000".into(),
            "max_clusters",
            vec!["must be at most 255".into(), "got 1000".into()],
        ),
        (
            "k_cap=100000".into(),
            "k_cap",
            vec!["must be at most 65535".into()],
        ),
        (
            "k_cap_actions=4294967295".into(),
            "k_cap_actions",
            vec![format!("must be at most {MAX_APT_NODES}")],
        ),
    ];
    for (arg, key, texts) in &cases {
        let e = set(&[arg]).expect_err(arg);
        assert_eq!(e.key.as_deref(), Some(*key), "{arg}: {e}");
        let m = e.to_string();
        assert!(m.contains(&format!("--set {arg}")), "{arg}: {m}");
        for t in texts {
            assert!(m.contains(t.as_str()), "{arg}: `{t}` missing in: {m}");
        }
    }
    // The bounds themselves are accepted.
    for arg in [
        format!("capacity.apt_nodes={MAX_APT_NODES}"),
        format!("capacity.samples_per_state={MAX_SAMPLES_PER_STATE}"),
        format!("eval_episodes={MAX_EVAL_EPISODES}"),
        "max_clusters=255".to_string(),
    ] {
        set(&[&arg]).unwrap_or_else(|e| panic!("{arg}: {e}"));
    }
}

#[test]
fn nonfinite_is_an_env_key_written_only_when_not_the_default() {
    use pearl_host::config::NonFinite;
    let cfg = set(&[]).expect("valid");
    assert_eq!(cfg.env.nonfinite, NonFinite::Error);
    assert!(
        !cfg.to_toml().contains("nonfinite"),
        "old config.toml files stay as they were"
    );
    let clamp = set(&["env.nonfinite=clamp"]).expect("valid");
    assert_eq!(clamp.env.nonfinite, NonFinite::Clamp);
    let text = clamp.to_toml();
    assert!(text.contains("nonfinite = \"clamp\""), "{text}");
    let back = Config::from_toml_str(&text, Origin::Preset("x".into())).expect("reads back");
    assert_eq!(back, clamp);
    let e = set(&["env.nonfinite=ignore"]).expect_err("unknown mode");
    assert_eq!(e.key.as_deref(), Some("env.nonfinite"), "{e}");
}

#[test]
fn every_mpdqn_preset_runs_pearls_protocol() {
    use pearl_host::config::Algo;
    for family in Family::ALL {
        for mp in MPDQN_PRESETS {
            for variant in [Variant::Uniform, Variant::Flexible] {
                let Some(base) = pearl_host::presets::find(family, mp.domain, variant) else {
                    continue;
                };
                let text = mp
                    .over(base)
                    .unwrap_or_else(|e| panic!("{}: {e}", mp.name()));
                let cfg = Config::from_toml_str(&text, Origin::Preset(mp.name()))
                    .unwrap_or_else(|e| panic!("{} over {}: {e}", mp.name(), base.name()));
                let pearl = preset(family, mp.domain, variant);
                let m = cfg.mpdqn.as_ref().expect("[mpdqn]");
                assert_eq!(cfg.algo, Algo::Mpdqn);
                // PEARL's budget and schedule, in both places.
                assert_eq!(
                    (cfg.episodes, cfg.horizon, cfg.eval_every, cfg.eval_episodes),
                    (
                        pearl.episodes,
                        pearl.horizon,
                        pearl.eval_every,
                        pearl.eval_episodes
                    )
                );
                assert_eq!(
                    (m.episodes, m.horizon, m.eval_episodes),
                    (
                        u64::from(pearl.episodes),
                        pearl.horizon,
                        u64::from(pearl.eval_episodes)
                    )
                );
                assert_eq!(cfg.env, pearl.env);
                // The paper's protocol: no hand-crafted passthrough.
                assert_ne!(m.init, baselines::config::InitMode::Authors);
                // The rest is the authors' Goal defaults but for the reward scale.
                let goal = baselines::config::MpdqnConfig {
                    episodes: m.episodes,
                    eval_episodes: m.eval_episodes,
                    horizon: m.horizon,
                    reward_scale: m.reward_scale,
                    init: m.init,
                    ..baselines::config::MpdqnConfig::goal()
                };
                assert_eq!(m, &goal, "{}", mp.name());
                // And PEARL's own configurations are written as before: no `algo`, no table.
                let toml = pearl.to_toml();
                assert!(!toml.contains("algo") && !toml.contains("[mpdqn]"));
                assert!(cfg.to_toml().contains("[mpdqn]"));
            }
        }
    }
    // The goal reward scaled to 1.
    let scale = |d: Domain| {
        let mp = pearl_host::presets::find_mpdqn(d).expect("preset");
        let base = pearl_host::presets::find(Family::Reference, d, Variant::Uniform).unwrap();
        Config::from_toml_str(&mp.over(base).unwrap(), Origin::Preset(mp.name()))
            .unwrap()
            .mpdqn
            .unwrap()
            .reward_scale
    };
    assert_eq!(scale(Domain::Office), 1.0 / 1000.0);
    assert_eq!(scale(Domain::Transport), 1.0 / 10_000.0);
    assert_eq!(scale(Domain::Pinball), 1.0 / 10_000.0);
    assert_eq!(scale(Domain::Soccer), 1.0 / 200.0);
}

#[test]
fn every_hyar_preset_resolves_over_its_pearl_presets() {
    for d in [
        Domain::Office,
        Domain::Pinball,
        Domain::Transport,
        Domain::Soccer,
    ] {
        let hp = pearl_host::hyar::find_preset(d).expect("HyAR preset");
        for family in [Family::Reference, Family::PaperTables] {
            for variant in [Variant::Uniform, Variant::Flexible] {
                let Some(base) = pearl_host::presets::find(family, d, variant) else {
                    continue;
                };
                let text = hp
                    .over(base)
                    .unwrap_or_else(|e| panic!("{}: {e}", hp.name()));
                let cfg = Config::from_toml_str(&text, Origin::Preset(hp.name()))
                    .unwrap_or_else(|e| panic!("{} over {}: {e}", hp.name(), base.name()));
                let h = cfg.hyar.as_ref().expect("[hyar]");
                assert_eq!(u64::from(cfg.episodes), h.episodes);
                assert_eq!(u64::from(cfg.horizon), u64::from(h.horizon));
                assert_eq!(u64::from(cfg.eval_episodes), h.eval_episodes);
                assert_eq!((h.train_steps, h.periodic_eval_every), (0, 0));
                // The TD3 and VAE values are the authors' (the same in their Goal and
                // Platform scripts); the sizes, the warm-up and the reward scale are per domain.
                let goal = baselines::hyar_config::HyarConfig {
                    episodes: h.episodes,
                    train_steps: 0,
                    eval_episodes: h.eval_episodes,
                    horizon: h.horizon,
                    warmup_episodes: h.warmup_episodes,
                    discrete_emb_dim: h.discrete_emb_dim,
                    parameter_emb_dim: h.parameter_emb_dim,
                    vae_replay_size: h.vae_replay_size,
                    reward_scale: h.reward_scale,
                    periodic_eval_every: 0,
                    ..baselines::hyar_config::HyarConfig::goal()
                };
                assert_eq!(h, &goal, "{}", hp.name());
            }
        }
    }
    let hy = |d: Domain| {
        let hp = pearl_host::hyar::find_preset(d).expect("preset");
        let base = pearl_host::presets::find(Family::Reference, d, Variant::Uniform).unwrap();
        Config::from_toml_str(&hp.over(base).unwrap(), Origin::Preset(hp.name()))
            .unwrap()
            .hyar
            .unwrap()
    };
    // The goal reward scaled to 50, what the authors' agent sees on Goal.
    assert_eq!(hy(Domain::Office).reward_scale, 50.0 / 1000.0);
    assert_eq!(hy(Domain::Transport).reward_scale, 50.0 / 10_000.0);
    assert_eq!(hy(Domain::Pinball).reward_scale, 50.0 / 10_000.0);
    assert_eq!(hy(Domain::Soccer).reward_scale, 50.0 / 200.0);
    // Goal's sizes and warm-up on Soccer; Platform's rule (2·K, 2·parameters) and warm-up
    // elsewhere.
    let sizes = |d: Domain| {
        let h = hy(d);
        (h.discrete_emb_dim, h.parameter_emb_dim, h.warmup_episodes)
    };
    assert_eq!(sizes(Domain::Soccer), (6, 6, 20_000));
    assert_eq!(sizes(Domain::Office), (8, 8, 5_000));
    assert_eq!(sizes(Domain::Pinball), (10, 10, 5_000));
    assert_eq!(sizes(Domain::Transport), (10, 10, 5_000));
}

// ---------------------------------------------------------------- the [plus] table (issue 15)

#[test]
fn plus_table_defaults_are_the_reference_and_are_not_written() {
    use pearl_host::config::{Plus, StuckTarget};
    let d = Plus::default();
    assert_eq!(
        (d.q_init, d.alpha_decay, d.alpha_min, d.stuck_target),
        (0.0, 1.0, 0.0, StuckTarget::Bootstrap)
    );
    assert_eq!(
        (
            d.stuck_escape,
            d.eval_epsilon,
            d.loop_escape,
            d.greedy_tried,
            d.alpha_visits,
            d.explore_visits
        ),
        (false, 0.0, 0, false, false, false)
    );
    for family in [Family::Reference, Family::PaperTables] {
        for domain in Domain::ALL {
            for variant in Variant::ALL {
                let c = preset(family, domain, variant);
                assert!(c.plus.is_default());
                assert!(
                    !c.to_toml().contains("[plus]"),
                    "{family}/{domain}_{variant}"
                );
                // The agent configuration is the reference's.
                let a = pearl_host::trial::agent_config(&c);
                assert_eq!(a.alpha_at(4999), c.alpha);
                assert_eq!(a.q_init, 0.0);
                assert_eq!(a.stuck_target, StuckTarget::Bootstrap);
                assert_eq!(
                    (
                        a.stuck_escape,
                        a.eval_epsilon,
                        a.loop_escape,
                        a.greedy_tried,
                        a.alpha_visits,
                        a.explore_visits
                    ),
                    (false, 0.0, 0, false, false, false)
                );
            }
        }
    }
}

#[test]
fn plus_keys_set_on_any_family_and_are_validated_by_name() {
    use pearl_host::config::StuckTarget;
    let c = set(&[
        "plus.q_init=-4",
        "plus.alpha_decay=0.999",
        "plus.alpha_min=0.01",
        "plus.stuck_target=repeat",
        "plus.stuck_escape=true",
        "plus.eval_epsilon=0.05",
        "plus.loop_escape=8",
        "plus.greedy_tried=true",
        "plus.alpha_visits=true",
        "plus.explore_visits=true",
    ])
    .expect("valid plus keys");
    assert_eq!(c.plus.q_init, -4.0);
    assert_eq!(c.plus.stuck_target, StuckTarget::Repeat);
    let text = c.to_toml();
    assert!(text.contains("[plus]"), "{text}");
    let back = Config::from_toml_str(&text, Origin::Preset("x".into())).expect("reads back");
    assert_eq!(back, c);
    let a = pearl_host::trial::agent_config(&c);
    assert_eq!((a.q_init, a.alpha_decay, a.alpha_min), (-4.0, 0.999, 0.01));
    assert_eq!(
        (a.stuck_escape, a.eval_epsilon, a.loop_escape),
        (true, 0.05, 8)
    );
    assert!(
        a.greedy_tried && text.contains("greedy_tried = true"),
        "{text}"
    );
    assert!(
        a.alpha_visits && text.contains("alpha_visits = true"),
        "{text}"
    );
    // greedy_tried and alpha_visits are written only when on: a [plus] table from before the
    // keys reads, and writes back, the same.
    let off = set(&[
        "plus.loop_escape=8",
        "plus.greedy_tried=false",
        "plus.alpha_visits=false",
    ])
    .expect("valid");
    assert!(!off.plus.greedy_tried && !off.to_toml().contains("greedy_tried"));
    assert!(!off.plus.alpha_visits && !off.to_toml().contains("alpha_visits"));
    assert!(a.explore_visits && text.contains("explore_visits = true"));
    let off_ev = set(&["plus.loop_escape=8", "plus.explore_visits=false"]).expect("valid");
    assert!(!off_ev.to_toml().contains("explore_visits"));
    assert_eq!(off, set(&["plus.loop_escape=8"]).expect("valid"));
    // A [plus] table written before the greedy switches existed reads as their defaults.
    let old = text
        .lines()
        .filter(|l| {
            !l.starts_with("stuck_escape")
                && !l.starts_with("eval_epsilon")
                && !l.starts_with("loop_escape")
                && !l.starts_with("greedy_tried")
                && !l.starts_with("alpha_visits")
                && !l.starts_with("explore_visits")
        })
        .collect::<Vec<_>>()
        .join("\n");
    let back = Config::from_toml_str(&old, Origin::Preset("x".into())).expect("old table reads");
    assert_eq!(
        (
            back.plus.stuck_escape,
            back.plus.eval_epsilon,
            back.plus.loop_escape,
            back.plus.greedy_tried,
            back.plus.alpha_visits,
            back.plus.explore_visits
        ),
        (false, 0.0, 0, false, false, false)
    );
    for (arg, key) in [
        ("plus.q_init=1e9", "plus.q_init"),
        ("plus.q_init=nan", "plus.q_init"),
        ("plus.alpha_decay=0", "plus.alpha_decay"),
        ("plus.alpha_decay=1.5", "plus.alpha_decay"),
        ("plus.alpha_min=-0.1", "plus.alpha_min"),
        ("plus.alpha_min=0.9", "plus.alpha_min"),
        ("plus.stuck_target=wall", "plus.stuck_target"),
        ("plus.stuck_escape=1", "plus.stuck_escape"),
        ("plus.eval_epsilon=1.5", "plus.eval_epsilon"),
        ("plus.eval_epsilon=-0.1", "plus.eval_epsilon"),
        ("plus.loop_escape=17", "plus.loop_escape"),
        ("plus.loop_escape=-1", "plus.loop_escape"),
        ("plus.greedy_tried=yes", "plus.greedy_tried"),
        ("plus.alpha_visits=1", "plus.alpha_visits"),
        ("plus.explore_visits=1", "plus.explore_visits"),
        ("plus.q_inti=1", "plus.q_inti"),
    ] {
        let e = set(&[arg]).expect_err(arg);
        assert_eq!(e.key.as_deref(), Some(key), "{arg}: {e}");
    }
}

#[test]
fn plus_bootstrap_bonus_scales_with_the_goal_reward_and_is_validated_by_name() {
    let resolve = |domain: Domain, args: &[&str]| resolve_with(Family::Reference, domain, args);
    // The agent takes b·R: R = 200 in PEARL's Soccer, 50 in gym-goal's, 1 000 in Office.
    for (domain, args, bonus) in [
        (Domain::Soccer, &["plus.bootstrap_bonus=0.3"][..], 60.0),
        (
            Domain::Soccer,
            &[
                "plus.bootstrap_bonus=0.3",
                "env.soccer_variant=\"gym-goal\"",
            ][..],
            15.0,
        ),
        (Domain::Office, &["plus.bootstrap_bonus=0.01"][..], 10.0),
    ] {
        let c = resolve(domain, args).expect("valid");
        let a = pearl_host::trial::agent_config(&c);
        assert!(
            (a.bootstrap_bonus - bonus).abs() < 1e-9,
            "{args:?}: {}",
            a.bootstrap_bonus
        );
        assert!(a.counts_visits());
        let text = c.to_toml();
        assert!(text.contains("bootstrap_bonus = "), "{text}");
        let back = Config::from_toml_str(&text, Origin::Preset("x".into())).expect("reads back");
        assert_eq!(back, c);
    }
    // Off by default, and not written then: earlier tables read and fingerprint as before.
    let off = resolve(Domain::Soccer, &["plus.bootstrap_bonus=0"]).expect("valid");
    assert_eq!(off.plus.bootstrap_bonus, 0.0);
    assert!(!off.to_toml().contains("bootstrap_bonus"));
    assert_eq!(off, resolve(Domain::Soccer, &[]).expect("valid"));
    let a = pearl_host::trial::agent_config(&off);
    assert_eq!(a.bootstrap_bonus, 0.0);
    for arg in [
        "plus.bootstrap_bonus=-0.1",
        "plus.bootstrap_bonus=nan",
        "plus.bootstrap_bonus=inf",
        "plus.bootstrap_bonus=101",
        "plus.bootstrap_bonus=true",
    ] {
        let e = resolve(Domain::Soccer, &[arg]).expect_err(arg);
        assert_eq!(e.key.as_deref(), Some("plus.bootstrap_bonus"), "{arg}: {e}");
    }
}

#[test]
fn plus_bootstrap_bonus_fade_reaches_the_agent_and_is_validated_by_name() {
    let resolve = |family: Family, args: &[&str]| resolve_with(family, Domain::Soccer, args);
    // Never fades by default, and is not written then.
    let plain = resolve(Family::Reference, &["plus.bootstrap_bonus=0.3"]).expect("valid");
    assert!(plain.plus.bootstrap_bonus_fade.is_empty());
    assert!(!plain.to_toml().contains("bootstrap_bonus_fade"));
    let a = pearl_host::trial::agent_config(&plain);
    assert_eq!(a.bootstrap_bonus_fade, [u32::MAX, u32::MAX]);
    assert_eq!(a.bootstrap_bonus_at(u32::MAX), a.bootstrap_bonus);
    // Set: the agent fades its b·R over the episodes given, and the table reads back.
    let c = resolve(
        Family::Reference,
        &[
            "plus.bootstrap_bonus=0.3",
            "plus.bootstrap_bonus_fade=[1000, 3000]",
        ],
    )
    .expect("valid");
    let a = pearl_host::trial::agent_config(&c);
    assert_eq!(a.bootstrap_bonus_fade, [1000, 3000]);
    assert!((a.bootstrap_bonus_at(1000) - 60.0).abs() < 1e-9);
    assert!((a.bootstrap_bonus_at(2000) - 30.0).abs() < 1e-9);
    assert_eq!(a.bootstrap_bonus_at(3000), 0.0);
    let text = c.to_toml();
    assert!(
        text.contains("bootstrap_bonus_fade = [1000, 3000]"),
        "{text}"
    );
    let back = Config::from_toml_str(&text, Origin::Preset("x".into())).expect("reads back");
    assert_eq!(back, c);
    // The Soccer plus presets fade over [5000, 10000]: their 5 000-episode runs keep the whole
    // bonus.
    let plus = resolve(Family::Plus, &[]).expect("valid");
    assert_eq!(plus.plus.bootstrap_bonus_fade, vec![5000, 10000]);
    let a = pearl_host::trial::agent_config(&plus);
    assert_eq!(a.bootstrap_bonus_at(4999), a.bootstrap_bonus);
    assert!(a.bootstrap_bonus > 0.0);
    // Refused by name: the wrong length, an end before the start, negative or fractional
    // episodes.
    for (arg, needle) in [
        ("plus.bootstrap_bonus_fade=[5000]", "two training episodes"),
        (
            "plus.bootstrap_bonus_fade=[1, 2, 3]",
            "two training episodes",
        ),
        (
            "plus.bootstrap_bonus_fade=[3000, 1000]",
            "no earlier than it starts",
        ),
        ("plus.bootstrap_bonus_fade=[-1, 10]", ""),
        ("plus.bootstrap_bonus_fade=[0.5, 10]", ""),
        ("plus.bootstrap_bonus_fade=5000", ""),
    ] {
        let e = resolve(Family::Reference, &[arg]).expect_err(arg);
        assert!(
            e.key.as_deref() == Some("plus.bootstrap_bonus_fade"),
            "{arg}: {e}"
        );
        assert!(e.to_string().contains(needle), "{arg}: {e}");
    }
}

#[test]
fn plus_guard_episodes_reaches_the_agent_and_is_validated_by_name() {
    let resolve = |args: &[&str]| resolve_with(Family::Reference, Domain::Office, args);
    // Off by default, and not written then.
    let plain = resolve(&[]).expect("valid");
    assert_eq!(plain.plus.guard_episodes, 0);
    assert!(!plain.to_toml().contains("guard_episodes"));
    assert!(!pearl_host::trial::agent_config(&plain).guards_policy());
    // Set: the agent guards with that many validation episodes, and the table reads back.
    let c = resolve(&["plus.guard_episodes=50"]).expect("valid");
    let a = pearl_host::trial::agent_config(&c);
    assert_eq!(a.guard_episodes, 50);
    assert!(a.guards_policy());
    let text = c.to_toml();
    assert!(text.contains("guard_episodes = 50"), "{text}");
    assert_eq!(
        Config::from_toml_str(&text, Origin::Preset("x".into())).expect("reads back"),
        c
    );
    let sizes = pearl_host::trial::storage_sizes(&c);
    assert_eq!(sizes.q_guard, sizes.actions);
    assert_eq!(pearl_host::trial::storage_sizes(&plain).q_guard, 0);
    // On (50) in the Office, Transport and Pinball plus presets; off everywhere else.
    for domain in Domain::ALL {
        for variant in Variant::ALL {
            let p = preset(Family::Plus, domain, variant).plus;
            let on = matches!(domain, Domain::Office | Domain::Transport | Domain::Pinball);
            assert_eq!(
                p.guard_episodes,
                if on { 50 } else { 0 },
                "plus/{domain}_{variant}"
            );
        }
    }
    // Above the cap or not a count: refused by name.
    assert!(resolve(&["plus.guard_episodes=10000"]).is_ok());
    let e = resolve(&["plus.guard_episodes=10001"]).expect_err("too many");
    assert_eq!(e.key.as_deref(), Some("plus.guard_episodes"), "{e}");
    assert!(e.to_string().contains("at most 10000"), "{e}");
    for arg in ["plus.guard_episodes=-1", "plus.guard_episodes=2.5"] {
        let e = resolve(&[arg]).expect_err(arg);
        assert!(e.to_string().contains("guard_episodes"), "{arg}: {e}");
    }
}

#[test]
fn plus_guard_pool_reaches_the_agent_and_needs_the_guard() {
    let resolve = |args: &[&str]| resolve_with(Family::Reference, Domain::Office, args);
    // Off by default, and not written then.
    let plain = resolve(&["plus.guard_episodes=50"]).expect("valid");
    assert!(!plain.plus.guard_pool);
    assert!(!plain.to_toml().contains("guard_pool"));
    assert!(!pearl_host::trial::agent_config(&plain).guard_pool);
    // Set: it reaches the agent and the table reads back.
    let c = resolve(&["plus.guard_episodes=50", "plus.guard_pool=true"]).expect("valid");
    assert!(pearl_host::trial::agent_config(&c).guard_pool);
    let text = c.to_toml();
    assert!(text.contains("guard_pool = true"), "{text}");
    assert_eq!(
        Config::from_toml_str(&text, Origin::Preset("x".into())).expect("reads back"),
        c
    );
    // Without the guard: refused by name, saying what to set.
    let e = resolve(&["plus.guard_pool=true"]).expect_err("no guard");
    assert_eq!(e.key.as_deref(), Some("plus.guard_pool"), "{e}");
    assert!(e.to_string().contains("plus.guard_episodes"), "{e}");
    // On wherever the guard is (the Office, Transport and Pinball plus presets); off everywhere
    // else.
    for domain in Domain::ALL {
        for variant in Variant::ALL {
            let p = preset(Family::Plus, domain, variant).plus;
            assert_eq!(
                p.guard_pool,
                p.guard_episodes > 0,
                "plus/{domain}_{variant}"
            );
            assert!(!preset(Family::Reference, domain, variant).plus.guard_pool);
        }
    }
}

#[test]
fn plus_greedy_average_reaches_the_agent_and_is_validated_by_name() {
    let resolve = |args: &[&str]| resolve_with(Family::Reference, Domain::Office, args);
    // Off by default, and not written then.
    let plain = resolve(&[]).expect("valid");
    assert_eq!(plain.plus.greedy_average, 0.0);
    assert!(!plain.to_toml().contains("greedy_average"));
    assert!(!pearl_host::trial::agent_config(&plain).averages_q());
    // Set: the agent averages with that share, and the table reads back.
    let c = resolve(&["plus.greedy_average=0.02"]).expect("valid");
    let a = pearl_host::trial::agent_config(&c);
    assert_eq!(a.greedy_average, 0.02);
    assert!(a.averages_q());
    let text = c.to_toml();
    assert!(text.contains("greedy_average = 0.02"), "{text}");
    assert_eq!(
        Config::from_toml_str(&text, Origin::Preset("x".into())).expect("reads back"),
        c
    );
    // On in the Office and Transport-flexible plus presets (0.02), with refine_after_success in
    // Office's; off everywhere else.
    for domain in Domain::ALL {
        for variant in Variant::ALL {
            let p = preset(Family::Plus, domain, variant).plus;
            let office = domain == Domain::Office;
            let on = office || (domain == Domain::Transport && variant == Variant::Flexible);
            assert_eq!(
                (p.greedy_average, p.refine_after_success),
                (if on { 0.02 } else { 0.0 }, office),
                "plus/{domain}_{variant}"
            );
        }
    }
    // 1 is allowed (the average is Q after every episode); outside [0, 1] or NaN is refused by name.
    assert!(resolve(&["plus.greedy_average=1.0"]).is_ok());
    for arg in [
        "plus.greedy_average=1.5",
        "plus.greedy_average=-0.1",
        "plus.greedy_average=nan",
        "plus.greedy_average=inf",
    ] {
        let e = resolve(&[arg]).expect_err(arg);
        assert!(
            e.key.as_deref() == Some("plus.greedy_average"),
            "{arg}: {e}"
        );
        assert!(e.to_string().contains("must be in [0, 1]"), "{arg}: {e}");
    }
}

#[test]
fn plus_refine_after_success_reaches_the_agent_and_is_written_only_when_on() {
    let resolve = |args: &[&str]| resolve_with(Family::Reference, Domain::Office, args);
    let plain = resolve(&[]).expect("valid");
    assert!(!plain.plus.refine_after_success);
    assert!(!plain.to_toml().contains("refine_after_success"));
    assert!(!pearl_host::trial::agent_config(&plain).refine_after_success);
    let c = resolve(&["plus.refine_after_success=true"]).expect("valid");
    assert!(pearl_host::trial::agent_config(&c).refine_after_success);
    let text = c.to_toml();
    assert!(text.contains("refine_after_success = true"), "{text}");
    assert_eq!(
        Config::from_toml_str(&text, Origin::Preset("x".into())).expect("reads back"),
        c
    );
    let e = resolve(&["plus.refine_after_success=1"]).expect_err("not a bool");
    assert_eq!(e.key.as_deref(), Some("plus.refine_after_success"), "{e}");
}

#[test]
fn plus_frozen_params_reach_the_agent_and_are_validated_by_name() {
    let resolve = |domain: Domain, args: &[&str]| resolve_with(Family::Reference, domain, args);
    let c = resolve(Domain::Soccer, &["plus.frozen_params=[[0, 1], [2, 0]]"]).expect("valid");
    assert_eq!(c.plus.frozen_params, vec![[0, 1], [2, 0]]);
    let a = pearl_host::trial::agent_config(&c);
    assert_eq!(a.frozen_params, [0b10, 0, 0b01, 0, 0, 0, 0, 0]);
    let text = c.to_toml();
    assert!(text.contains("frozen_params = [[0, 1], [2, 0]]"), "{text}");
    assert_eq!(
        Config::from_toml_str(&text, Origin::Preset("x".into())).expect("reads back"),
        c
    );
    // The initial abstraction: 3 bisections give kick-to 8 x intervals (not 8 x 8), each
    // shoot 8, in each of Soccer's 512 initial states.
    let count = |c: &Config| {
        pearl_host::trial::with_agent(c, 0, |agent, _, _| agent.abstraction().num_actions())
            .expect("agent")
    };
    let frozen = resolve(Domain::Soccer, &["plus.frozen_params=[[0, 1]]"]).expect("valid");
    assert_eq!(count(&frozen), 512 * (8 + 8 + 8));
    assert_eq!(
        count(&resolve(Domain::Soccer, &[]).expect("valid")),
        512 * (64 + 8 + 8)
    );
    // Empty (the default) is not written, so every earlier config.toml reads the same.
    let off = resolve(Domain::Soccer, &["plus.frozen_params=[]"]).expect("valid");
    assert!(!off.to_toml().contains("frozen_params"));
    assert_eq!(off, resolve(Domain::Soccer, &[]).expect("valid"));
    assert_eq!(
        pearl_host::trial::agent_config(&off).frozen_params,
        [0; pearl_core::space::MAX_ACTIONS]
    );
    for (domain, arg, what) in [
        (Domain::Soccer, "plus.frozen_params=[[3, 0]]", "label 3"),
        (
            Domain::Soccer,
            "plus.frozen_params=[[1, 1]]",
            "parameter 1 of label 1",
        ),
        (
            Domain::Soccer,
            "plus.frozen_params=[[0, 1], [0, 1]]",
            "repeats [0, 1]",
        ),
        (Domain::Soccer, "plus.frozen_params=[[0]]", ""),
        (Domain::Soccer, "plus.frozen_params=[[-1, 0]]", ""),
        (
            Domain::Office,
            "plus.frozen_params=[[0, 2]]",
            "parameter 2 of label 0",
        ),
    ] {
        let e = resolve(domain, &[arg]).expect_err(arg);
        assert_eq!(e.key.as_deref(), Some("plus.frozen_params"), "{arg}: {e}");
        assert!(e.to_string().contains(what), "{arg}: {e}");
    }
}

#[test]
fn plus_family_is_the_reference_family_plus_its_table() {
    for domain in Domain::ALL {
        for variant in Variant::ALL {
            let mut plus = preset(Family::Plus, domain, variant);
            let reference = preset(Family::Reference, domain, variant);
            plus.plus = reference.plus.clone();
            // Office flexible's 400-step cut bootstraps (docs/results/PLUS.md, "A time limit
            // that bootstraps"): the one `[compat]` key a `plus` preset changes.
            if (domain, variant) == (Domain::Office, Variant::Flexible) {
                assert!(!plus.compat.timeout_is_terminal, "plus/{domain}_{variant}");
                assert!(reference.compat.timeout_is_terminal);
                plus.compat.timeout_is_terminal = true;
            }
            // Soccer's finer initial action resolution goes with its frozen kick-to y
            // (docs/results/PLUS.md, "Action resolution"): with Office flexible's above, the
            // only keys outside `[plus]` that a `plus` preset changes.
            if domain == Domain::Soccer {
                assert_eq!(
                    (plus.initial_action_bisections, plus.capacity.apt_nodes),
                    (5, 524_288),
                    "plus/{domain}_{variant}"
                );
                assert_eq!(
                    (
                        reference.initial_action_bisections,
                        reference.capacity.apt_nodes
                    ),
                    (3, 262_144)
                );
                plus.initial_action_bisections = reference.initial_action_bisections;
                plus.capacity.apt_nodes = reference.capacity.apt_nodes;
            }
            assert_eq!(plus, reference, "plus/{domain}_{variant}");
        }
    }
    assert_eq!("plus".parse::<Family>().expect("a family"), Family::Plus);
}
