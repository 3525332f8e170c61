//! The `pearl` binary: `pearl train` with no preset flag runs the `reference` family, the old
//! family name `paper` is refused with its new name, `pearl report` without `--out` writes
//! nothing, and `pearl compact` + `pearl report` on the copy give the report of the runs.

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use pearl_host::config::{Domain, Override, Variant};
use pearl_host::output;
use pearl_host::presets::{self, Family};

const TINY: [&str; 10] = [
    "--set",
    "eval_every=10",
    "--set",
    "eval_episodes=5",
    "--set",
    "n_refine=10",
    "--episodes",
    "30",
    "--trials",
    "2",
];

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("report-cli-{name}"));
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

/// Every file under `dir`, relative, sorted.
fn tree(dir: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, d: &Path, out: &mut Vec<PathBuf>) {
        for e in fs::read_dir(d).expect("list").flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.push(p.strip_prefix(root).expect("inside").to_path_buf());
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

fn train(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let o = out.to_string_lossy().into_owned();
    let mut args = vec![
        "train",
        "--out",
        &o,
        "--no-plot",
        "--quiet",
        "--threads",
        "2",
    ];
    args.extend_from_slice(&TINY);
    args.extend_from_slice(extra);
    ok(&pearl(&args, dir));
    out
}

#[test]
fn train_defaults_to_the_reference_family() {
    let dir = scratch("default");
    let run = train(&dir, "run", &[]);
    let cfg = output::read_config(&run).expect("config.toml");
    let overrides: Vec<Override> = [
        "eval_every=10",
        "eval_episodes=5",
        "n_refine=10",
        "episodes=30",
    ]
    .iter()
    .map(|s| Override::from_set(s).expect("set"))
    .collect();
    let want = presets::find(Family::Reference, Domain::Office, Variant::Flexible)
        .expect("preset")
        .resolve(&overrides)
        .expect("valid");
    assert_eq!(cfg, want, "{:?}", cfg.diff(&want));
    // ... and not the paper's tables (they differ, e.g. in k_cap).
    let tables = presets::find(Family::PaperTables, Domain::Office, Variant::Flexible)
        .expect("preset")
        .resolve(&overrides)
        .expect("valid");
    assert!(cfg.diff(&tables).contains(&"k_cap".to_string()));
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn the_old_family_name_names_the_new_one() {
    let dir = scratch("old-name");
    let o = pearl(&["train", "--preset", "paper", "--out", "x"], &dir);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("paper-tables"), "{e}");
    assert!(
        tree(&dir).is_empty() && !dir.join("x").exists(),
        "{:?}",
        tree(&dir)
    );
    let o = pearl(&["train", "--preset", "papers", "--out", "x"], &dir);
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && e.contains("reference"), "{e}");
    let run = train(&dir, "tables", &["--preset", "paper-tables"]);
    let cfg = output::read_config(&run).expect("config.toml");
    assert_eq!(cfg.k_cap, 2, "the paper's table 1");
    let _ = fs::remove_dir_all(&dir);
}

#[test]
fn report_without_out_writes_nothing_and_compact_reports_the_same() {
    let dir = scratch("no-out");
    let runs = dir.join("runs");
    fs::create_dir_all(&runs).expect("dir");
    let run = train(&runs, "office_flexible", &[]);
    let run_s = run.to_string_lossy().into_owned();
    let before = tree(&dir);
    // No --out: refused, nothing written, neither in the working directory nor the run.
    let cwd = dir.join("cwd");
    fs::create_dir_all(&cwd).expect("dir");
    let o = pearl(&["report", &run_s], &cwd);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--out"), "{e}");
    assert_eq!(tree(&dir), before);
    let o = pearl(&["compact", &run_s], &cwd);
    assert!(!o.status.success());
    assert_eq!(tree(&dir), before);
    // compact, then report from the copy and from the run: the same bytes.
    let data = dir.join("data").to_string_lossy().into_owned();
    ok(&pearl(&["compact", &run_s, "--out", &data], &cwd));
    let copy = dir
        .join("data/office_flexible")
        .to_string_lossy()
        .into_owned();
    let (a, b) = (dir.join("a"), dir.join("b"));
    ok(&pearl(
        &["report", &run_s, "--out", &a.to_string_lossy()],
        &cwd,
    ));
    ok(&pearl(
        &["report", &copy, "--out", &b.to_string_lossy()],
        &cwd,
    ));
    let files = tree(&a);
    assert!(files.contains(&PathBuf::from("README.md")), "{files:?}");
    assert_eq!(files, tree(&b));
    for f in files {
        assert_eq!(
            fs::read(a.join(&f)).ok(),
            fs::read(b.join(&f)).ok(),
            "{}",
            f.display()
        );
    }
    assert!(tree(&cwd).is_empty(), "{:?}", tree(&cwd));
    let _ = fs::remove_dir_all(&dir);
}
