//! `scripts/firmware.sh` (which `scripts/test.sh` runs): it installs the least that runs the
//! firmware tests (qemu-system-arm without recommended packages, never removing an installed
//! package), through sudo when not root, and keeps its build folders under `target/`.
//! Checked with its dry run, which prints what it would do and builds nothing.

use std::path::Path;
use std::process::Command;

fn dry_run(uid: Option<&str>) -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut cmd = Command::new("bash");
    cmd.arg(root.join("scripts/firmware.sh"))
        .env("FIRMWARE_DRY_RUN", "1")
        .env_remove("HOST_TARGET_DIR");
    if let Some(uid) = uid {
        cmd.env("FIRMWARE_UID", uid);
    }
    let out = cmd.output().expect("bash");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8")
}

#[test]
fn firmware_script_installs_the_least_and_builds_under_target() {
    for uid in [Some("0"), Some("1000"), None] {
        let out = dry_run(uid);
        let install = out
            .lines()
            .find_map(|l| l.strip_prefix("install: "))
            .unwrap_or_else(|| panic!("no install line: {out}"));
        assert!(
            install.contains("apt-get install")
                && install.contains("--no-install-recommends")
                && install.contains("--no-remove")
                && install.ends_with("qemu-system-arm"),
            "{install}"
        );
        if uid == Some("1000") {
            assert!(
                install.contains("sudo"),
                "not root: sudo, or the command to run: {install}"
            );
        }
        if uid == Some("0") {
            assert!(
                install.starts_with("apt-get"),
                "root needs no sudo: {install}"
            );
        }
        for line in out.lines().filter(|l| l.contains("build")) {
            let dir = line.split_once(": ").map_or("", |(_, d)| d);
            assert!(
                dir.contains("/target/firmware"),
                "build folder outside target/: {line}"
            );
        }
    }
}

/// `scripts/slurm/grid.sh --dry-run`: one array per setting, shards of `SHARD` trials each
/// given `--first-trial`-style shard arguments, a merge job after each array, and one report
/// job after all merges; the baseline is one more setting of the reference family.
#[test]
fn slurm_grid_dry_run_lists_one_array_and_merge_per_setting() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = Command::new("bash")
        .arg(root.join("scripts/slurm/grid.sh"))
        .arg("--dry-run")
        .env("TRIALS", "5")
        .env("SHARD", "2")
        .env("DOMAINS", "soccer")
        .env("METHODS", "pearl mpdqn")
        .env("FAMILIES", "reference")
        .env("RUNS", "/tmp/pearl-grid-dry-run")
        .env("PEARL", "/nonexistent/pearl")
        .output()
        .expect("bash");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).expect("utf-8");
    let arrays: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("job=$(sbatch"))
        .collect();
    let merges = text
        .lines()
        .filter(|l| l.starts_with("merge=$(sbatch"))
        .count();
    // soccer uniform, flexible, flexible_td, flexible_v, mpdqn.
    assert_eq!((arrays.len(), merges), (5, 5), "{text}");
    // 5 trials in shards of 2: 3 tasks.
    assert!(arrays.iter().all(|l| l.contains("--array=0-2 ")), "{text}");
    assert!(
        arrays
            .iter()
            .any(|l| l.contains("task.sh train") && l.contains("--algo mpdqn")),
        "{text}"
    );
    let reports: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("sbatch") && l.contains("task.sh report"))
        .collect();
    assert_eq!(reports.len(), 1, "{text}");
    assert!(
        reports[0].contains("--dependency=afterok${after_reference}"),
        "{text}"
    );
    assert!(
        text.trim_end()
            .ends_with("# 5 settings: 15 array tasks, 5 merge jobs, 1 report job(s); 25 trials"),
        "{text}"
    );
}
