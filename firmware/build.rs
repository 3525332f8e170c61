//! Puts `memory.x` where the linker finds it, and rebuilds when a policy blob changes.
use std::env;
use std::fs;
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    // Pinball's environment (its polygon table, ~5.5 KB, and the constructor's temporaries)
    // needs more than the 16 KiB of RAM that both machines have at 0x2000_0000 by default;
    // mps2-an386 has 4 MiB there, so the Pinball build links against 256 KiB of RAM.
    let mut memory = fs::read_to_string("ld/memory.x").expect("read memory.x");
    if env::var_os("CARGO_FEATURE_PINBALL").is_some() {
        memory = memory.replace("LENGTH = 16K", "LENGTH = 256K");
    }
    // The RFF Office blob (227 KB) and its code exceed 256 KiB; mps2-an386 has 4 MiB of flash.
    if env::var_os("CARGO_FEATURE_RFF").is_some() {
        memory = memory.replace("LENGTH = 256K", "LENGTH = 1024K");
    }
    // The learner's arenas and stack: the `learn` build links against PEARL_LEARN_RAM_K KiB of
    // RAM, 256 by default (an nRF52840's; the default capacity fits it), up to the 4096 that
    // mps2-an386 has at 0x2000_0000. A capacity that does not fit fails the link
    // ("region `RAM' overflowed").
    if env::var_os("CARGO_FEATURE_LEARN").is_some() {
        let k = env::var("PEARL_LEARN_RAM_K").unwrap_or_else(|_| "256".into());
        let k: u32 = k
            .parse()
            .expect("PEARL_LEARN_RAM_K must be a decimal number of KiB");
        assert!(
            (16..=4096).contains(&k),
            "PEARL_LEARN_RAM_K must be 16 ..= 4096"
        );
        memory = memory.replace("LENGTH = 16K", &format!("LENGTH = {k}K"));
    }
    fs::write(out.join("memory.x"), memory).expect("write memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=ld/memory.x");
    println!("cargo:rerun-if-changed=policies/office.bin");
    println!("cargo:rerun-if-changed=policies/pinball.bin");
    println!("cargo:rerun-if-changed=policies/office_rff.bin");
    println!("cargo:rerun-if-env-changed=PEARL_EPISODES");
    println!("cargo:rerun-if-env-changed=PEARL_SEED");
    for v in ["NODES", "ACTIONS", "MEMO", "TRACES", "CANDIDATES", "RAM_K"] {
        println!("cargo:rerun-if-env-changed=PEARL_LEARN_{v}");
    }
    println!("cargo:rustc-link-arg=-Tlink.x");
}
