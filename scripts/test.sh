#!/usr/bin/env bash
# The project's whole check, as the README states it and as CI runs it:
# format, lints, tests, the no_std core on two Cortex-M targets, docs without warnings.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*"; }

step "toolchain targets and components"
rustup target add thumbv7em-none-eabihf thumbv6m-none-eabi >/dev/null
rustup component add rustfmt clippy >/dev/null 2>&1 || true

step "cargo fmt --check"
cargo fmt --all -- --check

step "clippy -D warnings"
cargo clippy --workspace --all-targets -- -D warnings

step "tests"
cargo test --workspace --release

step "pearl-core for thumbv7em-none-eabihf and thumbv6m-none-eabi"
cargo build -p pearl-core --no-default-features --target thumbv7em-none-eabihf
cargo build -p pearl-core --no-default-features --target thumbv6m-none-eabi

step "feature matrix (serde, defmt, policy-rff) and envs on a Cortex-M0"
cargo build -p pearl-core --features serde --target thumbv6m-none-eabi
cargo build -p pearl-core --features defmt --target thumbv7em-none-eabihf
cargo build -p pearl-core --features policy-rff --target thumbv6m-none-eabi
# The workspace tests enable policy-rff (through pearl-host); this checks the reader without it.
cargo test -p pearl-core --release --test policy_decode
cargo build -p pearl-envs --target thumbv6m-none-eabi

step "firmware under QEMU (Cortex-M4F f32 and Q16.16, Cortex-M0 Q16.16): checksums equal to the host's"
HOST_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}" bash scripts/firmware.sh

step "docs without warnings"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps

echo
echo "all checks passed"
