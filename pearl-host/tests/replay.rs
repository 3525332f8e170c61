//! Golden tests of `pearl replay` itself (the binary, not only the library): the reference runs
//! of the four domains, taken from the fixtures that `envs/tests/fixtures/` holds (each fixture
//! names the reference commit and how it was produced), replayed through the CLI and compared
//! value by value. The CLI prints 9 significant digits, so values are compared to a relative
//! 1e-8 (absolute 1e-8 near zero).

use std::path::{Path, PathBuf};
use std::process::Command;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../envs/tests/fixtures")
}

/// Fixture rows (comment lines dropped) as (header, rows of fields).
fn read_fixture(name: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(fixtures().join(name)).expect("fixture");
    let mut lines = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let header = lines
        .next()
        .expect("header")
        .split(',')
        .map(String::from)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

struct Replay {
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

fn replay(domain: &str, actions: &str, extra: &[&str]) -> Replay {
    let dir = std::env::temp_dir().join(format!("pearl-replay-{}-{domain}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join(format!("{}.csv", extra.join("_").replace(['-', ','], "")));
    std::fs::write(&file, actions).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_pearl"))
        .args(["replay", "--domain", domain, "--actions"])
        .arg(&file)
        .args(extra)
        .output()
        .expect("run pearl");
    assert!(
        out.status.success(),
        "pearl replay failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|v| v.parse::<f64>().expect("a number"))
                .collect()
        })
        .collect();
    Replay { header, rows }
}

fn close(got: f64, want: f64, what: &str) {
    let tol = 1e-8 * want.abs().max(1.0);
    assert!((got - want).abs() <= tol, "{what}: got {got}, want {want}");
}

#[test]
fn office_hand_route_through_the_cli() {
    let (h, rows) = read_fixture("office_route.csv");
    let mut actions = String::from("label,p0,p1\n");
    for r in &rows {
        actions.push_str(&format!(
            "{},{},\n",
            r[col(&h, "label")],
            r[col(&h, "param")]
        ));
    }
    let out = replay("office", &actions, &["--no-noise"]);
    assert_eq!(
        out.header,
        [
            "t",
            "o0",
            "o1",
            "o2",
            "o3",
            "reward",
            "terminated",
            "success"
        ]
    );
    assert_eq!(out.rows[0], [0.0, 0.05, 0.05, 0.0, 0.0, 0.0, 0.0, 0.0]);
    assert_eq!(
        out.rows.len(),
        rows.len() + 1,
        "one row per action until the goal"
    );
    for (r, got) in rows.iter().zip(&out.rows[1..]) {
        let step = r[col(&h, "step")].as_str();
        for (name, j) in [
            ("s0", 1),
            ("s1", 2),
            ("has_coffee", 3),
            ("has_mail", 4),
            ("reward", 5),
        ] {
            close(
                got[j],
                r[col(&h, name)].parse().unwrap(),
                &format!("step {step} {name}"),
            );
        }
        assert_eq!(
            got[7],
            r[col(&h, "success")].parse::<f64>().unwrap(),
            "step {step} success"
        );
    }
    let last = out.rows.last().unwrap();
    assert_eq!(
        (last[0], last[5], last[6], last[7]),
        (52.0, 1000.0, 1.0, 1.0)
    );
    let ret: f64 = out.rows[1..].iter().map(|r| r[5]).sum();
    assert_eq!(ret, 950.0);
}

#[test]
fn pinball_section7_trace_through_the_cli() {
    let (h, rows) = read_fixture("pinball_reference_section7.csv");
    let rows: Vec<_> = rows.into_iter().filter(|r| r[0] == "0").collect();
    let mut actions = String::from("label,p0,p1\n");
    for r in rows.iter().skip(1) {
        actions.push_str(&format!(
            "{},{},\n",
            r[col(&h, "label")],
            r[col(&h, "param")]
        ));
    }
    let out = replay("pinball", &actions, &[]);
    assert_eq!(out.rows.len(), rows.len());
    assert_eq!(out.rows.len(), 65);
    for (r, got) in rows.iter().zip(&out.rows) {
        let t = r[col(&h, "t")].as_str();
        for (name, j) in [("x", 1), ("y", 2), ("xdot", 3), ("ydot", 4), ("reward", 5)] {
            close(
                got[j],
                r[col(&h, name)].parse().unwrap(),
                &format!("t {t} {name}"),
            );
        }
    }
    let ret: f64 = out.rows[1..].iter().map(|r| r[5]).sum();
    assert_eq!(ret, -200.0);
}

#[test]
fn transport_steps_through_the_cli() {
    // docs/domains.md §7: fly(1) not near an airport, down×3, right(0.04) rejected, fly(1.7).
    let actions = "label,p0,p1\n4,1,\n1,0.05,\n1,0.05,\n1,0.05,\n3,0.04,\n4,1.7,\n";
    let out = replay("transport", actions, &["--no-noise", "--seed", "3"]);
    let rewards: Vec<f64> = out.rows[1..].iter().map(|r| r[5]).collect();
    assert_eq!(rewards, [-1.0, -1.0, -1.0, -1.0, -2.0, -1.0]);
    close(out.rows[4][1], 0.35, "s0 after down×3");
    close(out.rows[4][2], 0.7, "s1 after down×3");
    assert_eq!(
        out.rows[5][1..5],
        out.rows[4][1..5],
        "the rejected move stays put"
    );
    let landed = &out.rows[6];
    assert_eq!(landed[4], 1.0, "in city 1");
    let airports = envs::transport::airports(1);
    assert!(
        airports
            .iter()
            .any(|a| (a[0] - landed[1]).abs() < 1e-9 && (a[1] - landed[2]).abs() < 1e-9),
        "landed at {:?}, not an airport of city 1",
        &landed[1..3]
    );
}

#[test]
fn soccer_noise_free_cases_through_the_cli() {
    let (ch, cases) = read_fixture("soccer_cases.csv");
    let (h, rows) = read_fixture("soccer_trace.csv");
    let mut checked = 0;
    for case in &cases {
        let name = &case[col(&ch, "case")];
        let quiet_pearl_upstream = case[col(&ch, "variant")] == "pearl"
            && case[col(&ch, "noise")] == "0"
            && case[col(&ch, "kick_to")] == "upstream"
            && !case[col(&ch, "y0")].is_empty();
        if !quiet_pearl_upstream {
            continue;
        }
        let y0 = case[col(&ch, "y0")].clone();
        let mine: Vec<_> = rows
            .iter()
            .filter(|r| &r[0] == name && r[1] != "tick")
            .collect();
        let steps: Vec<_> = mine.iter().filter(|r| r[1] == "step").collect();
        let mut actions = String::from("label,p0,p1\n");
        for r in &steps {
            actions.push_str(&format!(
                "{},{},{}\n",
                r[col(&h, "label")],
                r[col(&h, "p0")],
                r[col(&h, "p1")]
            ));
        }
        let start = format!("--start={y0}");
        // The reference's agents give kick targets beyond the pitch; the domain clips them.
        let out = replay("soccer", &actions, &["--no-noise", "--clip", &start]);
        assert_eq!(out.rows.len(), mine.len(), "{name}: rows");
        let v0 = col(&h, "v0");
        for (k, (r, got)) in mine.iter().zip(&out.rows).enumerate() {
            for j in 0..17 {
                close(
                    got[1 + j],
                    r[v0 + j].parse().unwrap(),
                    &format!("{name} row {k} o{j}"),
                );
            }
            if r[1] == "step" {
                close(
                    got[18],
                    r[col(&h, "reward")].parse().unwrap(),
                    &format!("{name} reward"),
                );
                assert_eq!(
                    got[20],
                    r[col(&h, "success")].parse::<f64>().unwrap(),
                    "{name}"
                );
            }
        }
        checked += 1;
    }
    assert!(checked >= 6, "the six §7 cases at least, checked {checked}");
}

#[test]
fn bad_action_file_names_the_line() {
    let dir = std::env::temp_dir().join(format!("pearl-replay-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.csv");
    std::fs::write(&file, "label,p0,p1\n0,-0.01,\n7,0.1,\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_pearl"))
        .args(["replay", "--domain", "office", "--actions"])
        .arg(&file)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 3") && err.contains("label 7"), "{err}");
    std::fs::write(&file, "label,p0,p1\n0,-0.01,\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_pearl"))
        .args([
            "replay",
            "--domain",
            "office",
            "--start",
            "0.5,2",
            "--actions",
        ])
        .arg(&file)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--start"), "{err}");
}

#[test]
fn out_of_range_missing_and_extra_parameters_are_refused_before_any_step() {
    let dir = std::env::temp_dir().join(format!("pearl-replay-range-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let run = |name: &str, text: &str, extra: &[&str]| {
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        Command::new(env!("CARGO_BIN_EXE_pearl"))
            .args(["replay", "--domain", "office", "--actions"])
            .arg(&file)
            .args(extra)
            .output()
            .unwrap()
    };
    // Office's label 0 takes d in [-0.05, 0]: 0.1 is out of range.
    let out = run("range.csv", "label,p0,p1\n1,0.05,\n0,0.1,\n", &[]);
    assert!(!out.status.success());
    assert!(out.stdout.is_empty(), "no trajectory is printed");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("range.csv: line 3: p0 = 0.1 is outside [-0.05, 0]") && err.contains("--clip"),
        "{err}"
    );
    // With --clip it runs, and says how many were clipped.
    let out = run("range.csv", "label,p0,p1\n1,0.05,\n0,0.1,\n", &["--clip"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).lines().count(),
        1 + 1 + 2
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("1 parameter(s)") && err.contains("clipped"),
        "{err}"
    );
    // A missing parameter and one too many.
    let out = run("missing.csv", "label,p0,p1\n1,,\n", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("line 2") && err.contains("p0 is missing"),
        "{err}"
    );
    let out = run("extra.csv", "label,p0,p1\n1,0.01,0.02\n", &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("takes 1 parameter(s), but p1 is given"),
        "{err}"
    );
}

#[test]
fn replay_help_shows_the_action_file_format() {
    let out = Command::new(env!("CARGO_BIN_EXE_pearl"))
        .args(["replay", "--help"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for text in [
        "label,p0,p1",
        "p1 left empty",
        "office",
        "soccer",
        "kick-to",
        "--clip",
    ] {
        assert!(help.contains(text), "`{text}` missing from:\n{help}");
    }
}
