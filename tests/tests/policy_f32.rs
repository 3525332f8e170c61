//! The `f32` observation path of [`Policy`] (what a Cortex-M4F feeds it) against the `f64` one
//! on the firmware's committed policies (`firmware/policies`): the same decisions in `f32`
//! arithmetic, and in Q16.16 only where a value converts differently.

use pearl_core::apt::Sampling;
use pearl_core::math::{Fix, Value};
use pearl_core::policy::{Arith, Policy, fix_of_f32};
use pearl_core::rng::Pcg32;

static OFFICE: &[u8] = include_bytes!("../../firmware/policies/office.bin");
static PINBALL: &[u8] = include_bytes!("../../firmware/policies/pinball.bin");
static OFFICE_RFF: &[u8] = include_bytes!("../../firmware/policies/office_rff.bin");

/// Observations spread over the policy's state space (and 10 % beyond its bounds), as `f64`
/// and as the `f32` a device would hold.
fn observations(p: &Policy<'_>, n: usize, seed: u64) -> impl Iterator<Item = [f64; 8]> {
    let mut rng = Pcg32::new(seed, 3);
    let vars: [(f64, f64); 8] = core::array::from_fn(|v| {
        p.var_bounds(v)
            .map_or((0.0, 0.0), |(lo, hi)| (lo.into(), hi.into()))
    });
    (0..n).map(move |_| {
        core::array::from_fn(|v| {
            let (lo, hi) = vars[v];
            let w = hi - lo;
            lo - 0.1 * w + 1.2 * w * rng.next_f64()
        })
    })
}

fn as_f32(o: &[f64]) -> [f32; 8] {
    core::array::from_fn(|i| o.get(i).map_or(0.0, |&x| x as f32))
}

/// The `f32` observation path against the `f64` one on `blob`: identical actions under
/// [`Arith::F32`] always; under [`Arith::Fixed`], returns how many states decided differently,
/// and asserts every such state has a value whose Q16.16 conversion differs between the paths.
fn f32_path_against_f64(blob: &[u8], seed: u64) -> usize {
    let p = Policy::from_bytes(blob).unwrap();
    let n = p.n_vars();
    let mut fixed_diffs = 0;
    for o in observations(&p, 20_000, seed) {
        let (o64, o32) = (&o[..n], as_f32(&o));
        let o32 = &o32[..n];
        assert_eq!(p.act_f32(o32), p.act(o64));
        assert_eq!(p.leaf_of_f32(o32, Arith::F32), p.leaf_of(o64, Arith::F32));
        for sampling in [Sampling::Uniform, Sampling::Midpoint] {
            let (mut r1, mut r2) = (Pcg32::new(seed, 9), Pcg32::new(seed, 9));
            let a = p.act_with_f32(o32, Arith::F32, sampling, Some(&mut r1));
            assert_eq!(a, p.act_with(o64, Arith::F32, sampling, Some(&mut r2)));
        }
        let fx = p.act_with_f32(o32, Arith::Fixed, Sampling::Midpoint, None);
        if fx != p.act_with(o64, Arith::Fixed, Sampling::Midpoint, None) {
            fixed_diffs += 1;
            let converted_apart = o64
                .iter()
                .zip(o32)
                .any(|(&x, &y)| <Fix as Value>::from_f64(x) != fix_of_f32(y));
            assert!(
                converted_apart,
                "{o64:?}: the Q16.16 paths differ on equal values"
            );
        }
    }
    fixed_diffs
}

#[test]
fn the_f32_observation_path_decides_as_the_f64_path() {
    let office = f32_path_against_f64(OFFICE, 1);
    let pinball = f32_path_against_f64(PINBALL, 2);
    eprintln!("Q16.16 decisions that differ of 20 000: office {office}, pinball {pinball}");
    // Rare in Q16.16 (module documentation): at most 1 state in 1 000.
    assert!(
        office <= 20 && pinball <= 20,
        "office {office}, pinball {pinball}"
    );
    let rff = f32_path_against_f64(OFFICE_RFF, 3);
    eprintln!("Q16.16 decisions that differ of 20 000: office_rff {rff}");
    assert!(rff <= 20, "office_rff {rff}");
}
