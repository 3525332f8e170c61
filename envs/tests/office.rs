//! Office against the Python reference (fixtures from AAIR-lab/PEARL `7c242fc`, see
//! `tests/fixtures/README-office-transport.md`) and the rules of docs/domains.md §1, §6–§8.

mod common;
use common::{num, rows};

use pearl_core::env::{Env, StartError};
use pearl_core::rng::Pcg32;
use pearl_core::space::Action;
use pearl_envs::office::{self, Office, OfficeConfig};

const ROUTE: &str = include_str!("fixtures/office_route.csv");
const COLLISIONS: &str = include_str!("fixtures/office_collisions.csv");

fn no_slip() -> Office {
    Office::new(OfficeConfig {
        slip_prob: 0.0,
        ..OfficeConfig::default()
    })
}

#[test]
fn hand_route_matches_the_reference_step_by_step() {
    let mut env = no_slip();
    let mut rng = Pcg32::new(7, 0);
    let obs = env.reset(&mut rng);
    assert_eq!(&obs[..], &[0.05, 0.05, 0.0, 0.0]);
    let mut ret = 0.0;
    let table = rows(ROUTE);
    assert_eq!(table.len(), 52);
    for r in &table {
        let t: u32 = r[0].parse().unwrap();
        let action = Action::with1(r[1].parse().unwrap(), num(r[2]));
        let step = env.step(&action, &mut rng);
        let want = [num(r[3]), num(r[4]), num(r[5]), num(r[6])];
        // bit-for-bit: the port does the reference's additions in the same order
        assert_eq!(&step.obs[..], &want[..], "state after step {t}");
        assert_eq!(step.reward, num(r[7]), "reward of step {t}");
        let success = r[9] == "1";
        assert_eq!(step.info.success, success, "step {t}");
        assert_eq!(step.terminated, success, "step {t}");
        assert_eq!(step.done(), r[8] == "1", "step {t}");
        assert!(!step.truncated);
        ret += step.reward;
    }
    // docs/domains.md §7: coffee at step 17 at (0.15, 0.75), mail at step 31 at (0.5, 0.6),
    // success at step 52 at (0.90, 0.95), return 950
    assert_eq!(table[16][5], "1");
    assert_eq!(table[15][5], "0");
    assert_eq!(table[30][6], "1");
    assert_eq!(table[29][6], "0");
    assert_eq!(env.steps(), 52);
    let p = env.position();
    assert!(
        (p[0] - 0.90).abs() < 1e-9 && (p[1] - 0.95).abs() < 1e-9,
        "{p:?}"
    );
    assert_eq!(ret, 950.0);
}

#[test]
fn move_verdicts_match_the_reference() {
    let table = rows(COLLISIONS);
    assert_eq!(table.len(), 2000);
    let mut env = no_slip();
    let mut rng = Pcg32::new(1, 1);
    let (mut rejected, mut through_env) = (0, 0);
    for r in &table {
        let from = [num(r[0]), num(r[1])];
        let label: u8 = r[2].parse().unwrap();
        let d = num(r[3]);
        let want = r[4] == "1";
        let to = if label < 2 {
            [from[0] + d, from[1]]
        } else {
            [from[0], from[1] + d]
        };
        assert_eq!(office::move_rejected(from, to), want, "{r:?}");
        rejected += usize::from(want);
        // the same move through the environment, from every start it accepts
        if env
            .reset_from(&[from[0], from[1], 0.0, 0.0], &mut rng)
            .is_ok()
        {
            let step = env.step(&Action::with1(label, d), &mut rng);
            assert_eq!(step.reward == -2.0, want, "{r:?}");
            let expect = if want { from } else { to };
            assert_eq!(&step.obs[..2], &expect[..], "{r:?}");
            through_env += 1;
        }
    }
    // both verdicts are well represented, and most rows also ran through the env
    assert!((300..1700).contains(&rejected), "{rejected}");
    assert!(through_env > 1600, "{through_env}"); // 1716 of the 2000 starts are valid
}

#[test]
fn touching_a_wall_boundary_rejects() {
    // wall [0.2, 0.45] × [0.32, 0.33]: ending exactly on its edge is a collision
    assert!(office::move_rejected([0.25, 0.30], [0.25, 0.32]));
    assert!(!office::move_rejected([0.25, 0.30], [0.25, 0.3199]));
    // sliding along an edge touches it
    assert!(office::move_rejected([0.2, 0.33], [0.25, 0.33]));
    // the border strips, and the square's open upper edge
    assert!(office::move_rejected([0.05, 0.05], [0.0, 0.05]));
    assert!(office::move_rejected([0.05, 0.05], [0.05, 0.01]));
    assert!(!office::move_rejected([0.05, 0.05], [0.05, 0.0101]));
    assert!(office::move_rejected([0.5, 0.98], [0.5, 1.0]));
}

#[test]
fn every_door_is_passable_and_its_edges_are_not() {
    // (fixed coordinate of the wall line's near side, far side, door interval)
    let lines = [0.32, 0.66];
    let doors_a = [(0.1, 0.2), (0.45, 0.55), (0.8, 0.9)]; // line s1 = 0.32 and both s0 lines
    let doors_b = [(0.1, 0.2), (0.44, 0.55), (0.8, 0.9)]; // line s1 = 0.66
    for (k, &w) in lines.iter().enumerate() {
        let doors_s1 = if k == 0 { doors_a } else { doors_b };
        for &(lo, hi) in &doors_s1 {
            for s0 in [lo + 1e-3, (lo + hi) / 2.0, hi - 1e-3] {
                // crossing the wall line s1 ∈ [w, w+0.01] with one 0.05 move
                assert!(
                    !office::move_rejected([s0, w - 0.02], [s0, w + 0.03]),
                    "{s0} {w}"
                );
            }
            assert!(
                office::move_rejected([lo, w - 0.02], [lo, w + 0.03]),
                "{lo} {w}"
            );
            assert!(
                office::move_rejected([hi, w - 0.02], [hi, w + 0.03]),
                "{hi} {w}"
            );
        }
        // the vertical wall lines at s0 = 0.32 and 0.66 all have doors at s1 (0.1,0.2),
        // (0.45,0.55), (0.8,0.9)
        for &(lo, hi) in &doors_a {
            let mid = (lo + hi) / 2.0;
            assert!(!office::move_rejected([w - 0.02, mid], [w + 0.03, mid]));
            assert!(office::move_rejected([w - 0.02, lo], [w + 0.03, lo]));
        }
    }
}

#[test]
fn the_second_row_door_starts_at_0_44() {
    // at s0 = 0.445 the lower wall row (s1 ∈ [0.66, 0.67]) has a door, the upper one not
    assert!(!office::move_rejected([0.445, 0.64], [0.445, 0.69]));
    assert!(office::move_rejected([0.445, 0.30], [0.445, 0.35]));
    assert!(office::move_rejected([0.44, 0.64], [0.44, 0.69]));
    assert!(!office::move_rejected([0.4401, 0.64], [0.4401, 0.69]));
}

#[test]
fn reset_and_reset_from() {
    let mut env = Office::default();
    let mut rng = Pcg32::new(3, 3);
    assert_eq!(
        env.reset_from(&[0.5, 0.5, 0.0], &mut rng),
        Err(StartError::WrongLength {
            expected: 4,
            got: 3
        })
    );
    assert_eq!(
        env.reset_from(&[f64::NAN, 0.5, 0.0, 0.0], &mut rng),
        Err(StartError::OutOfBounds(0))
    );
    assert_eq!(
        env.reset_from(&[0.5, 1.0, 0.0, 0.0], &mut rng),
        Err(StartError::OutOfBounds(1))
    );
    assert_eq!(
        env.reset_from(&[0.5, 0.5, 0.5, 0.0], &mut rng),
        Err(StartError::OutOfBounds(2))
    );
    assert_eq!(
        env.reset_from(&[0.5, 0.5, 0.0, 2.0], &mut rng),
        Err(StartError::OutOfBounds(3))
    );
    assert_eq!(
        env.reset_from(&[0.325, 0.3, 0.0, 0.0], &mut rng),
        Err(StartError::Blocked)
    );
    // a failed reset_from leaves the environment as it was
    env.step(&Action::with1(1, 0.05), &mut rng);
    let before = (env.position(), env.steps());
    assert!(env.reset_from(&[0.325, 0.3, 0.0, 0.0], &mut rng).is_err());
    assert_eq!((env.position(), env.steps()), before);
    // on a wall's boundary is accepted (not strictly inside)
    assert!(env.reset_from(&[0.32, 0.3, 0.0, 0.0], &mut rng).is_ok());
    let obs = env.reset_from(&[0.9, 0.95, 1.0, 1.0], &mut rng).unwrap();
    assert_eq!(&obs[..], &[0.9, 0.95, 1.0, 1.0]);
    assert_eq!(env.steps(), 0);
    // with both items next to the office, one accepted move delivers
    let mut e2 = no_slip();
    e2.reset_from(&[0.9, 0.95, 1.0, 1.0], &mut rng).unwrap();
    let step = e2.step(&Action::with1(1, 0.01), &mut rng);
    assert!(step.terminated && step.info.success && step.reward == 1000.0);
    let obs = env.reset(&mut rng);
    assert_eq!(&obs[..], &[0.05, 0.05, 0.0, 0.0]);
}

#[test]
fn horizon_truncates_on_step_400() {
    let mut env = Office::default();
    let mut rng = Pcg32::new(11, 0);
    env.reset(&mut rng);
    let mut ret = 0.0;
    for t in 1..=400 {
        // up(−0.05) from (0.05, 0.05) ends on the border strip, and so does its slip
        // (s1 0.05 − 0.05 = 0): every step is rejected
        let step = env.step(&Action::with1(0, -0.05), &mut rng);
        assert_eq!(step.reward, -2.0);
        assert_eq!(step.truncated, t == 400, "step {t}");
        assert!(!step.terminated);
        ret += step.reward;
    }
    assert_eq!(ret, -800.0);
}

#[test]
fn parameters_are_clipped_and_unknown_labels_are_rejected_no_ops() {
    let mut env = no_slip();
    let mut rng = Pcg32::new(5, 5);
    env.reset_from(&[0.45, 0.45, 0.0, 0.0], &mut rng).unwrap();
    let step = env.step(&Action::with1(1, 0.2), &mut rng);
    assert_eq!(&step.obs[..2], &[0.45 + 0.05, 0.45]);
    // up with a positive d is clipped to 0: an accepted zero move
    let step = env.step(&Action::with1(0, 0.03), &mut rng);
    assert_eq!(step.reward, -1.0);
    assert_eq!(&step.obs[..2], &[0.45 + 0.05, 0.45]);
    let steps = env.steps();
    let snapshot = rng.clone();
    let step = env.step(&Action::with1(9, 0.01), &mut rng);
    assert_eq!(step.reward, -2.0);
    assert_eq!(&step.obs[..2], &[0.45 + 0.05, 0.45]);
    assert_eq!(env.steps(), steps + 1);
    assert_eq!(rng, snapshot, "an unknown label draws nothing");
    assert_eq!(office::action_name(2), "left");
    assert_eq!(office::action_name(9), "unknown");
}

#[test]
fn draw_order_is_slip_test_then_perpendicular_choice() {
    for (p, slips) in [(0.0, false), (1.0, true)] {
        let mut env = Office::new(OfficeConfig {
            slip_prob: p,
            ..OfficeConfig::default()
        });
        let mut rng = Pcg32::new(21, 4);
        let mut mirror = rng.clone();
        env.reset_from(&[0.45, 0.45, 0.0, 0.0], &mut rng).unwrap();
        let step = env.step(&Action::with1(1, 0.01), &mut rng);
        assert!(mirror.bernoulli(p) == slips);
        if slips {
            mirror.below(2);
            // the same signed d on the other axis
            assert_eq!(&step.obs[..2], &[0.45, 0.45 + 0.01]);
        } else {
            assert_eq!(&step.obs[..2], &[0.45 + 0.01, 0.45]);
        }
        assert_eq!(rng, mirror);
    }
}

#[test]
fn about_ten_percent_of_moves_slip() {
    let mut env = Office::default();
    let mut rng = Pcg32::from_seed_stream(2026, 9);
    let n = 10_000;
    let mut slipped = 0;
    for i in 0..n {
        env.reset_from(&[0.45, 0.45, 0.0, 0.0], &mut rng).unwrap();
        // alternate the four labels; d keeps each label's sign
        let (label, d) = [(0, -0.01), (1, 0.01), (2, -0.01), (3, 0.01)][i % 4];
        let step = env.step(&Action::with1(label, d), &mut rng);
        let p = [step.obs[0], step.obs[1]];
        let along_s0 = p == [0.45 + d, 0.45];
        let along_s1 = p == [0.45, 0.45 + d];
        assert!(along_s0 ^ along_s1, "moved by d on exactly one axis: {p:?}");
        let intended_s0 = label < 2;
        if along_s0 != intended_s0 {
            slipped += 1;
        }
    }
    // binomial(10000, 0.1): mean 1000, sd 30; ±4 sd
    assert!((880..=1120).contains(&slipped), "{slipped}");
}

fn trajectory(env_seed: u64, action_seed: u64) -> Vec<(Vec<f64>, f64, bool)> {
    let mut env = Office::default();
    let mut rng = Pcg32::from_seed_stream(env_seed, 3);
    let mut actions = Pcg32::new(action_seed, 99);
    env.reset(&mut rng);
    let mut out = Vec::new();
    for _ in 0..400 {
        let label = actions.below(4) as u8;
        let d = actions.uniform(0.0, 0.05) * if label.is_multiple_of(2) { -1.0 } else { 1.0 };
        let s = env.step(&Action::with1(label, d), &mut rng);
        out.push((s.obs.to_vec(), s.reward, s.done()));
    }
    out
}

#[test]
fn same_seed_same_trajectory() {
    let a = trajectory(1, 5);
    assert_eq!(a, trajectory(1, 5));
    assert_ne!(
        a,
        trajectory(2, 5),
        "a different env seed changes the slips"
    );
    assert!(a[399].2, "the horizon ends the episode");
}

#[test]
fn passes_the_environment_checker() {
    let mut env = Office::default();
    let report = pearl_envs::check::check_env(&mut env, 17, 5_000, true).unwrap();
    assert_eq!(report.steps, 5_000);
    assert!(report.truncated >= 10, "{report:?}");
    let mut quiet = no_slip();
    pearl_envs::check::check_env(&mut quiet, 17, 2_000, false).unwrap();
}
