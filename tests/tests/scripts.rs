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
