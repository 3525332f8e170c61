//! Pinball against the Python reference (AAIR-lab/PEARL @ 7c242fc9) and its collision rules.
//!
//! Fixtures (see each file's header for provenance):
//! - `pinball_reference_section7.csv`: the reference run of docs/domains.md §7, dumped from the
//!   reference Python at full precision; every row is checked to 1e-9.
//! - `pinball_spec_rows.csv`: the rows docs/domains.md §7 prints (6 decimals); checked to the printed
//!   precision.
//! - `pinball_reference_random.csv`: four 600-step reference traces under random actions (two
//!   from random starts), to 1e-9, rewards and flags exactly.
//! - `pinball_reference_goal.csv`: a 42-action sequence that reaches the target, run in the
//!   reference; checked to 1e-9, then its +10 000 and success.

use pearl_core::env::{Env, StartError, Step};
use pearl_core::math;
use pearl_core::rng::Pcg32;
use pearl_core::space::Action;
use pearl_envs::pinball::{
    ACC_NONE, ACC_X, ACC_Y, CfgError, DEC_X, DEC_Y, PINBALL_SIMPLE_SINGLE_CFG, Pinball,
    PinballConfig, Polygon, Polygons,
};

const SECTION7: &str = include_str!("fixtures/pinball_reference_section7.csv");
const SPEC_ROWS: &str = include_str!("fixtures/pinball_spec_rows.csv");

/// One row of a reference trace: `trace,t,label,param,x,y,xdot,ydot,reward,done,success`.
#[derive(Debug)]
struct Row {
    trace: u32,
    t: u32,
    label: i32,
    param: f64,
    state: [f64; 4],
    reward: f64,
    done: bool,
    success: bool,
}

fn data_lines(text: &str) -> impl Iterator<Item = &str> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .skip(1)
}

fn parse_trace(text: &str) -> Vec<Row> {
    data_lines(text)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 11, "bad row {l}");
            let num = |i: usize| -> f64 { f[i].parse().unwrap() };
            Row {
                trace: f[0].parse().unwrap(),
                t: f[1].parse().unwrap(),
                label: f[2].parse().unwrap(),
                param: num(3),
                state: [num(4), num(5), num(6), num(7)],
                reward: num(8),
                done: f[9] == "1",
                success: f[10] == "1",
            }
        })
        .collect()
}

fn reference_env() -> Pinball {
    Pinball::new(PinballConfig::default()).unwrap()
}

fn rng() -> Pcg32 {
    Pcg32::new(7, 0)
}

/// Replays every trace of `rows` (each starting with its t = 0 row, the start state) and returns
/// the largest absolute state difference seen, asserting rewards and flags exactly.
fn replay(rows: &[Row]) -> f64 {
    let mut env = reference_env();
    let mut rng = rng();
    let mut worst = 0.0_f64;
    for row in rows {
        if row.t == 0 {
            let obs = env.reset_from(&row.state, &mut rng).unwrap();
            assert_eq!(obs.as_slice(), &row.state[..]);
            continue;
        }
        let label = u8::try_from(row.label).unwrap();
        let step = env.step(&Action::with1(label, row.param), &mut rng);
        for (k, (got, want)) in step.obs.iter().zip(row.state).enumerate() {
            let d = math::abs(got - want);
            assert!(
                d <= 1e-9,
                "trace {} t {} var {k}: got {got:.17} want {want:.17} (diff {d:e})",
                row.trace,
                row.t
            );
            worst = worst.max(d);
        }
        assert_eq!(step.reward, row.reward, "trace {} t {}", row.trace, row.t);
        assert_eq!(step.done(), row.done, "trace {} t {}", row.trace, row.t);
        assert_eq!(
            step.terminated, row.success,
            "trace {} t {}",
            row.trace, row.t
        );
        assert_eq!(
            step.info.success, row.success,
            "trace {} t {}",
            row.trace, row.t
        );
    }
    worst
}

fn section7_actions() -> Vec<Action> {
    let mut v = vec![Action::with1(DEC_Y, -1.0); 12];
    v.extend(vec![Action::with1(ACC_X, 1.0); 12]);
    v.extend(vec![Action::with1(ACC_NONE, 0.0); 30]);
    v.extend(vec![Action::with1(ACC_Y, 0.5); 6]);
    v.extend(vec![Action::with1(DEC_X, -0.25); 4]);
    v
}

#[test]
fn section7_matches_reference_python_at_full_precision() {
    let rows = parse_trace(SECTION7);
    assert_eq!(rows.len(), 65);
    // The fixture's actions are the §7 actions.
    for (row, a) in rows[1..].iter().zip(section7_actions()) {
        assert_eq!((row.label, row.param), (i32::from(a.label), a.params[0]));
    }
    let worst = replay(&rows);
    println!("section 7: largest state difference to the reference {worst:e}");
    let sum: f64 = rows[1..].iter().map(|r| r.reward).sum();
    assert_eq!(sum, -200.0);
}

#[test]
fn section7_printed_rows_and_reward_sum() {
    let mut env = reference_env();
    let mut rng = rng();
    let obs = env.reset(&mut rng);
    assert_eq!(obs.as_slice(), &[0.2, 0.9, 0.0, 0.0]);
    let steps: Vec<Step> = section7_actions()
        .iter()
        .map(|a| env.step(a, &mut rng))
        .collect();
    let mut checked = 0;
    for line in data_lines(SPEC_ROWS) {
        let f: Vec<f64> = line.split(',').map(|s| s.parse().unwrap()).collect();
        let step = &steps[f[0] as usize - 1];
        for k in 0..4 {
            // Printed to 6 decimals: equal after rounding to 6 decimals.
            let printed = format!("{:.6}", step.obs[k]);
            let want = format!("{:.6}", f[1 + k]);
            assert_eq!(printed, want, "t {} var {k}", f[0]);
        }
        assert_eq!(step.reward, f[5], "t {}", f[0]);
        assert!(!step.done());
        checked += 1;
    }
    assert_eq!(checked, 15);
    let sum: f64 = steps.iter().map(|s| s.reward).sum();
    assert_eq!(sum, -200.0);
    assert_eq!(env.steps(), 64);
}

const RANDOM: &str = include_str!("fixtures/pinball_reference_random.csv");
const GOAL: &str = include_str!("fixtures/pinball_reference_goal.csv");

#[test]
fn random_traces_match_reference_python() {
    let rows = parse_trace(RANDOM);
    assert_eq!(rows.len(), 4 * 601);
    // Every trace runs to the horizon: done exactly at t = 600, never a success.
    assert!(rows.iter().all(|r| r.done == (r.t == 600) && !r.success));
    let worst = replay(&rows);
    println!("random traces: largest state difference to the reference {worst:e}");
}

#[test]
fn hand_found_sequence_reaches_the_goal_as_in_the_reference() {
    let rows = parse_trace(GOAL);
    assert_eq!(rows.len(), 43);
    let worst = replay(&rows);
    println!("goal trace: largest state difference to the reference {worst:e}");
    // Replay again and look at the episode's outcome.
    let mut env = reference_env();
    let mut rng = rng();
    env.reset(&mut rng);
    let mut ret = 0.0;
    let mut last = None;
    for r in &rows[1..] {
        let s = env.step(&Action::with1(r.label as u8, r.param), &mut rng);
        assert!(!s.done() || r.t == 42, "ended early at {}", r.t);
        ret += s.reward;
        last = Some(s);
    }
    let last = last.unwrap();
    assert_eq!(last.reward, 10_000.0);
    assert!(last.terminated && last.info.success && !last.truncated);
    assert_eq!(ret, 10_000.0 - 5.0 * 41.0);
    let (tx, ty, tr) = env.target();
    let d = math::hypot(last.obs[0] - tx, last.obs[1] - ty);
    assert!(d < tr);
}

#[test]
fn goal_from_a_start_next_to_the_target() {
    let mut env = reference_env();
    let mut rng = rng();
    env.reset_from(&[0.9, 0.26, 0.0, -1.0], &mut rng).unwrap();
    let s = env.step(&Action::with1(DEC_Y, -1.0), &mut rng);
    assert_eq!(s.reward, 10_000.0);
    assert!(s.terminated && s.info.success && !s.truncated);
    // The action stops at the sub-step that reaches the target (the 17th: y = 0.26 − 17·0.0012),
    // with no drag applied.
    assert_eq!(s.obs[3], -1.2);
    assert!(close(s.obs[1], 0.2396), "{}", s.obs[1]);
    assert_eq!(s.obs[0], 0.9);
}

/// A configuration with the border walls and `extra` polygons, the target out of the way.
fn arena(extra: &[&[[f64; 2]]]) -> Pinball {
    let mut polygons = Polygons::new();
    for p in &PinballConfig::default().polygons.as_slice()[..4] {
        polygons.push(*p).unwrap();
    }
    for vs in extra {
        polygons.push(Polygon::new(vs).unwrap()).unwrap();
    }
    Pinball::new(PinballConfig {
        ball_radius: 0.02,
        target: [0.9, 0.9],
        target_radius: 0.01,
        start: [0.2, 0.2],
        polygons,
        horizon: 600,
    })
    .unwrap()
}

fn step_from(env: &mut Pinball, start: [f64; 4], a: Action) -> Step {
    let mut rng = rng();
    env.reset_from(&start, &mut rng).unwrap();
    env.step(&a, &mut rng)
}

fn close(a: f64, b: f64) -> bool {
    math::abs(a - b) < 1e-12
}

#[test]
fn straight_bounce_reverses_the_normal_component_only() {
    let mut env = arena(&[]);
    // Towards the top wall (inner edge y = 0.01), contact at y ≤ 0.03 on the 11th sub-step.
    let s = step_from(&mut env, [0.5, 0.0405, 0.5, -1.0], Action::new(ACC_NONE));
    assert!(close(s.obs[2], 0.5 * 0.995), "{:?}", s.obs);
    assert!(close(s.obs[3], 1.0 * 0.995), "{:?}", s.obs);
    assert!(close(s.obs[1], 0.0295 + 9.0 * 0.001), "{:?}", s.obs);
    assert!(close(s.obs[0], 0.51), "{:?}", s.obs);
    assert_eq!(s.reward, -1.0);
}

#[test]
fn slanted_edge_is_a_mirror() {
    // Hypotenuse x + y = 1 between (0.4, 0.6) and (0.6, 0.4): (1, 0) mirrors to (0, −1).
    let mut env = arena(&[&[[0.4, 0.6], [0.6, 0.4], [0.6, 0.6]]]);
    let c = 0.03 * core::f64::consts::SQRT_2;
    let s = step_from(
        &mut env,
        [0.48, 1.0 - c - 0.48, 1.0, 0.0],
        Action::new(ACC_NONE),
    );
    assert!(close(s.obs[2], 0.0), "{:?}", s.obs);
    assert!(close(s.obs[3], -0.995), "{:?}", s.obs);
}

#[test]
fn corner_hit_reverses_the_velocity() {
    // Both edges at the corner (0.4, 0.4) of a square are within r on the 9th sub-step.
    let mut env = arena(&[&[[0.4, 0.4], [0.6, 0.4], [0.6, 0.6], [0.4, 0.6]]]);
    let s = step_from(&mut env, [0.38, 0.37, 1.0, 1.5], Action::new(ACC_NONE));
    assert_eq!(s.obs[2], -0.995);
    assert_eq!(s.obs[3], -1.5 * 0.995);
    // 9 sub-steps in, 11 back out.
    assert!(close(s.obs[0], 0.38 - 2.0 * 0.001), "{:?}", s.obs);
    assert!(close(s.obs[1], 0.37 - 2.0 * 0.0015), "{:?}", s.obs);
}

#[test]
fn two_polygons_at_once_reverse_the_velocity() {
    // The top and left border walls are separate polygons; both are hit on the first sub-step.
    // (Summing their mirror effects would give (0, 0).)
    let mut env = arena(&[]);
    let s = step_from(
        &mut env,
        [0.0305, 0.0305, -1.0, -1.0],
        Action::new(ACC_NONE),
    );
    assert_eq!(s.obs[2], 0.995);
    assert_eq!(s.obs[3], 0.995);
    assert!(close(s.obs[0], 0.0295 + 19.0 * 0.001), "{:?}", s.obs);
    assert!(close(s.obs[1], 0.0295 + 19.0 * 0.001), "{:?}", s.obs);
}

#[test]
fn a_hit_on_the_last_sub_step_moves_once_more() {
    let mut env = arena(&[]);
    // y reaches 0.0295 ≤ 0.03 on the 20th sub-step (i = 19): reflect, then one extra move.
    let s = step_from(&mut env, [0.5, 0.0495, 0.0, -1.0], Action::new(ACC_NONE));
    assert!(close(s.obs[3], 0.995), "{:?}", s.obs);
    assert!(close(s.obs[1], 0.0305), "{:?}", s.obs);
}

#[test]
fn velocity_is_clipped_after_the_step_not_inside_it() {
    let mut env = arena(&[]);
    let s = step_from(&mut env, [0.5, 0.5, 1.9, 0.0], Action::with1(ACC_X, 1.0));
    // 2.1 inside the action: 20 sub-steps of 2.1·0.001.
    assert!(close(s.obs[0], 0.5 + 0.042), "{:?}", s.obs);
    assert_eq!(s.obs[2], 2.0);
    let s = step_from(&mut env, [0.5, 0.5, 0.0, -1.9], Action::with1(DEC_Y, -1.0));
    assert!(close(s.obs[1], 0.5 - 0.042), "{:?}", s.obs);
    assert_eq!(s.obs[3], -2.0);
    // Below the bound only drag applies.
    let s = step_from(&mut env, [0.5, 0.5, 1.0, 0.0], Action::with1(ACC_X, 0.5));
    assert_eq!(s.obs[2], 1.1 * 0.995);
}

#[test]
fn parameters_are_clipped_and_rewards_ignore_them() {
    let mut env = arena(&[]);
    let a = step_from(&mut env, [0.5, 0.5, 0.0, 0.0], Action::with1(ACC_X, 7.0));
    let b = step_from(&mut env, [0.5, 0.5, 0.0, 0.0], Action::with1(ACC_X, 1.0));
    assert_eq!(a, b);
    let a = step_from(&mut env, [0.5, 0.5, 0.0, 0.0], Action::with1(DEC_X, 0.5));
    assert_eq!(a.obs.as_slice(), &[0.5, 0.5, 0.0, 0.0]);
    assert_eq!(a.reward, -5.0);
    let a = step_from(&mut env, [0.5, 0.5, 0.3, 0.0], Action::with1(ACC_NONE, 0.9));
    assert_eq!(a.obs[2], 0.3 * 0.995);
    assert_eq!(a.reward, -1.0);
}

#[test]
fn horizon_truncates_and_reset_restarts_the_count() {
    let config = PinballConfig {
        horizon: 3,
        ..Default::default()
    };
    let mut env = Pinball::new(config).unwrap();
    let mut rng = rng();
    env.reset(&mut rng);
    let flags: Vec<(bool, bool)> = (0..4)
        .map(|_| {
            let s = env.step(&Action::new(ACC_NONE), &mut rng);
            (s.terminated, s.truncated)
        })
        .collect();
    assert_eq!(
        flags,
        [(false, false), (false, false), (false, true), (false, true)]
    );
    env.reset(&mut rng);
    assert_eq!(env.steps(), 0);
    assert!(!env.step(&Action::new(ACC_NONE), &mut rng).truncated);
}

#[test]
fn the_rng_is_never_drawn() {
    let mut env = reference_env();
    let mut a = Pcg32::new(1, 2);
    let before = a.clone();
    env.reset(&mut a);
    for act in section7_actions() {
        env.step(&act, &mut a);
    }
    assert_eq!(a, before);
}

#[test]
fn reset_from_validates_the_start() {
    let mut env = reference_env();
    let mut rng = rng();
    env.reset(&mut rng);
    env.step(&Action::with1(DEC_Y, -1.0), &mut rng);
    let (state, steps) = (env.state(), env.steps());
    let cases: [(&[f64], StartError); 8] = [
        (
            &[0.5, 0.5, 0.0],
            StartError::WrongLength {
                expected: 4,
                got: 3,
            },
        ),
        (
            &[0.5, 0.5, 0.0, 0.0, 0.0],
            StartError::WrongLength {
                expected: 4,
                got: 5,
            },
        ),
        (&[1.5, 0.5, 0.0, 0.0], StartError::OutOfBounds(0)),
        (&[0.5, -0.1, 0.0, 0.0], StartError::OutOfBounds(1)),
        (&[0.5, 0.5, f64::NAN, 0.0], StartError::OutOfBounds(2)),
        (&[0.5, 0.5, 0.0, 2.5], StartError::OutOfBounds(3)),
        // Centre inside the left wall; centre outside but 0.015 from its edge.
        (&[0.005, 0.5, 0.0, 0.0], StartError::Blocked),
        (&[0.025, 0.5, 0.0, 0.0], StartError::Blocked),
    ];
    for (start, err) in cases {
        assert_eq!(env.reset_from(start, &mut rng), Err(err), "{start:?}");
        assert_eq!((env.state(), env.steps()), (state, steps));
    }
    // Inside the island (0.3 0.8 … 0.3 0.9).
    assert_eq!(
        env.reset_from(&[0.5, 0.85, 0.0, 0.0], &mut rng),
        Err(StartError::Blocked)
    );
    let obs = env.reset_from(&[0.031, 0.5, -2.0, 2.0], &mut rng).unwrap();
    assert_eq!(obs.as_slice(), &[0.031, 0.5, -2.0, 2.0]);
    assert_eq!(env.steps(), 0);
}

#[test]
fn spaces_id_and_accessors() {
    let env = reference_env();
    assert_eq!(env.id(), "Pinball-v0");
    let vars = env.observation_space().vars();
    let bounds: Vec<(f64, f64)> = vars.iter().map(|v| (v.low, v.high)).collect();
    assert_eq!(bounds, [(0.0, 1.0), (0.0, 1.0), (-2.0, 2.0), (-2.0, 2.0)]);
    let ranges: Vec<(f64, f64)> = env
        .action_space()
        .actions()
        .iter()
        .map(|a| {
            assert_eq!(a.params.len(), 1);
            (a.params[0].low, a.params[0].high)
        })
        .collect();
    assert_eq!(
        ranges,
        [(0.0, 1.0), (0.0, 1.0), (-1.0, 0.0), (-1.0, 0.0), (0.0, 0.0)]
    );
    let names: Vec<&str> = (0..6).map(Pinball::action_name).collect();
    assert_eq!(
        names,
        ["acc_x", "acc_y", "dec_x", "dec_y", "acc_none", "unknown"]
    );
    assert_eq!(env.polygons().len(), 10);
    assert_eq!(env.polygons()[6].vertices().len(), 6);
    assert_eq!(env.ball_radius(), 0.02);
    assert_eq!(env.target(), (0.9, 0.2, 0.04));
    assert_eq!(env.state(), [0.2, 0.9, 0.0, 0.0]);
    assert_eq!(env.config().horizon, 600);
}

#[test]
fn unknown_label_is_a_no_op() {
    let mut env = reference_env();
    let before = env.state();
    let step = env.step(&Action::new(5), &mut rng());
    assert_eq!(env.state(), before);
    assert_eq!(env.steps(), 0);
    assert_eq!(
        (step.reward, step.terminated, step.truncated),
        (0.0, false, false)
    );
}

#[test]
fn cfg_text_parses_to_the_default() {
    let parsed = PinballConfig::from_cfg_str(PINBALL_SIMPLE_SINGLE_CFG).unwrap();
    assert_eq!(parsed, PinballConfig::default());
    let with_comments = "# a comment\nstart 0.5 0.5 0.2 0.2\ntarget 0.9 0.9 0.05\n  \n\
                         polygon 0 0 0.1 0 0.1 0.1\n";
    let c = PinballConfig::from_cfg_str(with_comments).unwrap();
    assert_eq!(c.ball_radius, 0.01, "the reference's default radius");
    assert_eq!(c.start, [0.5, 0.5], "the first start pair");
    assert_eq!(c.target, [0.9, 0.9]);
    assert_eq!(c.target_radius, 0.05);
    assert_eq!(c.polygons.len(), 1);
    assert_eq!(c.horizon, 600);
}

#[test]
fn cfg_errors() {
    let base = "target 0.9 0.9 0.05\nstart 0.5 0.5\n";
    let with = |extra: &str| PinballConfig::from_cfg_str(&format!("{base}{extra}"));
    assert_eq!(with("walls 1 2\n"), Err(CfgError::UnknownKeyword(3)));
    assert_eq!(with("ball 0.0x2\n"), Err(CfgError::BadNumber(3)));
    assert_eq!(with("ball inf\n"), Err(CfgError::BadNumber(3)));
    assert_eq!(with("ball 0.02 0.03\n"), Err(CfgError::WrongCount(3)));
    assert_eq!(with("polygon 0 0 1\n"), Err(CfgError::WrongCount(3)));
    assert_eq!(with("polygon 0 0 1 1\n"), Err(CfgError::BadPolygon));
    let big: String = (0..13).map(|i| format!(" {i}.0 0.0")).collect();
    assert_eq!(
        with(&format!("polygon{big}\n")),
        Err(CfgError::TooManyVertices)
    );
    let many = "polygon 0 0 0.01 0 0.01 0.01\n".repeat(25);
    assert_eq!(with(&many), Err(CfgError::TooManyPolygons));
    assert_eq!(with("ball -0.02\n"), Err(CfgError::BadRadius));
    assert_eq!(
        with("polygon 0.4 0.4 0.6 0.4 0.6 0.6\n"),
        Err(CfgError::BadStart)
    );
    assert_eq!(
        PinballConfig::from_cfg_str("start 0.5 0.5\n"),
        Err(CfgError::MissingTarget)
    );
    assert_eq!(
        PinballConfig::from_cfg_str("target 0.9 0.9 0.05\n"),
        Err(CfgError::MissingStart)
    );
    let c = PinballConfig {
        horizon: 0,
        ..Default::default()
    };
    assert!(matches!(Pinball::new(c), Err(CfgError::ZeroHorizon)));
    assert_eq!(
        CfgError::BadNumber(3).to_string(),
        "line 3: not a finite number"
    );
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        /// From any free start, any actions keep the observation finite and inside its space.
        #[test]
        fn observations_stay_in_bounds(
            start in (0.03f64..0.97, 0.03f64..0.97, -2.0f64..2.0, -2.0f64..2.0),
            actions in proptest::collection::vec((0u8..5, -1.5f64..1.5), 1..60),
        ) {
            let mut env = reference_env();
            let mut rng = rng();
            let start = [start.0, start.1, start.2, start.3];
            prop_assume!(env.reset_from(&start, &mut rng).is_ok());
            for (label, p) in actions {
                let s = env.step(&Action::with1(label, p), &mut rng);
                prop_assert!(env.observation_space().contains(&s.obs), "{:?}", s.obs);
                if s.terminated {
                    break;
                }
            }
        }
    }
}
