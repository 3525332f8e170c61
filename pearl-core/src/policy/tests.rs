//! Tests of the arithmetic shortcuts and the Q16.16 conversions. (The `f32` observation path
//! against the `f64` one on the firmware's committed policies is in the repository's
//! `tests/tests/policy_f32.rs`: the blobs are not part of this package.)

use super::arith::{Num, fix_bits_to_f64};
use super::*;
use crate::math::{Fix, Value};
use crate::rng::Pcg32;

fn check_fix_of_f32(bits: u32) {
    let x = f32::from_bits(bits);
    assert_eq!(
        fix_of_f32(x).to_bits(),
        <Fix as Value>::from_f32(x).to_bits(),
        "f32 bits {bits:08x} ({x:e})"
    );
}

#[test]
fn fix_of_f32_is_the_fixed_crates_conversion() {
    // Every exponent and sign with a strided sweep of the mantissas, plus the patterns next to
    // every Q16.16 rounding boundary of the exponents that round (ties, just below, just above).
    for bits in (0..=u32::MAX).step_by(997) {
        check_fix_of_f32(bits);
    }
    for sign in [0u32, 1 << 31] {
        for e in 100u32..=160 {
            for low in 0..64u32 {
                for top in [0u32, 0x40_0000, 0x7f_ffc0] {
                    check_fix_of_f32(sign | e << 23 | top | low);
                }
            }
            // Exact ties: a single bit set below the Q16.16 point, with odd and even units.
            for k in 0..23u32 {
                for unit in [0u32, 1 << 22, 3 << 21] {
                    check_fix_of_f32(sign | e << 23 | unit | (1 << k));
                    check_fix_of_f32(sign | e << 23 | unit | (1 << k) | (1 << (k + 1).min(22)));
                }
            }
        }
    }
    for x in [
        0.0f32,
        -0.0,
        32_767.998,
        32_768.0,
        -32_768.0,
        -32_768.01,
        1e-30,
        f32::MAX,
    ] {
        check_fix_of_f32(x.to_bits());
    }
    for bits in [
        0x7f80_0000,
        0xff80_0000,
        0x7fc0_0000,
        0xffc0_0001,
        1,
        0x8000_0001,
    ] {
        check_fix_of_f32(bits);
    }
}

/// All 2³² patterns (about a minute in release): `cargo test --release -p pearl-core
/// fix_of_f32_exhaustive -- --ignored`.
#[test]
#[ignore]
fn fix_of_f32_exhaustive() {
    for bits in 0..=u32::MAX {
        check_fix_of_f32(bits);
    }
}

#[test]
fn fix_bits_to_f64_is_exact_scaling() {
    let mut rng = Pcg32::new(7, 1);
    let edges = [
        0,
        1,
        -1,
        2,
        65_536,
        -65_536,
        i32::MAX,
        i32::MIN,
        i32::MIN + 1,
    ];
    for bits in edges
        .into_iter()
        .chain((0..100_000).map(|_| rng.next_u32() as i32))
    {
        let want = bits as f64 * (1.0 / 65_536.0);
        assert_eq!(fix_bits_to_f64(bits).to_bits(), want.to_bits(), "{bits}");
    }
}

#[test]
fn midpoints_are_the_f64_formula_bit_for_bit() {
    let mut rng = Pcg32::new(8, 1);
    let draw = |rng: &mut Pcg32| -> f32 {
        match rng.below(4) {
            // Any finite pattern (wild exponents, subnormals).
            0 => {
                let x = f32::from_bits(rng.next_u32());
                if x.is_finite() { x } else { 1.0 }
            }
            1 => rng.next_f32(),
            2 => rng.next_f32() * 20.0 - 10.0,
            _ => f32::from_bits(rng.below(1 << 24)),
        }
    };
    for i in 0..400_000 {
        let (mut lo, mut hi) = (draw(&mut rng), draw(&mut rng));
        if i % 3 == 0 {
            hi = lo;
        }
        if lo > hi {
            core::mem::swap(&mut lo, &mut hi);
        }
        let want = (f64::from(lo) + f64::from(hi)) * 0.5;
        assert_eq!(
            <f32 as Num>::midpoint(lo, hi).to_bits(),
            want.to_bits(),
            "{lo:e} {hi:e}"
        );
        let (a, b) = (fix_of_f32(lo), fix_of_f32(hi));
        let old = ((i64::from(a.to_bits()) + i64::from(b.to_bits())) >> 1) as f64 / 65_536.0;
        assert_eq!(
            <Fix as Num>::midpoint(a, b).to_bits(),
            old.to_bits(),
            "{a} {b}"
        );
    }
    for (lo, hi) in [
        (f32::MAX, f32::MAX),
        (-f32::MAX, f32::MAX),
        (1e-45, 1e-45),
        (-0.0, 0.0),
    ] {
        let want = (f64::from(lo) + f64::from(hi)) * 0.5;
        assert_eq!(<f32 as Num>::midpoint(lo, hi).to_bits(), want.to_bits());
    }
}

#[test]
fn fixed_values_of_an_f64_and_of_its_f32_differ_only_at_a_rounding_tie() {
    // The Q16.16 conversion of x and of x as f32 differ by one unit at most, and only when
    // x as f32 is exactly halfway between two Q16.16 values (|x| < 256).
    let mut rng = Pcg32::new(11, 1);
    let mut differ = 0u32;
    for _ in 0..1_000_000 {
        let x = rng.next_f64() * 2.0 - 1.0;
        let (a, b) = (<Fix as Value>::from_f64(x), fix_of_f32(x as f32));
        if a != b {
            differ += 1;
            assert_eq!((a.to_bits() - b.to_bits()).abs(), 1, "{x}");
            let scaled = f64::from(x as f32) * 131_072.0;
            assert!(
                scaled == scaled.trunc() && scaled as i64 % 2 != 0,
                "{x}: not at a tie"
            );
        }
    }
    std::eprintln!("Q16.16 conversions that differ of 1 000 000 on [-1, 1): {differ}");
    // About 2^(k−8) of the values of [2^k, 2^(k+1)): ~1/512 on [0.5, 1), ~1/1024 of the rest.
    assert!((500..4_000).contains(&differ), "{differ}");
}
