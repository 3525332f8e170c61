//! `pearl report` on tiny runs made here (Office, uniform, 2 trials × 200 episodes, as two
//! shards of one experiment): the Markdown and its tables, the figures (PNG and SVG), shard
//! merging, and missing experiments said plainly; the compact copy (`pearl compact`) gives the
//! same report byte for byte; two preset families side by side, labelled, paired and coloured.

use std::fs;
use std::path::{Path, PathBuf};

use pearl_host::compact;
use pearl_host::config::{Config, Domain, Override, Variant};
use pearl_host::output;
use pearl_host::plot;
use pearl_host::presets::{self, Family};
use pearl_host::report;
use pearl_host::runner::{self, Plan};
use pearl_host::trial;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("report-{name}"));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

fn office_uniform(extra: &[&str]) -> Config {
    let mut args = vec!["episodes=200"];
    args.extend_from_slice(extra);
    let overrides: Vec<Override> = args
        .iter()
        .map(|a| Override::from_set(a).expect("KEY=VALUE"))
        .collect();
    presets::find(Family::PaperTables, Domain::Office, Variant::Uniform)
        .expect("preset")
        .resolve(&overrides)
        .expect("valid")
}

fn train(cfg: &Config, out: &Path, first: u64, trials: u64) {
    let plan = Plan {
        out: out.to_path_buf(),
        first_trial: first,
        trials,
        threads: 2,
        resume: false,
        command: "pearl train (report test)".into(),
        progress: false,
        log_every: std::time::Duration::from_secs(60),
    };
    runner::run(cfg, &plan, trial::run_trial).unwrap_or_else(|e| panic!("{e}"));
}

fn assert_png(path: &Path, min_bytes: usize) {
    let b = fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        b.starts_with(b"\x89PNG\r\n\x1a\n"),
        "{} is not a PNG",
        path.display()
    );
    assert!(b.len() > min_bytes, "{}: {} bytes", path.display(), b.len());
}

fn assert_svg(path: &Path, min_bytes: usize) {
    let t = fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(t.contains("<svg"), "{} is not an SVG", path.display());
    assert!(t.len() > min_bytes, "{}: {} bytes", path.display(), t.len());
}

fn pm(xs: &[f64], digits: usize) -> String {
    let (m, s) = output::mean_std(xs).expect("values");
    format!("{m:.digits$} ± {s:.digits$}")
}

#[test]
fn report_merges_shards_and_writes_tables_and_figures() {
    let dir = scratch("office");
    let cfg = office_uniform(&[]);
    // Two shards of one experiment: trial 0 and trial 1.
    let (a, b) = (dir.join("shard_a"), dir.join("shard_b"));
    train(&cfg, &a, 0, 1);
    train(&cfg, &b, 1, 1);
    // An ablation run (β = TD) of the same domain, as flexible.
    let flex = presets::find(Family::PaperTables, Domain::Office, Variant::Flexible)
        .expect("preset")
        .resolve(&[
            Override::from_set("episodes=200").expect("set"),
            Override::from_set("beta_mode=\"td\"").expect("set"),
        ])
        .expect("valid");
    let td = dir.join("flex_td");
    train(&flex, &td, 0, 2);

    let out = dir.join("results");
    let r = report::write_report(&[a.clone(), b.clone(), td.clone()], &out)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.groups.len(), 2, "{:?}", r.groups);
    let md = fs::read_to_string(out.join("README.md")).expect("README.md");

    // The shards are one experiment of 2 trials; no path is in the report.
    assert!(
        md.lines()
            .any(|l| l.starts_with("| office | uniform | TD-to-V | 2 | 200 | 0 |")),
        "no merged runs row in\n{md}"
    );
    assert!(
        !md.contains("shard_a") && !md.contains(&*dir.to_string_lossy()),
        "{md}"
    );

    // Abstraction sizes: recomputed from the done.json files.
    let mut states = Vec::new();
    let mut actions = Vec::new();
    let mut wall = Vec::new();
    let mut success = Vec::new();
    for (d, k) in [(&a, 0), (&b, 1)] {
        let rec =
            output::read_done(&output::trial_dir(d, k).join(output::DONE_FILE)).expect("done");
        states.push(f64::from(rec.abstract_states));
        actions.push(f64::from(rec.abstract_actions));
        wall.push(rec.wall_s);
        success.push(rec.final_success.expect("evaluated"));
    }
    let sizes = format!(
        "| office | uniform | TD-to-V | 2 | {} | {} | — (not in the paper) |",
        pm(&states, 1),
        pm(&actions, 1)
    );
    assert!(md.contains(&sizes), "no `{sizes}` in\n{md}");
    // The paper's table beside ours, and settings without runs said plainly.
    assert!(md.contains("## Final abstraction sizes"), "{md}");
    assert!(md.contains("| office | flexible | TD | 2 |"), "{md}");
    assert!(
        md.contains("| office | flexible | V | 0 | no runs | no runs | 232 |"),
        "{md}"
    );
    assert!(
        md.contains("| soccer | flexible | TD-to-V | 0 | no runs | no runs | 544 |"),
        "{md}"
    );
    assert!(md.contains("**Missing:** no runs for"), "{md}");
    assert!(md.contains("soccer uniform TD-to-V"), "{md}");
    // Wall time beside the paper's runtime, with the machine.
    let wall_row = format!(
        "| office | uniform | TD-to-V | 2 | 200 | {} | {:.1} | 3764.67 |",
        pm(&wall, 2),
        wall.iter().sum::<f64>()
    );
    assert!(md.contains(&wall_row), "no `{wall_row}` in\n{md}");
    // Side by side with the paper's four methods, ours where there are runs.
    assert!(
        md.lines().any(|l| l.starts_with("| office | ")
            && l.ends_with(" (200 ep.) | 3764.67 | no runs | > 345600.0 | no runs | > 345600.0 |")),
        "{md}"
    );
    assert!(!md.contains("logical cores"), "{md}");
    // Greedy success and the thresholds.
    let reached = |t: f64| {
        let mut n = 0;
        for (d, k) in [(&a, 0), (&b, 1)] {
            let ev = output::read_evals(&output::trial_dir(d, k).join(output::EVAL_FILE))
                .expect("eval.csv");
            if ev.iter().any(|e| e.success_rate >= t) {
                n += 1;
            }
        }
        n
    };
    let success_row = format!("| office | uniform | TD-to-V | 2 | {} |", pm(&success, 3));
    let line = md
        .lines()
        .find(|l| l.starts_with(&success_row))
        .unwrap_or_else(|| panic!("no `{success_row}` in\n{md}"));
    assert!(line.contains(&format!("{}/2", reached(0.5))), "{line}");
    let (mut ended, mut fell) = (0, 0);
    for (d, k) in [(&a, 0), (&b, 1)] {
        let ev =
            output::read_evals(&output::trial_dir(d, k).join(output::EVAL_FILE)).expect("eval.csv");
        ended += usize::from(ev.last().is_some_and(|e| e.success_rate >= 0.9));
        fell += usize::from(report::falls(&ev, 0.9, 0.3));
    }
    assert!(
        line.ends_with(&format!("{}/2 | {ended}/2 | {fell}/2 |", reached(0.9))),
        "{line}"
    );

    // Figures: both, PNG and SVG, non-trivial.
    for stem in [report::CURVES_FIGURE, report::ABLATION_FIGURE] {
        assert_png(&out.join(format!("{stem}.png")), 20_000);
        assert_svg(&out.join(format!("{stem}.svg")), 10_000);
        assert!(md.contains(&format!("({stem}.png)")), "{md}");
    }
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn report_without_ablation_says_so_and_draws_no_ablation_figure() {
    let dir = scratch("no-ablation");
    let run = dir.join("run");
    train(&office_uniform(&[]), &run, 0, 2);
    let out = dir.join("results");
    let r =
        report::write_report(std::slice::from_ref(&run), &out).unwrap_or_else(|e| panic!("{e}"));
    let md = fs::read_to_string(&r.markdown).expect("README.md");
    assert!(md.contains("No ablation runs"), "{md}");
    assert!(
        !out.join(format!("{}.png", report::ABLATION_FIGURE))
            .exists()
    );
    assert_png(&out.join(format!("{}.png", report::CURVES_FIGURE)), 20_000);
    // 4 domains × (4 PEARL settings + MP-DQN + HyAR), but the one run.
    assert!(r.missing.len() == 23, "{:?}", r.missing);
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn different_configurations_are_labelled_not_merged() {
    let dir = scratch("mismatch");
    let (a, b) = (dir.join("a"), dir.join("b"));
    train(&office_uniform(&[]), &a, 0, 2);
    train(&office_uniform(&["alpha=0.2"]), &b, 0, 2);
    let out = dir.join("out");
    let r = report::write_report(&[a, b], &out).unwrap_or_else(|e| panic!("{e}"));
    let labels: Vec<&str> = r.groups.iter().map(|k| k.label.as_str()).collect();
    assert_eq!(labels, vec!["", "alpha=0.2"], "{:?}", r.groups);
    let md = fs::read_to_string(&r.markdown).expect("README.md");
    assert!(
        md.contains("| office | uniform (alpha=0.2) | TD-to-V | 2 | 200 |"),
        "{md}"
    );
    // They differ in one key and share trials 0 and 1: paired.
    assert!(
        md.contains(
            "| office | alpha=0.05 vs alpha=0.2 (uniform, TD-to-V) | final greedy success | 2 |"
        ),
        "{md}"
    );
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn shards_holding_one_trial_twice_are_refused() {
    let dir = scratch("twice");
    let (a, b) = (dir.join("a"), dir.join("b"));
    train(&office_uniform(&[]), &a, 0, 1);
    train(&office_uniform(&[]), &b, 0, 1);
    let e = report::write_report(&[a, b], &dir.join("out"))
        .expect_err("trial 0 twice")
        .to_string();
    assert!(e.contains("trial 0 is in two directories"), "{e}");
    let _ = fs::remove_dir_all(&dir);
}

fn same_files(x: &Path, y: &Path) {
    let mut names: Vec<String> = fs::read_dir(x)
        .expect("report dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(names.contains(&"README.md".to_string()), "{names:?}");
    assert!(names.iter().any(|n| n.ends_with(".svg")), "{names:?}");
    for n in &names {
        let (bx, by) = (fs::read(x.join(n)).expect("file"), fs::read(y.join(n)));
        assert_eq!(Some(&bx), by.as_ref().ok(), "{n} differs");
    }
}

#[test]
fn report_from_the_compact_copy_is_identical() {
    let dir = scratch("compact");
    let cfg = presets::find(Family::Reference, Domain::Office, Variant::Uniform)
        .expect("preset")
        .resolve(&[Override::from_set("episodes=250").expect("set")])
        .expect("valid");
    // Two shards (250 episodes: the last block is partial) and a flexible run with a β ablation.
    let (a, b) = (dir.join("office_uniform"), dir.join("office_uniform_b"));
    train(&cfg, &a, 0, 2);
    train(&cfg, &b, 2, 1);
    let flex = |beta: &str| {
        presets::find(Family::Reference, Domain::Office, Variant::Flexible)
            .expect("preset")
            .resolve(&[
                Override::from_set("episodes=250").expect("set"),
                Override::from_set(&format!("beta_mode=\"{beta}\"")).expect("set"),
            ])
            .expect("valid")
    };
    let (f, td) = (dir.join("office_flexible"), dir.join("office_flexible_td"));
    train(&flex("td-to-v"), &f, 0, 3);
    train(&flex("td"), &td, 0, 3);
    // An unfinished trial stays unfinished in the copy.
    fs::create_dir_all(output::trial_dir(&f, 7)).expect("dir");
    let runs = vec![a.clone(), b.clone(), f.clone(), td.clone()];
    let data = dir.join("data");
    let written = compact::compact(&runs, &data).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(written.len(), 3, "{written:?}");
    // The shards are one setting; curve.csv holds the blocks; episodes.csv is not copied.
    let t2 = output::trial_dir(&data.join("office_uniform"), 2);
    assert!(t2.join(compact::CURVE_FILE).is_file() && !t2.join("episodes.csv").exists());
    let eps = output::read_episodes(&output::trial_dir(&b, 2).join("episodes.csv")).expect("eps");
    assert_eq!(
        compact::read_curve_csv(&t2.join(compact::CURVE_FILE)).expect("curve"),
        compact::blocks(&eps)
    );
    assert_eq!(compact::blocks(&eps).len(), 3);
    assert!(
        output::trial_dir(&data.join("office_flexible"), 7)
            .join(compact::UNFINISHED_FILE)
            .is_file()
    );
    let (full, small) = (dir.join("report_full"), dir.join("report_compact"));
    report::write_report(&runs, &full).unwrap_or_else(|e| panic!("{e}"));
    let copies: Vec<PathBuf> = written.clone();
    report::write_report(&copies, &small).unwrap_or_else(|e| panic!("{e}"));
    same_files(&full, &small);
    let md = fs::read_to_string(full.join("README.md")).expect("README.md");
    assert!(
        md.contains("| office | flexible | TD-to-V | 3 | 250 | 1 |"),
        "{md}"
    );
    // The β ablation's pairs: TD-to-V vs TD over trials 0..3, identical eval.csv counted.
    let row = md
        .lines()
        .find(|l| l.starts_with("| office | TD-to-V vs TD (flexible) | final greedy success | 3 |"))
        .unwrap_or_else(|| panic!("no paired row in\n{md}"));
    let identical = (0..3)
        .filter(|&k| {
            let e = |d: &Path| fs::read(output::trial_dir(d, k).join("eval.csv")).expect("eval");
            e(&f) == e(&td)
        })
        .count();
    assert!(row.ends_with(&format!("| {identical}/3 |")), "{row}");
    // Compacting again replaces the copy; a directory that is not a copy is refused.
    compact::compact(&runs, &data).unwrap_or_else(|e| panic!("{e}"));
    let e = compact::compact(std::slice::from_ref(&a), &dir)
        .expect_err("office_uniform is a run directory")
        .to_string();
    assert!(e.contains("is not a compact copy"), "{e}");
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn two_preset_families_side_by_side() {
    let dir = scratch("families");
    let mk = |family| {
        presets::find(family, Domain::Office, Variant::Flexible)
            .expect("preset")
            .resolve(&[Override::from_set("episodes=200").expect("set")])
            .expect("valid")
    };
    let (r, p) = (dir.join("reference"), dir.join("paper_tables"));
    train(&mk(Family::Reference), &r, 0, 2);
    train(&mk(Family::PaperTables), &p, 0, 2);
    let out = dir.join("out");
    let rep = report::write_report(&[p.clone(), r.clone()], &out).unwrap_or_else(|e| panic!("{e}"));
    let labels: Vec<&str> = rep.groups.iter().map(|k| k.label.as_str()).collect();
    assert_eq!(labels, vec!["preset=paper-tables", "preset=reference"]);
    let md = fs::read_to_string(&rep.markdown).expect("README.md");
    for l in labels {
        assert!(
            md.contains(&format!("| office | flexible ({l}) | TD-to-V | 2 | 200 |")),
            "{l}: {md}"
        );
    }
    let row = md
        .lines()
        .find(|l| {
            l.starts_with(
                "| office | preset=paper-tables vs preset=reference (flexible, TD-to-V) | final greedy success | 2 |",
            )
        })
        .unwrap_or_else(|| panic!("no paired row in\n{md}"));
    // The p-value is the Wilcoxon test's on the final successes, A − B by trial.
    let fin = |d: &Path, k| {
        output::read_done(&output::trial_dir(d, k).join("done.json"))
            .expect("done")
            .final_success
            .expect("evaluated")
    };
    let d: Vec<f64> = (0..2).map(|k| fin(&p, k) - fin(&r, k)).collect();
    let w = pearl_host::stats::wilcoxon(&d).expect("test");
    assert!(row.contains(&format!("| {} |", w.route.as_str())), "{row}");
    assert!(
        row.contains(&format!("| {} | {} |", w.n, w.n_nonzero)),
        "{row}"
    );
    // Colours. One method (flexible TD-to-V) under two labels: the labels walk the palette
    // backwards from the method's colour, no tints.
    let hex =
        |c: plotters::style::RGBColor| format!("stroke=\"#{:02X}{:02X}{:02X}\"", c.0, c.1, c.2);
    let svg = |out: &Path| {
        fs::read_to_string(out.join(format!("{}.svg", report::CURVES_FIGURE))).expect("svg")
    };
    let one = svg(&out);
    for c in [plot::colour(0), plot::colour(9)] {
        assert!(one.contains(&hex(c)), "{} missing", hex(c));
    }
    assert!(!one.contains(&hex(plot::tint(plot::colour(0), 1))));
    // Two methods (uniform too): the second label's curves are tints of their method's colour.
    let u = dir.join("uniform");
    train(&office_uniform(&[]), &u, 0, 2);
    let out2 = dir.join("out2");
    report::write_report(&[p.clone(), r.clone(), u], &out2).unwrap_or_else(|e| panic!("{e}"));
    let two = svg(&out2);
    for c in [
        plot::colour(0),
        plot::colour(1),
        plot::tint(plot::colour(0), 1),
    ] {
        assert!(two.contains(&hex(c)), "{} missing", hex(c));
    }
    assert!(!two.contains(&hex(plot::colour(9))));
    let _ = fs::remove_dir_all(&dir);
}
