//! `Policy::from_bytes` on arbitrary bytes must return (never panic, read out of bounds or
//! loop), and a blob it accepts must act on arbitrary observations without panicking, with a
//! label in range and finite parameters. The input is tried as it is (versions 1 and 2, and the
//! checksum check of version 3) and with a recomputed CRC-32 trailer (so that the fuzzer reaches
//! the validation of version-3 blobs behind the checksum).
//!
//! ```text
//! cd fuzz && RUSTC_BOOTSTRAP=1 cargo fuzz run policy_from_bytes -- -max_total_time=300
//! ```
#![no_main]

use libfuzzer_sys::fuzz_target;
use pearl_core::apt::Sampling;
use pearl_core::checksum::crc32;
use pearl_core::policy::{Arith, Policy};
use pearl_core::rng::Pcg32;

fn exercise(data: &[u8], obs: &[f64; 4]) {
    if let Ok(p) = Policy::from_bytes(data) {
        let mut rng = Pcg32::new(data.len() as u64, 1);
        for arith in [Arith::F32, Arith::Fixed] {
            for s in [Sampling::Midpoint, Sampling::Uniform] {
                let a = p.act_with(obs, arith, s, Some(&mut rng));
                assert!(usize::from(a.label) < p.n_labels());
                assert!(a.params.iter().all(|x| x.is_finite()));
            }
            assert!(p.leaf_action(p.leaf_of(obs, arith)).is_some());
        }
    }
}

fuzz_target!(|data: &[u8]| {
    // The last up to 32 bytes double as four observation values.
    let mut obs = [0.0f64; 4];
    for (i, o) in obs.iter_mut().enumerate() {
        let at = data.len().saturating_sub(8 * (i + 1));
        if let Some(b) = data.get(at..at + 8) {
            *o = f64::from_le_bytes(b.try_into().unwrap());
        }
    }
    exercise(data, &obs);
    let mut sealed = data.to_vec();
    sealed.extend_from_slice(&crc32(data).to_le_bytes());
    exercise(&sealed, &obs);
});
