//! The seeded random generator: PCG32 (XSH-RR 64/32), one stream per trial.
//!
//! pearl-core owns its generator so that results never depend on another crate's value-stability
//! policy. The output is identical to `rand_pcg::Pcg32::new(state, stream)` (checked by a golden
//! test against that crate), on the host and on both Cortex-M targets. Every random draw of the
//! library goes through a [`Pcg32`] that the caller seeds and lends; nothing reads a clock or the
//! operating system.

/// The PCG multiplier (Knuth's MMIX LCG).
const MULTIPLIER: u64 = 6_364_136_223_846_793_005;

/// A PCG32 generator: 64-bit LCG state, 32-bit XSH-RR output, selectable stream.
#[derive(Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Pcg32 {
    state: u64,
    increment: u64,
}

impl Pcg32 {
    /// A generator seeded with `state` on stream `stream` (as `rand_pcg::Pcg32::new`).
    ///
    /// Different streams with the same state give unrelated sequences: pearl uses the trial index
    /// as the seed and a fixed stream per purpose (training, evaluation, environment).
    pub const fn new(state: u64, stream: u64) -> Self {
        let increment = (stream << 1) | 1;
        let mut pcg = Pcg32 { state, increment };
        pcg.state = pcg.state.wrapping_add(pcg.increment);
        pcg.step();
        pcg
    }

    /// A generator for purpose `stream` of trial `seed`, decorrelated by SplitMix64 mixing of the
    /// seed so that nearby seeds start far apart.
    pub const fn from_seed_stream(seed: u64, stream: u64) -> Self {
        Self::new(splitmix64(seed), stream)
    }

    #[inline]
    const fn step(&mut self) {
        self.state = self
            .state
            .wrapping_mul(MULTIPLIER)
            .wrapping_add(self.increment);
    }

    /// The next 32 uniformly distributed bits.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        let state = self.state;
        self.step();
        let rot = (state >> 59) as u32;
        let xsh = (((state >> 18) ^ state) >> 27) as u32;
        xsh.rotate_right(rot)
    }

    /// The next 64 bits: two 32-bit outputs, low word first (as `rand_core`'s
    /// `next_u64_via_u32`).
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let lo = u64::from(self.next_u32());
        let hi = u64::from(self.next_u32());
        (hi << 32) | lo
    }

    /// A uniform `f64` in `[0, 1)` with 53 random bits.
    #[inline]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform `f32` in `[0, 1)` with 24 random bits.
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
    }

    /// A uniform `f64` in `[low, high)` (`low` when the interval is empty).
    #[inline]
    pub fn uniform(&mut self, low: f64, high: f64) -> f64 {
        let u = self.next_f64();
        let x = low + (high - low) * u;
        if x < high { x } else { low }
    }

    /// A uniform integer in `0..n` without modulo bias (Lemire's method); `0` when `n == 0`.
    #[inline]
    pub fn below(&mut self, n: u32) -> u32 {
        if n == 0 {
            return 0;
        }
        let threshold = n.wrapping_neg() % n;
        loop {
            let m = u64::from(self.next_u32()) * u64::from(n);
            if (m as u32) >= threshold {
                return (m >> 32) as u32;
            }
        }
    }

    /// `true` with probability `p` (`p` outside `[0, 1]` is clamped).
    #[inline]
    pub fn bernoulli(&mut self, p: f64) -> bool {
        self.next_f64() < p
    }
}

/// FNV-1a 64-bit offset basis: the `h` to start [`fnv1a`] from.
pub const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

/// FNV-1a 64-bit: folds `bytes` into the running hash `h` (start from [`FNV_OFFSET`]). Used for
/// the concrete memo's keys, the rollout checksums and the host's configuration fingerprint.
#[inline]
pub fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(FNV_PRIME);
    }
    h
}

/// SplitMix64 finaliser, used to spread seeds.
pub const fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl rand_core::TryRng for Pcg32 {
    type Error = core::convert::Infallible;
    fn try_next_u32(&mut self) -> Result<u32, Self::Error> {
        Ok(self.next_u32())
    }
    fn try_next_u64(&mut self) -> Result<u64, Self::Error> {
        Ok(self.next_u64())
    }
    fn try_fill_bytes(&mut self, dst: &mut [u8]) -> Result<(), Self::Error> {
        for chunk in dst.chunks_mut(4) {
            let bytes = self.next_u32().to_le_bytes();
            chunk.copy_from_slice(&bytes[..chunk.len()]);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn golden_stream() {
        // PCG reference (pcg32-global demo, seed 42, stream 54): the first six outputs.
        let mut rng = Pcg32::new(42, 54);
        let got: [u32; 6] = core::array::from_fn(|_| rng.next_u32());
        assert_eq!(
            got,
            [
                0xa15c02b7, 0x7b47f409, 0xba1d3330, 0x83d2f293, 0xbfa4784b, 0xcbed606e
            ]
        );
    }

    #[test]
    fn matches_rand_pcg() {
        use rand_core::Rng;
        for (seed, stream) in [(0u64, 0u64), (1, 7), (u64::MAX, 12345), (99, 1 << 62)] {
            let mut ours = Pcg32::new(seed, stream);
            let mut theirs = rand_pcg::Pcg32::new(seed, stream);
            for _ in 0..1000 {
                assert_eq!(ours.next_u32(), theirs.next_u32());
            }
            assert_eq!(ours.next_u64(), theirs.next_u64());
        }
    }

    #[test]
    fn below_is_in_range_and_uniform_enough() {
        let mut rng = Pcg32::new(3, 4);
        let mut counts = [0u32; 5];
        for _ in 0..50_000 {
            counts[rng.below(5) as usize] += 1;
        }
        for c in counts {
            assert!((9_000..11_000).contains(&c), "{counts:?}");
        }
        assert_eq!(rng.below(0), 0);
        assert_eq!(rng.below(1), 0);
    }

    #[test]
    fn uniform_stays_in_half_open_interval() {
        let mut rng = Pcg32::new(5, 6);
        for _ in 0..10_000 {
            let x = rng.uniform(-0.05, 0.0);
            assert!((-0.05..0.0).contains(&x));
            let f = rng.next_f32();
            assert!((0.0..1.0).contains(&f));
        }
        assert_eq!(rng.uniform(2.0, 2.0), 2.0);
    }
}
