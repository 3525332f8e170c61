//! Robot Soccer Goal against the Python reference (docs/domains.md §4, §7, §8).
//!
//! `fixtures/soccer_{cases,trace}.csv` hold reset, per-tick and per-macro-step states of the
//! reference `goal_env.py` (PEARL's vendored copy and upstream gym-goal), run with a Python port
//! of `Pcg32` as its random generator; their headers say exactly how they were made. Every value
//! is compared to 1e-6 (docs/domains.md §8), and tick counts, done and success flags exactly.

mod common;
use common::rows;

use std::collections::BTreeMap;
use std::vec::Vec;

use pearl_core::env::{Env, StartError};
use pearl_core::rng::Pcg32;
use pearl_core::space::Action;
use pearl_envs::soccer::{
    KICKABLE, KickTo, OBS_DIM, STATE_DIM, Soccer, SoccerConfig, SoccerVariant, action_name,
};

const TOL: f64 = 1e-6;

const CASES: &str = include_str!("fixtures/soccer_cases.csv");
const TRACE: &str = include_str!("fixtures/soccer_trace.csv");

struct Case {
    config: SoccerConfig,
    y0: Option<f64>,
    seed: u64,
    stream: u64,
}

#[derive(Debug)]
struct Row {
    kind: String,
    macro_step: usize,
    tick: usize,
    label: u8,
    p: [f64; 2],
    reward: f64,
    done: bool,
    success: bool,
    ticks: u32,
    v: Vec<f64>,
}

fn num(s: &str) -> f64 {
    if s.is_empty() {
        0.0
    } else {
        s.parse().unwrap()
    }
}

fn cases() -> BTreeMap<String, Case> {
    rows(CASES)
        .into_iter()
        .map(|f| {
            let variant = match f[1] {
                "pearl" => SoccerVariant::Pearl,
                "gymgoal" => SoccerVariant::GymGoal,
                other => panic!("variant {other}"),
            };
            let kick_to = match f[3] {
                "upstream" => KickTo::UpstreamX,
                "corrected" => KickTo::Corrected,
                other => panic!("kick_to {other}"),
            };
            let config = SoccerConfig {
                variant,
                kick_to,
                noise: f[2] == "1",
                ..SoccerConfig::pearl()
            };
            let y0 = (!f[4].is_empty()).then(|| num(f[4]));
            let case = Case {
                config,
                y0,
                seed: f[5].parse().unwrap(),
                stream: f[6].parse().unwrap(),
            };
            (f[0].to_string(), case)
        })
        .collect()
}

fn trace() -> BTreeMap<String, Vec<Row>> {
    let mut out: BTreeMap<String, Vec<Row>> = BTreeMap::new();
    for f in rows(TRACE) {
        let row = Row {
            kind: f[1].to_string(),
            macro_step: f[2].parse().unwrap(),
            tick: f[3].parse().unwrap(),
            label: if f[4].is_empty() {
                0
            } else {
                f[4].parse().unwrap()
            },
            p: [num(f[5]), num(f[6])],
            reward: num(f[7]),
            done: f[8] == "1",
            success: f[9] == "1",
            ticks: if f[10].is_empty() {
                0
            } else {
                f[10].parse().unwrap()
            },
            v: f[11..]
                .iter()
                .filter(|s| !s.is_empty())
                .map(|s| num(s))
                .collect(),
        };
        out.entry(f[0].to_string()).or_default().push(row);
    }
    out
}

fn assert_close(what: &str, got: &[f64], want: &[f64]) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= TOL,
            "{what}: value {i} is {g}, reference {w} (diff {:e})",
            (g - w).abs()
        );
    }
}

/// The reference observation as this port reports it: upstream gym-goal's raw values clipped
/// to the declared bounds (PEARL's are already inside).
fn clipped(env: &Soccer, v: &[f64]) -> Vec<f64> {
    v.iter()
        .zip(env.observation_space().vars())
        .map(|(&x, var)| x.clamp(var.low, var.high))
        .collect()
}

fn start(env: &mut Soccer, case: &Case, rng: &mut Pcg32) -> Vec<f64> {
    match case.y0 {
        Some(y) => env.reset_from(&[y], rng).unwrap().to_vec(),
        None => env.reset(rng).to_vec(),
    }
}

#[test]
fn reference_trajectories_match_to_1e6() {
    let cases = cases();
    let trace = trace();
    assert_eq!(cases.len(), trace.len());
    let (mut steps, mut ticks_checked) = (0, 0);
    for (name, rows) in &trace {
        let case = &cases[name];
        let mut env = Soccer::new(case.config);
        let mut rng = Pcg32::new(case.seed, case.stream);
        let obs = start(&mut env, case, &mut rng);
        assert_eq!(rows[0].kind, "reset");
        assert_close(&format!("{name} reset"), &obs, &clipped(&env, &rows[0].v));
        let mut i = 1;
        while i < rows.len() {
            // Tick rows of this macro-step come first, then its step row.
            let tick_rows: Vec<&Row> = rows[i..].iter().take_while(|r| r.kind == "tick").collect();
            i += tick_rows.len();
            let r = &rows[i];
            assert_eq!(r.kind, "step", "{name} row {i}");
            i += 1;
            let action = Action::with2(r.label, r.p[0], r.p[1]);
            let mut seen: Vec<[f64; STATE_DIM]> = Vec::new();
            let step = env.step_with(&action, &mut rng, |s| seen.push(*s));
            let what = format!("{name} macro {}", r.macro_step);
            assert_eq!(env.last_ticks(), r.ticks, "{what}: ticks");
            assert_eq!(seen.len(), r.ticks as usize, "{what}: ticks reported");
            for t in &tick_rows {
                assert_eq!(t.macro_step, r.macro_step);
                assert_close(&format!("{what} tick {}", t.tick), &seen[t.tick - 1], &t.v);
                ticks_checked += 1;
            }
            assert!(
                (step.reward - r.reward).abs() <= TOL,
                "{what}: reward {} vs {}",
                step.reward,
                r.reward
            );
            assert_eq!(step.terminated, r.done, "{what}: done");
            assert!(!step.truncated);
            assert_eq!(step.info.success, r.success, "{what}: success");
            assert_close(&format!("{what} obs"), &step.obs, &clipped(&env, &r.v));
            // The simulation itself (unclipped for gym-goal) follows the reference too.
            assert_close(&format!("{what} raw"), &env.raw_state(), &r.v[..STATE_DIM]);
            assert!(
                env.observation_space().contains(&step.obs),
                "{what}: obs in bounds"
            );
            steps += 1;
        }
    }
    // The fixture's size: a shrunken fixture would pass vacuously.
    assert!(steps >= 600, "{steps} macro-steps compared");
    assert!(ticks_checked >= 900, "{ticks_checked} ticks compared");
}

fn quiet(variant: SoccerVariant, kick_to: KickTo) -> Soccer {
    Soccer::new(SoccerConfig {
        variant,
        kick_to,
        noise: false,
        ..SoccerConfig::pearl()
    })
}

/// Runs one macro-step from the player at `(0, y0)`, noise off.
fn one(env: &mut Soccer, y0: f64, action: Action) -> (pearl_core::env::Step, u32) {
    let mut rng = Pcg32::new(1, 2);
    env.reset_from(&[y0], &mut rng).unwrap();
    let step = env.step(&action, &mut rng);
    (step, env.last_ticks())
}

#[test]
fn section7_noise_free_runs() {
    let mut env = quiet(SoccerVariant::Pearl, KickTo::UpstreamX);
    // y0 = 0, shoot-right(5): caught after 12 ticks.
    let (s, t) = one(&mut env, 0.0, Action::with1(2, 5.0));
    assert_eq!(t, 12);
    assert!(s.terminated && !s.info.success);
    assert!((s.reward - -7.7088).abs() < 5e-5, "{}", s.reward);
    let right = s.obs.clone();
    // shoot-left(-5) is its mirror image.
    let (s, t) = one(&mut env, 0.0, Action::with1(1, -5.0));
    assert_eq!(t, 12);
    assert!((s.reward - -7.7088).abs() < 5e-5);
    for (i, (a, b)) in right.iter().zip(&s.obs).enumerate() {
        let mirrored = match i {
            1 | 3 | 4 | 6 | 8 | 9 | 11 | 13 | 15 => -b,
            16 => continue, // projection: the clip range is asymmetric
            _ => *b,
        };
        assert!((a - mirrored).abs() < 1e-9, "value {i}: {a} vs {b}");
    }
    // y0 = ±5, shoot at ±5: a goal after 38 ticks.
    let (s, t) = one(&mut env, 5.0, Action::with1(2, 5.0));
    assert_eq!(
        (t, s.reward, s.terminated, s.info.success),
        (38, 200.0, true, true)
    );
    let (s, t) = one(&mut env, -5.0, Action::with1(1, -5.0));
    assert_eq!(
        (t, s.reward, s.terminated, s.info.success),
        (38, 200.0, true, true)
    );
    // y0 = 5, kick-to(14, 3): the ball goes towards (14, 14) and is caught at (15.55, 13.61).
    let (s, t) = one(&mut env, 5.0, Action::with2(0, 14.0, 3.0));
    assert_eq!(t, 130);
    assert!(s.terminated && !s.info.success);
    assert!((s.reward - -7.9605).abs() < 5e-5, "{}", s.reward);
    assert!((s.obs[10] - 15.55).abs() < 5e-3 && (s.obs[11] - 13.61).abs() < 5e-3);
    // y0 = 0, kick-to(5, 0): 73 ticks, nothing happens yet.
    let (s, t) = one(&mut env, 0.0, Action::with2(0, 5.0, 0.0));
    assert_eq!((t, s.reward, s.terminated), (73, 0.0, false));
}

#[test]
fn first_kick_of_upstream_bug_aims_at_x_x() {
    // docs/domains.md §4: the first kick for (14, 3) from (0, 5) gives the ball 0.06·((14,14)−(0,5)).
    for (kick_to, target) in [
        (KickTo::UpstreamX, [14.0, 14.0]),
        (KickTo::Corrected, [14.0, 3.0]),
    ] {
        let mut env = quiet(SoccerVariant::Pearl, kick_to);
        let mut rng = Pcg32::new(0, 0);
        env.reset_from(&[5.0], &mut rng).unwrap();
        let mut first = None;
        env.step_with(&Action::with2(0, 14.0, 3.0), &mut rng, |s| {
            first.get_or_insert(*s);
        });
        let s = first.unwrap();
        // After one tick the ball has moved by its kick velocity and decayed once.
        let k = 1.0 - 0.94;
        let want = [k * (target[0] - 0.0) * 0.94, k * (target[1] - 5.0) * 0.94];
        assert!(
            (s[12] - want[0]).abs() < 1e-9 && (s[13] - want[1]).abs() < 1e-9,
            "{kick_to:?}: {s:?}"
        );
    }
}

#[test]
fn corrected_kick_to_differs_only_off_the_diagonal() {
    let mut up = quiet(SoccerVariant::Pearl, KickTo::UpstreamX);
    let mut fix = quiet(SoccerVariant::Pearl, KickTo::Corrected);
    let (a, ta) = one(&mut up, 5.0, Action::with2(0, 14.0, 3.0));
    let (b, tb) = one(&mut fix, 5.0, Action::with2(0, 14.0, 3.0));
    assert_ne!((ta, a.obs.clone()), (tb, b.obs.clone()));
    assert_eq!((ta, tb), (130, 32));
    // y == x: the same target, the same trajectory bit for bit.
    let (a, ta) = one(&mut up, 5.0, Action::with2(0, 6.0, 6.0));
    let (b, tb) = one(&mut fix, 5.0, Action::with2(0, 6.0, 6.0));
    assert_eq!((ta, a), (tb, b));
}

#[test]
fn gym_goal_variant_pays_50_and_takes_both_shoot_ranges() {
    let mut env = quiet(SoccerVariant::GymGoal, KickTo::UpstreamX);
    assert_eq!(env.id(), "SoccerGymGoal-v0");
    let (s, t) = one(&mut env, 5.0, Action::with1(2, 5.0));
    assert_eq!(
        (t, s.reward, s.terminated, s.info.success),
        (38, 50.0, true, true)
    );
    let space = env.action_space();
    for label in [1, 2] {
        let p = space.get(label).unwrap().params[0];
        assert_eq!((p.low, p.high), (-7.01, 7.01));
    }
    // Shoot-left at +5 is allowed here, clipped to 0 in PEARL's variant.
    let mut pearl = quiet(SoccerVariant::Pearl, KickTo::UpstreamX);
    assert_eq!(pearl.id(), "Soccer-v0");
    let (a, _) = one(&mut pearl, 5.0, Action::with1(1, 5.0));
    let (b, _) = one(&mut pearl, 5.0, Action::with1(1, 0.0));
    assert_eq!(a, b);
    let (g, _) = one(&mut env, 5.0, Action::with1(1, 5.0));
    assert_eq!(g.reward, 50.0);
}

#[test]
fn reset_ball_is_kickable_and_first_kick_to_kicks() {
    // docs/domains.md §8: the ball starts 1.6 − 1e-12 from the player. In f64 it is always within
    // kicking range, so the first kick-to kicks (the ball moves on tick 1) instead of chasing
    // (a turn, which would leave the ball still).
    let mut rng = Pcg32::new(7, 7);
    for i in 0..=300 {
        let y0 = -15.0 + 0.1 * f64::from(i);
        for config in [SoccerConfig::pearl(), SoccerConfig::gym_goal()] {
            let mut env = Soccer::new(SoccerConfig {
                noise: false,
                ..config
            });
            let obs = env.reset_from(&[y0], &mut rng).unwrap();
            let (dx, dy) = (obs[10] - obs[0], obs[11] - obs[1]);
            let d = libm::sqrt(dx * dx + dy * dy);
            assert!(d <= KICKABLE && d > KICKABLE - 1e-9, "y0 {y0}: {d}");
            let mut first = None;
            env.step_with(&Action::with2(0, 14.0, 3.0), &mut rng, |s| {
                first.get_or_insert(*s);
            });
            let s = first.unwrap();
            assert!(
                s[12] != 0.0 || s[13] != 0.0,
                "y0 {y0}: the first tick did not kick"
            );
            assert_eq!(s[4], obs[4], "y0 {y0}: the player turned");
        }
    }
    // In f32 the same reset is not always within range: the knife edge is real.
    let mut outside = 0;
    for i in 0..=3000 {
        let y = -15.0f32 + 0.01 * i as f32;
        let a = libm::atan2f(-y, 20.0);
        let r = 1.6f32 - 1e-12f32;
        let (dx, dy) = (r * libm::cosf(a), (y + r * libm::sinf(a)) - y);
        if libm::sqrtf(dx * dx + dy * dy) > 0.9f32 + 0.7f32 {
            outside += 1;
        }
    }
    assert!(outside > 0);
}

#[test]
fn action_cap_is_terminal_with_minus_goal_distance() {
    // Trap kicks at the player's own position keep the ball still, one tick a macro-step, so
    // the 100th action is the cap: no simulation, -goal_distance, terminated.
    let mut env = quiet(SoccerVariant::Pearl, KickTo::UpstreamX);
    let mut rng = Pcg32::new(3, 3);
    env.reset_from(&[0.0], &mut rng).unwrap();
    for t in 1..100 {
        let s = env.step(&Action::with2(0, 0.0, 0.0), &mut rng);
        assert_eq!(
            (s.reward, s.terminated, env.last_ticks()),
            (0.0, false, 1),
            "action {t}"
        );
    }
    let before = env.raw_state();
    let rng_before = rng.clone();
    let s = env.step(&Action::with2(0, 0.0, 0.0), &mut rng);
    assert_eq!(env.time(), 100);
    assert!(s.terminated && !s.truncated && !s.info.success);
    assert_eq!(env.last_ticks(), 0);
    assert_eq!(env.raw_state(), before);
    assert_eq!(rng, rng_before, "the capped action draws nothing");
    assert!((s.reward - -(20.0 - before[10])).abs() < 1e-12);

    // A shorter horizon caps earlier.
    let mut env = Soccer::new(SoccerConfig {
        horizon: 3,
        noise: false,
        ..SoccerConfig::pearl()
    });
    env.reset_from(&[0.0], &mut rng).unwrap();
    assert!(!env.step(&Action::with2(0, 0.0, 0.0), &mut rng).terminated);
    assert!(!env.step(&Action::with2(0, 0.0, 0.0), &mut rng).terminated);
    assert!(env.step(&Action::with2(0, 0.0, 0.0), &mut rng).terminated);
}

#[test]
fn draws_follow_the_reference_order_and_count() {
    // A kick at the player itself from reset: one tick with the ball's accelerate (3 draws),
    // the goalie's (3) and the catch test (1), with noise on or off.
    for noise in [true, false] {
        let mut env = Soccer::new(SoccerConfig {
            noise,
            ..SoccerConfig::pearl()
        });
        let mut rng = Pcg32::new(11, 4);
        let mut expect = rng.clone();
        env.reset(&mut rng);
        expect.next_f64();
        assert_eq!(rng, expect, "reset draws once");
        let before = rng.clone();
        env.reset_from(&[0.0], &mut rng).unwrap();
        assert_eq!(rng, before, "reset_from draws nothing");
        env.step(&Action::with2(0, 0.0, 0.0), &mut rng);
        assert_eq!(env.last_ticks(), 1);
        for _ in 0..7 {
            expect.next_f64();
        }
        assert_eq!(rng, expect, "noise {noise}: seven draws per tick");
    }
    // The reset's draw is U(-15, 15) for the player's y.
    let mut env = Soccer::new(SoccerConfig::pearl());
    let mut rng = Pcg32::new(5, 5);
    let mut copy = rng.clone();
    let obs = env.reset(&mut rng);
    assert_eq!((obs[0], obs[1]), (0.0, copy.uniform(-15.0, 15.0)));
}

#[test]
fn reset_from_validates_and_leaves_env_unchanged_on_error() {
    let mut env = Soccer::new(SoccerConfig::pearl());
    let mut rng = Pcg32::new(1, 1);
    env.reset_from(&[3.0], &mut rng).unwrap();
    let before = env.clone();
    assert_eq!(
        env.reset_from(&[], &mut rng),
        Err(StartError::WrongLength {
            expected: 1,
            got: 0
        })
    );
    assert_eq!(
        env.reset_from(&[1.0, 2.0], &mut rng),
        Err(StartError::WrongLength {
            expected: 1,
            got: 2
        })
    );
    for bad in [f64::NAN, f64::INFINITY, 15.000001, -15.1] {
        assert_eq!(
            env.reset_from(&[bad], &mut rng),
            Err(StartError::OutOfBounds(0))
        );
    }
    assert_eq!(env, before);
    for edge in [-15.0, 15.0] {
        let obs = env.reset_from(&[edge], &mut rng).unwrap();
        assert_eq!((obs[0], obs[1]), (0.0, edge));
        assert!(env.observation_space().contains(&obs));
    }
}

#[test]
fn seeded_episodes_stay_in_bounds_and_repeat() {
    // Random actions, parameters partly out of range, both variants and kick rules, noise on.
    let mut ends = 0;
    for seed in 0..40u64 {
        let variant = if seed % 2 == 0 {
            SoccerVariant::Pearl
        } else {
            SoccerVariant::GymGoal
        };
        let kick_to = if seed % 4 < 2 {
            KickTo::UpstreamX
        } else {
            KickTo::Corrected
        };
        let config = SoccerConfig {
            variant,
            kick_to,
            ..SoccerConfig::pearl()
        };
        let run = |with_env: &mut Soccer| {
            let mut rng = Pcg32::new(seed, 99);
            let mut pol = Pcg32::new(seed, 100);
            let mut log = vec![with_env.reset(&mut rng).to_vec()];
            for _ in 0..200 {
                let label = if pol.next_f64() < 0.9 {
                    0
                } else {
                    1 + pol.below(2) as u8
                };
                let a = Action::with2(label, pol.uniform(-5.0, 45.0), pol.uniform(-20.0, 20.0));
                let s = with_env.step(&a, &mut rng);
                assert_eq!(s.obs.len(), OBS_DIM);
                assert!(
                    with_env.observation_space().contains(&s.obs),
                    "seed {seed}: {:?}",
                    s.obs
                );
                assert!(s.reward == 0.0 || s.terminated);
                assert!(s.reward.is_finite() && s.reward <= 200.0 && s.reward > -40.0);
                log.push(s.obs.to_vec());
                log.push(vec![s.reward, f64::from(u8::from(s.terminated))]);
                if s.terminated {
                    break;
                }
            }
            log
        };
        let mut a = Soccer::new(config);
        let mut b = Soccer::new(config);
        let la = run(&mut a);
        assert_eq!(la, run(&mut b), "seed {seed}: not deterministic");
        ends += usize::from(la.last().is_some_and(|r| r[1] == 1.0));
    }
    assert!(ends >= 35, "{ends} of 40 episodes ended within 200 actions");
    // Different seeds start differently.
    let mut env = Soccer::new(SoccerConfig::pearl());
    let o1 = env.reset(&mut Pcg32::new(1, 99));
    let o2 = env.reset(&mut Pcg32::new(2, 99));
    assert_ne!(o1, o2);
}

#[test]
fn names_labels_and_unknown_label() {
    assert_eq!(action_name(0), "kick-to");
    assert_eq!(action_name(1), "shoot-goal-left");
    assert_eq!(action_name(2), "shoot-goal-right");
    assert_eq!(action_name(3), "unknown");
    let mut env = Soccer::new(SoccerConfig::pearl());
    let mut rng = Pcg32::new(1, 1);
    let obs = env.reset(&mut rng);
    let copy = rng.clone();
    let s = env.step(&Action::new(7), &mut rng);
    assert_eq!(
        (s.obs, s.reward, s.terminated, env.time()),
        (obs, 0.0, false, 0)
    );
    assert_eq!(rng, copy);
    assert_eq!(env.observation_space().len(), OBS_DIM);
    let b = env.observation_space().vars();
    assert_eq!(
        (b[4].low, b[4].high),
        (-core::f64::consts::PI, core::f64::consts::PI)
    );
    assert_eq!((b[16].low, b[16].high), (-7.01, 14.02));
}
