//! PEARL policy firmware: embeds an exported policy blob (Office by default, Pinball with the
//! `pinball` feature), validates it with `Policy::from_bytes`, runs it against the domain
//! simulated on the device for a fixed number of seeded episodes through
//! `pearl_core::policy::rollout_f32` (the host's `pearl rollout` episode loop, each observation
//! rounded to `f32` and decided by `Policy::act_with_f32`, as on a device whose sensors give
//! `f32`), and prints over semihosting the report line, the stack high-water mark and the
//! per-decision cost. `scripts/firmware.sh` compares the line with the host's `f64` rollout.
//!
//! Arithmetic: `f32` on the hard-float Cortex-M4F build, Q16.16 on the Cortex-M0 build (or
//! with the `fixed` feature). Episodes and seed come from `PEARL_EPISODES` / `PEARL_SEED` at
//! build time (default 100 and 1).
//!
//! With the `learn` feature the firmware learns instead (module `learn`): PEARL-uniform on
//! Office from scratch, the host twin's lines, the learned policy and model written to the
//! host over semihosting.
#![no_std]
#![no_main]

use core::ptr::addr_of;

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
#[cfg(not(feature = "learn"))]
use envs::any::{Domain, DomainOptions};
use panic_semihosting as _;
#[cfg(not(feature = "learn"))]
use pearl_core::env::Env;
#[cfg(not(feature = "learn"))]
use pearl_core::policy::{self, Arith, Policy};

#[cfg(feature = "learn")]
mod learn;

#[cfg(all(feature = "pinball", feature = "rff"))]
compile_error!("features `pinball` and `rff` select different blobs: choose one");
#[cfg(all(feature = "learn", any(feature = "pinball", feature = "rff")))]
compile_error!("the `learn` build learns Office: no `pinball` or `rff`");
#[cfg(not(any(feature = "pinball", feature = "rff", feature = "learn")))]
static BLOB: &[u8] = include_bytes!("../policies/office.bin");
#[cfg(all(feature = "pinball", not(feature = "learn")))]
static BLOB: &[u8] = include_bytes!("../policies/pinball.bin");
/// Office PEARL-flexible with RFF splits (format version 3, as every committed blob).
#[cfg(all(feature = "rff", not(any(feature = "pinball", feature = "learn"))))]
static BLOB: &[u8] = include_bytes!("../policies/office_rff.bin");

/// A decimal `u32` from a build-time variable, or `default`.
const fn parse_u32(s: Option<&str>, default: u32) -> u32 {
    let Some(s) = s else { return default };
    let b = s.as_bytes();
    let mut i = 0;
    let mut v = 0u32;
    while i < b.len() {
        assert!(
            b[i].is_ascii_digit(),
            "PEARL_EPISODES, PEARL_SEED and PEARL_LEARN_* must be decimal"
        );
        v = v * 10 + (b[i] - b'0') as u32;
        i += 1;
    }
    v
}

#[cfg(not(feature = "learn"))]
const EPISODES: u32 = parse_u32(option_env!("PEARL_EPISODES"), 100);
#[cfg(not(feature = "learn"))]
const SEED: u64 = parse_u32(option_env!("PEARL_SEED"), 1) as u64;
#[cfg(not(feature = "learn"))]
const ARITH: Arith = if cfg!(any(feature = "fixed", not(target_abi = "eabihf"))) {
    Arith::Fixed
} else {
    Arith::F32
};
/// cortex-m-rt's `paint-stack` pattern.
const PAINT: u32 = 0xCCCC_CCCC;

unsafe extern "C" {
    static _stack_start: u32;
    static _stack_end: u32;
}

/// Bytes of stack ever used: the painted region from `_stack_end` (lowest address) up to the
/// first overwritten word.
fn stack_high_water() -> u32 {
    let top = addr_of!(_stack_start) as usize;
    let mut p = addr_of!(_stack_end) as usize;
    while p < top {
        // SAFETY: [_stack_end, _stack_start) is the stack region of RAM, word aligned.
        if unsafe { core::ptr::read_volatile(p as *const u32) } != PAINT {
            break;
        }
        p += 4;
    }
    (top - p) as u32
}

/// SysTick ticks of `n` decisions on states drawn uniformly from the policy's state space,
/// minus the ticks of drawing the states alone, for observations given in `f64`
/// (`Policy::act_with`) and in `f32` (`Policy::act_with_f32`, the rollout's path; the states
/// are the same draws rounded to `f32`, rounded in both the timed and the baseline loop). Under
/// `-icount shift=0` one instruction is one nanosecond of virtual time, and SysTick runs at the
/// core clock (25 MHz on mps2-an386, 16 MHz on microbit), so instructions = ticks · 10⁹ / f.
#[cfg(all(feature = "bench", not(feature = "learn")))]
fn bench(policy: &Policy<'_>, n: u32) -> [u32; 2] {
    use cortex_m::peripheral::syst::SystClkSource;
    use pearl_core::apt::Sampling;
    use pearl_core::rng::Pcg32;
    let Some(p) = cortex_m::Peripherals::take() else {
        return [0, 0];
    };
    let mut syst = p.SYST;
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(0x00ff_ffff);
    syst.clear_current();
    syst.enable_counter();
    // (with_act, f32 observations)
    let time = |with_act: bool, f32_obs: bool| {
        let mut rng = Pcg32::new(99, 1);
        let mut sink = 0u32;
        let start = cortex_m::peripheral::SYST::get_current();
        for _ in 0..n {
            let obs = [rng.next_f64(), rng.next_f64(), 0.0, 1.0];
            if f32_obs {
                let obs = obs.map(|x| x as f32);
                if with_act {
                    let a = policy.act_with_f32(&obs, ARITH, Sampling::Midpoint, None);
                    sink = sink.wrapping_add(u32::from(a.label));
                } else {
                    sink = sink.wrapping_add(obs[0].to_bits() ^ obs[1].to_bits());
                }
            } else if with_act {
                let a = policy.act_with(&obs, ARITH, Sampling::Midpoint, None);
                sink = sink.wrapping_add(u32::from(a.label));
            } else {
                sink = sink.wrapping_add(obs[0].to_bits() as u32);
            }
        }
        let end = cortex_m::peripheral::SYST::get_current();
        core::hint::black_box(sink);
        start.wrapping_sub(end) & 0x00ff_ffff
    };
    let f64_obs = time(true, false).saturating_sub(time(false, false));
    let f32_obs = time(true, true).saturating_sub(time(false, true));
    [f64_obs, f32_obs]
}

/// Runs the rollout on the environment the blob names (its tag and settings decoded by
/// `envs::any`, as the host's `pearl rollout` decodes them).
#[cfg(not(feature = "learn"))]
fn run(policy: &Policy<'_>) -> Result<(), &'static str> {
    let opts =
        DomainOptions::from_settings(policy.settings()).ok_or("malformed domain settings")?;
    let _ = opts;
    let report = match Domain::from_tag(policy.domain()) {
        #[cfg(not(feature = "pinball"))]
        Some(Domain::Office) => {
            let mut cfg = envs::office::OfficeConfig::default();
            if !opts.noise {
                cfg.slip_prob = 0.0;
            }
            let mut env = envs::office::Office::new(cfg);
            if !policy.matches(env.observation_space(), env.action_space()) {
                return Err("the policy's spaces are not Office's");
            }
            policy::rollout_f32(policy, &mut env, EPISODES, SEED, ARITH)
        }
        #[cfg(feature = "pinball")]
        Some(Domain::Pinball) => {
            let mut env = envs::pinball::Pinball::new(envs::pinball::PinballConfig::default())
                .map_err(|_| "pinball configuration")?;
            if !policy.matches(env.observation_space(), env.action_space()) {
                return Err("the policy's spaces are not Pinball's");
            }
            policy::rollout_f32(policy, &mut env, EPISODES, SEED, ARITH)
        }
        _ => return Err("this firmware does not simulate the policy's domain"),
    };
    hprintln!("{}", report);
    #[cfg(feature = "bench")]
    {
        let [f64_obs, f32_obs] = bench(policy, 10_000);
        hprintln!(
            "bench: {} SysTick ticks for 10000 decisions (f64 observations)",
            f64_obs
        );
        hprintln!(
            "bench: {} SysTick ticks for 10000 decisions (f32 observations)",
            f32_obs
        );
    }
    Ok(())
}

#[cfg(feature = "learn")]
#[entry]
fn main() -> ! {
    let code = match learn::run() {
        Ok(()) => debug::EXIT_SUCCESS,
        Err(e) => {
            hprintln!("error: {}", e);
            debug::EXIT_FAILURE
        }
    };
    let room = addr_of!(_stack_start) as usize - addr_of!(_stack_end) as usize;
    hprintln!(
        "stack high-water mark: {} bytes of the {} bytes of RAM left for the stack",
        stack_high_water(),
        room
    );
    debug::exit(code);
    loop {
        cortex_m::asm::wfi();
    }
}

#[cfg(not(feature = "learn"))]
#[entry]
fn main() -> ! {
    hprintln!(
        "pearl-firmware: {} blob {} bytes, arithmetic {}, seed {}",
        if cfg!(feature = "pinball") {
            "pinball"
        } else if cfg!(feature = "rff") {
            "office (rff)"
        } else {
            "office"
        },
        BLOB.len(),
        match ARITH {
            Arith::F32 => "f32",
            Arith::Fixed => "fixed",
        },
        SEED
    );
    let code = match Policy::from_bytes(BLOB) {
        Ok(policy) => {
            hprintln!(
                "policy: {} nodes, {} leaves, depth {}",
                policy.num_nodes(),
                policy.num_leaves(),
                policy.depth()
            );
            match run(&policy) {
                Ok(()) => debug::EXIT_SUCCESS,
                Err(e) => {
                    hprintln!("error: {}", e);
                    debug::EXIT_FAILURE
                }
            }
        }
        Err(e) => {
            hprintln!("error: policy blob: {}", e);
            debug::EXIT_FAILURE
        }
    };
    hprintln!("stack high-water mark: {} bytes", stack_high_water());
    debug::exit(code);
    loop {
        cortex_m::asm::wfi();
    }
}
