//! `pearl report` on tiny runs made here (Office, uniform, 2 trials × 200 episodes, as two
//! shards of one experiment): the Markdown and its tables, the figures (PNG and SVG), shard
//! merging, and missing experiments said plainly.

use std::fs;
use std::path::{Path, PathBuf};

use pearl_host::config::{Config, Domain, Override, Variant};
use pearl_host::output;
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
    presets::find(Family::Paper, Domain::Office, Variant::Uniform)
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
    let flex = presets::find(Family::Paper, Domain::Office, Variant::Flexible)
        .expect("preset")
        .resolve(&[
            Override::from_set("episodes=200").expect("set"),
            Override::from_set("beta_mode=\"td\"").expect("set"),
        ])
        .expect("valid");
    let td = dir.join("flex_td");
    train(&flex, &td, 0, 2);

    let out = dir.join("results");
    let r = report::write_report(
        &[a.clone(), b.clone(), td.clone()],
        &out,
        "pearl report (test)",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.groups.len(), 2, "{:?}", r.groups);
    let md = fs::read_to_string(out.join("README.md")).expect("README.md");

    // The shards are one experiment of 2 trials.
    let row = md
        .lines()
        .find(|l| l.starts_with("| office | uniform | TD-to-V | 2 | 200 |"))
        .unwrap_or_else(|| panic!("no merged runs row in\n{md}"));
    assert!(row.contains("shard_a") && row.contains("shard_b"), "{row}");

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
        "| office | uniform | TD-to-V | 2 | 200 | {} | 3764.67 | > 345600.0 | > 345600.0 |",
        pm(&wall, 2)
    );
    assert!(md.contains(&wall_row), "no `{wall_row}` in\n{md}");
    assert!(md.contains("logical cores"), "{md}");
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
    assert!(line.ends_with(&format!("{}/2 |", reached(0.9))), "{line}");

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
    let r = report::write_report(std::slice::from_ref(&run), &out, "pearl report (test)")
        .unwrap_or_else(|e| panic!("{e}"));
    let md = fs::read_to_string(&r.markdown).expect("README.md");
    assert!(md.contains("No ablation runs"), "{md}");
    assert!(
        !out.join(format!("{}.png", report::ABLATION_FIGURE))
            .exists()
    );
    assert_png(&out.join(format!("{}.png", report::CURVES_FIGURE)), 20_000);
    assert!(r.missing.len() == 15, "{:?}", r.missing);
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn shards_with_different_configurations_are_refused() {
    let dir = scratch("mismatch");
    let (a, b) = (dir.join("a"), dir.join("b"));
    train(&office_uniform(&[]), &a, 0, 1);
    train(&office_uniform(&["alpha=0.2"]), &b, 1, 1);
    let e = report::write_report(&[a, b], &dir.join("out"), "test")
        .expect_err("different configurations in one group")
        .to_string();
    assert!(e.contains("alpha"), "{e}");
    let _ = fs::remove_dir_all(&dir);
}
