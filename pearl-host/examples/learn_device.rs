//! The host twin of the firmware's `learn` build (`pearl_host::device_learn`): learns Office
//! with PEARL-uniform in `f32` from scratch with the device's capacities and seed, prints the
//! lines the device prints, and writes the device's two files.
//!
//! ```text
//! cargo run --release -p pearl-host --example learn_device -- --episodes 1000 --seed 1 --out DIR
//! ```
//!
//! prints one `eval …` line per greedy evaluation, the `learned …` summary and a `dump …` line
//! (sizes and CRC-32 of the two files), and writes `DIR/trial_<seed>/policy.bin` (read by
//! `pearl rollout`) and `DIR/trial_<seed>/model.bin` (read by `pearl tree DIR --trial <seed>`).
//! `--fixed` learns in Q16.16 (the firmware's `learn fixed` build).
//! `--nodes`, `--actions`, `--memo`, `--traces` and `--candidates` change the capacity
//! (default `envs::learn::DEVICE_CAPACITY`, as the firmware's `PEARL_LEARN_*` build variables
//! do); `--out` is optional.

use std::path::PathBuf;
use std::process::ExitCode;

use envs::learn::DEVICE_CAPACITY;
use pearl_host::device_learn::{learn, learn_with};

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<(), String> {
    let mut episodes = 1_000u32;
    let mut seed = 1u64;
    let mut cap = DEVICE_CAPACITY;
    let mut out: Option<PathBuf> = None;
    let mut fixed = false;
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        if flag == "--fixed" {
            fixed = true;
            continue;
        }
        let value = args.next().ok_or_else(|| format!("{flag} needs a value"))?;
        let num = |v: &str| {
            v.parse::<u64>()
                .map_err(|_| format!("{flag} {v}: not a non-negative integer"))
        };
        match flag.as_str() {
            "--episodes" => {
                episodes = u32::try_from(num(&value)?)
                    .map_err(|_| format!("--episodes {value}: too large"))?
            }
            "--seed" => seed = num(&value)?,
            "--nodes" => cap.nodes = num(&value)? as usize,
            "--actions" => cap.actions = num(&value)? as usize,
            "--memo" => cap.memo = num(&value)? as usize,
            "--traces" => cap.traces = num(&value)? as usize,
            "--candidates" => cap.candidates = num(&value)? as usize,
            "--out" => out = Some(PathBuf::from(value)),
            other => {
                return Err(format!(
                    "unknown argument `{other}` (flags: --episodes --seed --nodes --actions \
                     --memo --traces --candidates --out --fixed)"
                ));
            }
        }
    }
    let run = if fixed {
        learn_with::<pearl_core::math::Fix>(episodes, seed, &cap)?
    } else {
        learn(episodes, seed, &cap)?
    };
    for line in &run.lines {
        println!("{line}");
    }
    // The CRC-32 of each file is its trailer (the device prints the same).
    let trailer = |b: &[u8]| {
        let n = b.len().saturating_sub(4);
        b.get(n..)
            .and_then(|t| <[u8; 4]>::try_from(t).ok())
            .map_or(0, u32::from_le_bytes)
    };
    println!(
        "dump policy.bin bytes={} crc32={:08x} model.bin bytes={} crc32={:08x}",
        run.policy.len(),
        trailer(&run.policy),
        run.model.len(),
        trailer(&run.model)
    );
    if let Some(dir) = out {
        let trial = dir.join(format!("trial_{seed}"));
        std::fs::create_dir_all(&trial).map_err(|e| format!("create {}: {e}", trial.display()))?;
        for (name, bytes) in [("policy.bin", &run.policy), ("model.bin", &run.model)] {
            let path = trial.join(name);
            std::fs::write(&path, bytes).map_err(|e| format!("write {}: {e}", path.display()))?;
        }
    }
    Ok(())
}
