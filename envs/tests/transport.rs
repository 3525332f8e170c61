//! Multi-city Transport against the Python reference (fixtures from AAIR-lab/PEARL `7c242fc`,
//! see `tests/fixtures/README-office-transport.md`) and the facts of docs/domains.md §3, §6–§8.

mod common;
use common::{num, rows};

use std::collections::VecDeque;

use pearl_core::env::{Env, StartError};
use pearl_core::rng::Pcg32;
use pearl_core::space::Action;
use pearl_envs::geom::{self, Buffer, Rect};
use pearl_envs::transport::{self, Transport, TransportConfig};

const ROUTE: &str = include_str!("fixtures/transport_route.csv");
const COLLISIONS: &str = include_str!("fixtures/transport_collisions.csv");
const BUFFER: &str = include_str!("fixtures/transport_buffer.csv");

fn no_slip() -> Transport {
    Transport::new(TransportConfig {
        slip_prob: 0.0,
        ..TransportConfig::default()
    })
}

#[test]
fn buffer_vertices_are_shapely_s_bit_for_bit() {
    let table = rows(BUFFER);
    assert_eq!(table.len(), geom::BUFFER_VERTICES);
    let b = Buffer::new(transport::RADIUS);
    for (i, r) in table.iter().enumerate() {
        assert_eq!(
            b.vertex([0.35, 0.74], i),
            [num(r[0]), num(r[1])],
            "vertex {i}"
        );
    }
}

/// The next position of a move as the reference computes it (label 4: zero length).
fn next_of(from: [f64; 2], label: u8, d: f64) -> [f64; 2] {
    match label {
        0 | 1 => [from[0] + d, from[1]],
        2 | 3 => [from[0], from[1] + d],
        _ => from,
    }
}

/// The verdict with an exact disc instead of the 64-gon (for counting where they differ).
fn exact_disc_rejected(city: u8, from: [f64; 2], to: [f64; 2]) -> bool {
    let dist = |w: &Rect| {
        let dx = (w.x0 - to[0]).max(0.0).max(to[0] - w.x1);
        let dy = (w.y0 - to[1]).max(0.0).max(to[1] - w.y1);
        dx.hypot(dy)
    };
    !geom::in_unit_square(to)
        || transport::walls(city)
            .iter()
            .any(|w| dist(w) <= transport::RADIUS || w.intersects_segment(from, to))
}

#[test]
fn move_verdicts_match_the_reference() {
    let env = no_slip();
    let table = rows(COLLISIONS);
    assert_eq!(table.len(), 4500);
    let (mut rejected, mut disc_differs) = (0, 0);
    for r in &table {
        let city: u8 = r[0].parse().unwrap();
        let from = [num(r[1]), num(r[2])];
        let to = next_of(from, r[3].parse().unwrap(), num(r[4]));
        let want = r[5] == "1";
        assert_eq!(env.move_rejected(city, from, to), want, "{r:?}");
        rejected += usize::from(want);
        disc_differs += usize::from(exact_disc_rejected(city, from, to) != want);
    }
    assert!((500..4200).contains(&rejected), "{rejected}");
    // the fixture does probe the sliver where an exact disc would answer differently
    assert!(disc_differs > 10, "{disc_differs}");
    eprintln!("rejected {rejected} of 4500; an exact disc would differ on {disc_differs}");
}

#[test]
fn moves_through_the_env_match_the_reference() {
    let mut env = no_slip();
    let mut rng = Pcg32::new(2, 2);
    let mut ran = 0;
    for r in rows(COLLISIONS) {
        let city: f64 = num(r[0]);
        let from = [num(r[1]), num(r[2])];
        let label: u8 = r[3].parse().unwrap();
        if label == transport::FLY
            || env
                .reset_from(&[from[0], from[1], 0.0, city], &mut rng)
                .is_err()
        {
            continue;
        }
        let d = num(r[4]);
        let want = r[5] == "1";
        let step = env.step(&Action::with1(label, d), &mut rng);
        assert_eq!(step.reward == -2.0, want, "{r:?}");
        let expect = if want { from } else { next_of(from, label, d) };
        assert_eq!(&step.obs[..2], &expect[..], "{r:?}");
        ran += 1;
    }
    assert!(ran > 800, "{ran}"); // 1000 of the 3000 move rows start outside every block
}

/// Replays the route fixture with an environment seeded by `seed`; `Ok` if every step matches,
/// `Err` at the first landing that differs from the scripted one (after checking that it is
/// one of the destination's airports).
fn replay(seed: u64) -> Result<f64, ()> {
    let mut env = no_slip();
    let mut rng = Pcg32::from_seed_stream(seed, 5);
    env.reset(&mut rng);
    let mut ret = 0.0;
    for r in rows(ROUTE) {
        let t: u32 = r[0].parse().unwrap();
        let label: u8 = r[1].parse().unwrap();
        let step = env.step(&Action::with1(label, num(r[2])), &mut rng);
        let want = [num(r[3]), num(r[4]), num(r[5]), num(r[6])];
        if label == transport::FLY && step.obs[3] != 0.0 && step.obs[..] != want[..] {
            let city = step.obs[3] as u8;
            assert_eq!(step.obs[3], want[3], "fly destination at step {t}");
            assert!(
                transport::airports(city)
                    .iter()
                    .any(|a| a[..] == step.obs[..2]),
                "landed off an airport at step {t}: {:?}",
                step.obs
            );
            assert_eq!(step.reward, -1.0);
            return Err(());
        }
        assert_eq!(&step.obs[..], &want[..], "state after step {t}");
        assert_eq!(step.reward, num(r[7]), "reward of step {t}");
        assert_eq!(step.info.success, r[9] == "1", "step {t}");
        assert_eq!(step.terminated, r[9] == "1", "step {t}");
        assert_eq!(step.done(), r[8] == "1", "step {t}");
        ret += step.reward;
    }
    Ok(ret)
}

#[test]
fn reference_run_and_intended_plan() {
    // the two scripted landings (1/3 each) happen for some seed; every other seed is checked
    // up to its first different landing
    let mut found = None;
    for seed in 0..300 {
        if let Ok(ret) = replay(seed) {
            found = Some((seed, ret));
            break;
        }
    }
    let (seed, ret) = found.expect("some seed lands like the script");
    // docs/domains.md §6: 10000 − 17 moves and flies − 2·1 rejection (the pickup pays 0)
    assert_eq!(ret, 10_000.0 - 17.0 - 2.0, "seed {seed}");
}

#[test]
fn section_7_steps() {
    let mut seen = [false; 3];
    for seed in 0..60 {
        let mut env = no_slip();
        let mut rng = Pcg32::from_seed_stream(seed, 1);
        env.reset(&mut rng);
        // fly(1) away from an airport: a zero-length move, −1, nothing changes
        let s = env.step(&Action::with1(4, 1.0), &mut rng);
        assert_eq!((&s.obs[..], s.reward), (&[0.2, 0.7, 0.0, 0.0][..], -1.0));
        for _ in 0..3 {
            assert_eq!(env.step(&Action::with1(1, 0.05), &mut rng).reward, -1.0);
        }
        assert_eq!(env.position(), [0.35, 0.7]);
        // right(0.04): (0.35, 0.74) is 0.01 from block [0, .35] × [.75, 1]: the disc rejects
        let s = env.step(&Action::with1(3, 0.04), &mut rng);
        assert_eq!((s.reward, env.position()), (-2.0, [0.35, 0.7]));
        // fly(1.7) → city 1, at one of its airports, −1
        let s = env.step(&Action::with1(4, 1.7), &mut rng);
        assert_eq!((s.reward, env.city()), (-1.0, 1));
        let k = transport::airports(1)
            .iter()
            .position(|&a| a == env.position())
            .expect("landed on an airport");
        seen[k] = true;
    }
    assert_eq!(
        seen, [true; 3],
        "every airport of city 1 is a possible landing"
    );
}

/// Breadth-first search over the 0.005 grid of `city` from `start` (grid indices), with axis
/// moves of 1 to 10 cells (0.005 to 0.05, the move range) judged by the environment's
/// collision rule. Returns the reached cells.
fn reachable(env: &Transport, city: u8, start: (usize, usize)) -> Vec<bool> {
    const N: usize = 200;
    let at = |i: usize, j: usize| [i as f64 * 0.005, j as f64 * 0.005];
    let mut seen = vec![false; N * N];
    let mut queue = VecDeque::from([start]);
    assert!(
        !env.disc_blocked(city, at(start.0, start.1)),
        "start blocked"
    );
    seen[start.0 * N + start.1] = true;
    while let Some((i, j)) = queue.pop_front() {
        for (di, dj) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
            for k in 1..=10 {
                let (ni, nj) = (i as i64 + di * k, j as i64 + dj * k);
                if !(0..N as i64).contains(&ni) || !(0..N as i64).contains(&nj) {
                    break;
                }
                let (ni, nj) = (ni as usize, nj as usize);
                if env.move_rejected(city, at(i, j), at(ni, nj)) || seen[ni * N + nj] {
                    continue;
                }
                seen[ni * N + nj] = true;
                queue.push_back((ni, nj));
            }
        }
    }
    seen
}

fn cell(p: [f64; 2]) -> (usize, usize) {
    (
        (p[0] / 0.005).round() as usize,
        (p[1] / 0.005).round() as usize,
    )
}

fn count(seen: &[bool]) -> usize {
    seen.iter().filter(|&&s| s).count()
}

#[test]
fn city_1_has_an_isolated_pocket_and_a_stuck_airport() {
    let env = no_slip();
    let idx = |c: (usize, usize)| c.0 * 200 + c.1;
    let pocket = reachable(&env, 1, cell([0.2, 0.25]));
    let main = reachable(&env, 1, cell([0.5, 0.7]));
    // the pocket is a region, not a point, and reaches neither the package nor (0.5, 0.7)
    assert!(count(&pocket) > 50, "{}", count(&pocket));
    assert!(!pocket[idx(cell(transport::PACKAGE))]);
    assert!(!pocket[idx(cell([0.5, 0.7]))]);
    // from the airport (0.5, 0.7) the package is reachable
    assert!(main[idx(cell(transport::PACKAGE))]);
    assert!(!main[idx(cell([0.2, 0.25]))]);
    // (0.7, 0.25) lies on block [.35, .7] × [0, .3]: every move is rejected, fly works
    let mut env = no_slip();
    let mut rng = Pcg32::new(8, 8);
    env.reset_from(&[0.7, 0.25, 0.0, 1.0], &mut rng).unwrap();
    assert!(env.disc_blocked(1, [0.7, 0.25]));
    for (label, sign) in [(0u8, -1.0), (1, 1.0), (2, -1.0), (3, 1.0)] {
        for d in [1e-6, 0.01, 0.05] {
            let s = env.step(&Action::with1(label, sign * d), &mut rng);
            assert_eq!((s.reward, env.position()), (-2.0, [0.7, 0.25]));
        }
    }
    let s = env.step(&Action::with1(4, 0.0), &mut rng);
    assert_eq!((s.reward, env.city()), (-1.0, 0));
}

#[test]
fn cities_0_and_2_are_connected() {
    let env = no_slip();
    let idx = |c: (usize, usize)| c.0 * 200 + c.1;
    let zero = reachable(&env, 0, cell(transport::START));
    for &a in transport::airports(0) {
        assert!(zero[idx(cell(a))], "city 0 airport {a:?}");
    }
    let two = reachable(&env, 2, cell(transport::DESTINATION));
    for &a in transport::airports(2) {
        assert!(two[idx(cell(a))], "city 2 airport {a:?}");
    }
}

#[test]
fn a_0_05_road_cannot_be_used_and_a_0_1_road_leaves_a_0_02_band() {
    let env = no_slip();
    let mut roads = 0;
    for city in 0..transport::CITIES {
        let w = transport::walls(city);
        for a in w {
            for b in w {
                // b lies 0.05 beyond a along s0, their s1 ranges overlap: a 0.05-wide road
                let (lo, hi) = (a.y0.max(b.y0), a.y1.min(b.y1));
                if ((b.x0 - a.x1) - 0.05).abs() < 1e-9 && hi > lo {
                    roads += 1;
                    for i in 0..=50 {
                        for j in 0..=20 {
                            let p = [
                                a.x1 + 0.05 * f64::from(i) / 50.0,
                                lo + (hi - lo) * f64::from(j) / 20.0,
                            ];
                            assert!(env.disc_blocked(city, p), "city {city} at {p:?}");
                        }
                    }
                }
                // the same along s1
                let (lo, hi) = (a.x0.max(b.x0), a.x1.min(b.x1));
                if ((b.y0 - a.y1) - 0.05).abs() < 1e-9 && hi > lo {
                    roads += 1;
                    for i in 0..=50 {
                        for j in 0..=20 {
                            let p = [
                                lo + (hi - lo) * f64::from(j) / 20.0,
                                a.y1 + 0.05 * f64::from(i) / 50.0,
                            ];
                            assert!(env.disc_blocked(city, p), "city {city} at {p:?}");
                        }
                    }
                }
            }
        }
    }
    assert!(roads >= 6, "{roads}");
    // city 0, road s1 ∈ (0.65, 0.75) at s0 = 0.2: the centre may stray ±0.02, not ±0.021
    for off in [-0.0199, 0.0, 0.0199] {
        assert!(!env.disc_blocked(0, [0.2, 0.7 + off]), "{off}");
    }
    for off in [-0.0201, 0.0201] {
        assert!(env.disc_blocked(0, [0.2, 0.7 + off]), "{off}");
    }
}

#[test]
fn reset_from_validates() {
    let mut env = Transport::default();
    let mut rng = Pcg32::new(4, 4);
    assert_eq!(
        env.reset_from(&[0.2, 0.7, 0.0, 0.0, 0.0], &mut rng),
        Err(StartError::WrongLength {
            expected: 4,
            got: 5
        })
    );
    assert_eq!(
        env.reset_from(&[0.2, f64::INFINITY, 0.0, 0.0], &mut rng),
        Err(StartError::OutOfBounds(1))
    );
    assert_eq!(
        env.reset_from(&[0.2, 0.7, 2.0, 0.0], &mut rng),
        Err(StartError::OutOfBounds(2))
    );
    for city in [3.0, 1.5, -1.0, f64::NAN] {
        assert_eq!(
            env.reset_from(&[0.2, 0.7, 0.0, city], &mut rng),
            Err(StartError::OutOfBounds(3))
        );
    }
    // (0.1, 0.1) is inside block [0, .4] × [0, .3] of city 0
    assert_eq!(
        env.reset_from(&[0.1, 0.1, 0.0, 0.0], &mut rng),
        Err(StartError::Blocked)
    );
    let obs = env.reset_from(&[0.5, 0.7, 1.0, 1.0], &mut rng).unwrap();
    assert_eq!(&obs[..], &[0.5, 0.7, 1.0, 1.0]);
    assert_eq!((env.city(), env.steps()), (1, 0));
    let obs = env.reset(&mut rng);
    assert_eq!(&obs[..], &[0.2, 0.7, 0.0, 0.0]);
}

#[test]
fn delivery_pickup_order_and_horizon() {
    let mut env = no_slip();
    let mut rng = Pcg32::new(6, 6);
    // holding the package next to the destination: one move delivers
    env.reset_from(&[0.25, 0.7, 1.0, 2.0], &mut rng).unwrap();
    let s = env.step(&Action::with1(0, -0.01), &mut rng);
    assert!(s.terminated && s.info.success && !s.truncated && s.reward == 10_000.0);
    // the package counts only in city 1: at (0.2, 0.7) of city 0 nothing happens
    env.reset_from(&[0.25, 0.7, 0.0, 0.0], &mut rng).unwrap();
    let s = env.step(&Action::with1(0, -0.01), &mut rng);
    assert_eq!((s.reward, s.obs[2]), (-1.0, 0.0));
    // horizon: 400 steps, truncated on the 400th only
    env.reset(&mut rng);
    for t in 1..=400 {
        let s = env.step(&Action::with1(2, -0.05), &mut rng);
        assert_eq!(s.truncated, t == 400, "step {t}");
        assert!(!s.terminated);
    }
}

#[test]
fn fly_never_slips_and_lands_uniformly() {
    let mut env = Transport::new(TransportConfig {
        slip_prob: 1.0,
        ..TransportConfig::default()
    });
    let mut rng = Pcg32::from_seed_stream(77, 2);
    let mut counts = [0u32; 3];
    for _ in 0..3000 {
        env.reset_from(&[0.35, 0.7, 0.0, 0.0], &mut rng).unwrap();
        let mut mirror = rng.clone();
        let s = env.step(&Action::with1(4, 2.9), &mut rng);
        assert_eq!((s.reward, env.city()), (-1.0, 2), "fly(2.9) goes to city 2");
        // draws: slip test, the no-effect choice among [fly], the landing
        assert!(mirror.bernoulli(1.0));
        mirror.below(1);
        let k = mirror.below(3) as usize;
        assert_eq!(rng, mirror);
        assert_eq!(env.position(), transport::airports(2)[k]);
        counts[k] += 1;
    }
    // binomial(3000, 1/3): mean 1000, sd 25.8; ±4 sd
    for c in counts {
        assert!((897..=1103).contains(&c), "{counts:?}");
    }
}

#[test]
fn about_ten_percent_of_moves_slip_with_the_same_signed_d() {
    let mut env = Transport::default();
    let mut rng = Pcg32::from_seed_stream(4242, 9);
    let n = 10_000;
    let mut slipped = 0;
    // (0.35, 0.7) of city 0 is a road crossing: ±0.01 along either axis is free
    let home = [0.35, 0.7];
    for i in 0..n {
        env.reset_from(&[home[0], home[1], 0.0, 0.0], &mut rng)
            .unwrap();
        let (label, d) = [(0u8, -0.01), (1, 0.01), (2, -0.01), (3, 0.01)][i % 4];
        let s = env.step(&Action::with1(label, d), &mut rng);
        assert_eq!(s.reward, -1.0);
        let p = env.position();
        let along_s0 = p == [home[0] + d, home[1]];
        let along_s1 = p == [home[0], home[1] + d];
        assert!(along_s0 ^ along_s1, "{p:?}");
        if along_s0 != (label < 2) {
            slipped += 1;
        }
    }
    assert!((880..=1120).contains(&slipped), "{slipped}");
}

fn trajectory(env_seed: u64) -> Vec<(Vec<f64>, f64)> {
    let mut env = Transport::default();
    let mut rng = Pcg32::from_seed_stream(env_seed, 3);
    let mut actions = Pcg32::new(13, 99);
    env.reset(&mut rng);
    (0..400)
        .map(|_| {
            let label = actions.below(5) as u8;
            let p = if label == 4 {
                f64::from(actions.below(3))
            } else {
                actions.uniform(0.0, 0.05) * if label.is_multiple_of(2) { -1.0 } else { 1.0 }
            };
            let s = env.step(&Action::with1(label, p), &mut rng);
            (s.obs.to_vec(), s.reward)
        })
        .collect()
}

#[test]
fn same_seed_same_trajectory_and_unknown_labels() {
    let a = trajectory(3);
    assert_eq!(a, trajectory(3));
    assert_ne!(a, trajectory(4));
    let mut env = Transport::default();
    let mut rng = Pcg32::new(1, 1);
    env.reset(&mut rng);
    let snapshot = rng.clone();
    let s = env.step(&Action::with1(5, 1.0), &mut rng);
    assert_eq!((&s.obs[..], s.reward), (&[0.2, 0.7, 0.0, 0.0][..], -2.0));
    assert_eq!((rng, env.steps()), (snapshot, 1));
    assert_eq!(transport::action_name(4), "fly");
    assert_eq!(transport::action_name(5), "unknown");
}

#[test]
fn passes_the_environment_checker() {
    let mut env = Transport::default();
    let report = pearl_envs::check::check_env(&mut env, 17, 5_000, true).unwrap();
    assert_eq!(report.steps, 5_000);
    assert!(report.truncated >= 10, "{report:?}");
    let mut quiet = no_slip();
    pearl_envs::check::check_env(&mut quiet, 17, 2_000, false).unwrap();
}
