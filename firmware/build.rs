//! Puts `memory.x` where the linker finds it, and rebuilds when a policy blob changes.
use std::env;
use std::fs;
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    // Pinball's environment (its polygon table, ~5.5 KB, and the constructor's temporaries)
    // needs more than the 16 KiB of RAM that both machines have at 0x2000_0000 by default;
    // mps2-an386 has 4 MiB there, so the Pinball build links against 256 KiB of RAM.
    let memory = if env::var_os("CARGO_FEATURE_PINBALL").is_some() {
        fs::read_to_string("ld/memory.x")
            .expect("read memory.x")
            .replace("LENGTH = 16K", "LENGTH = 256K")
    } else {
        fs::read_to_string("ld/memory.x").expect("read memory.x")
    };
    fs::write(out.join("memory.x"), memory).expect("write memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=ld/memory.x");
    println!("cargo:rerun-if-changed=policies/office.bin");
    println!("cargo:rerun-if-changed=policies/pinball.bin");
    println!("cargo:rerun-if-env-changed=PEARL_EPISODES");
    println!("cargo:rerun-if-env-changed=PEARL_SEED");
    println!("cargo:rustc-link-arg=-Tlink.x");
}
