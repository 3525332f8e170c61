//! Records the commit of the source tree the `pearl` binary is built from (and whether tracked
//! files had changes) as `PEARL_GIT_COMMIT` / `PEARL_GIT_DIRTY`, so that a run's
//! `summary.json` names the code that produced it, not whatever the checkout holds when the run
//! starts. Outside a git checkout (a source tarball) both are left unset ("unknown").

use std::path::Path;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let s = String::from_utf8_lossy(&out.stdout).trim().to_string();
    Some(s)
}

fn main() {
    let manifest = std::env::var("CARGO_MANIFEST_DIR").unwrap_or_else(|_| ".".into());
    let root = Path::new(&manifest).join("..");
    // Rebuild when the commit or the tracked sources change.
    const SOURCES: [&str; 6] = [
        "pearl-core/src",
        "envs/src",
        "pearl-host/src",
        "pearl-host/presets",
        "Cargo.toml",
        "Cargo.lock",
    ];
    for dir in SOURCES {
        println!("cargo:rerun-if-changed={}", root.join(dir).display());
    }
    let root_s = root.display().to_string();
    let at = |args: &[&str]| {
        let mut a = vec!["-C", root_s.as_str()];
        a.extend_from_slice(args);
        git(&a)
    };
    let Some(commit) = at(&["rev-parse", "HEAD"]).filter(|c| !c.is_empty()) else {
        return;
    };
    for d in [
        at(&["rev-parse", "--absolute-git-dir"]),
        at(&["rev-parse", "--path-format=absolute", "--git-common-dir"]),
    ]
    .into_iter()
    .flatten()
    {
        let d = Path::new(&d);
        for f in ["HEAD", "index", "packed-refs", "refs"] {
            println!("cargo:rerun-if-changed={}", d.join(f).display());
        }
    }
    // Dirty = tracked changes in what the binary is built from (not, say, the README).
    let mut status = vec!["status", "--porcelain", "--untracked-files=no", "--"];
    status.extend_from_slice(&SOURCES);
    let dirty = at(&status).map(|s| !s.is_empty());
    println!("cargo:rustc-env=PEARL_GIT_COMMIT={commit}");
    if let Some(d) = dirty {
        println!("cargo:rustc-env=PEARL_GIT_DIRTY={d}");
    }
}
