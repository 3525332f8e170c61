//! The resumable learning state through the `pearl` binary: `pearl export --kind checkpoint`
//! at a refinement boundary, then `pearl resume`, gives the same episodes, model and policy as
//! the uninterrupted trial; a checkpoint off a boundary is refused with a message.

use std::path::{Path, PathBuf};
use std::process::Command;

fn pearl(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_pearl"))
        .args(args)
        .output()
        .expect("run pearl")
}

fn scratch() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("resume-cli");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn checkpoint_and_resume_equal_the_uninterrupted_trial() {
    let dir = scratch();
    let full = dir.join("full");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let out = pearl(&[
        "train",
        "--domain",
        "office",
        "--variant",
        "uniform",
        "--preset",
        "reference",
        "--trials",
        "1",
        "--first-trial",
        "4",
        "--episodes",
        "400",
        "--out",
        &s(&full),
        "-q",
        "--no-plot",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let ckpt = dir.join("ckpt.bin");
    let out = pearl(&[
        "export",
        &s(&full),
        "--trial",
        "4",
        "--kind",
        "checkpoint",
        "--episode",
        "200",
        "--out",
        &s(&ckpt),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let resumed = dir.join("resumed");
    let out = pearl(&[
        "resume",
        &s(&full),
        "--checkpoint",
        &s(&ckpt),
        "--out",
        &s(&resumed),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let read = |p: PathBuf| std::fs::read_to_string(p).unwrap();
    let full_eps = read(full.join("trial_4/episodes.csv"));
    let resumed_eps = read(resumed.join("episodes.csv"));
    let tail: Vec<&str> = full_eps.lines().skip(201).collect();
    let again: Vec<&str> = resumed_eps.lines().skip(1).collect();
    assert_eq!(tail.len(), 200);
    assert_eq!(tail, again, "episodes 201..400 differ");
    for f in ["model.bin", "policy.bin"] {
        assert_eq!(
            std::fs::read(full.join("trial_4").join(f)).unwrap(),
            std::fs::read(resumed.join(f)).unwrap(),
            "{f} differs"
        );
    }
    // Off a boundary: refused, naming the rule.
    let out = pearl(&[
        "export",
        &s(&full),
        "--trial",
        "4",
        "--kind",
        "checkpoint",
        "--episode",
        "150",
        "--out",
        &s(&dir.join("bad.bin")),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("refinement boundary"));
}
