#!/usr/bin/env bash
# The project's whole check, as the README states it and as CI runs it:
# format, lints, tests, the no_std core on two Cortex-M targets, docs without warnings, packages.
set -euo pipefail
cd "$(dirname "$0")/.."

step() { printf '\n==> %s\n' "$*"; }

# Disk: the whole check builds about 7 GB under the target folder. Under CI (CI set), which builds
# once from a fresh clone, incremental caches are not written and each step's build folder that
# no later step reads is removed after it (ci_drop); a local run keeps them for the next run.
if [ -n "${CI:-}" ]; then
    export CARGO_INCREMENTAL=0
fi
ci_drop() {
    if [ -n "${CI:-}" ]; then
        rm -rf "$@"
    fi
}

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

step "firmware under QEMU (Cortex-M4F f32 and Q16.16, Cortex-M0 Q16.16): checksums equal to the host's; Office learned on the Cortex-M4F (f32 and Q16.16): lines and files equal to the host twin's"
HOST_TARGET_DIR="${CARGO_TARGET_DIR:-$PWD/target}" bash scripts/firmware.sh
ci_drop target/firmware

step "Slurm: a one-node slurmctld + slurmd here (slurm-wlm and munge installed when missing; root only) runs 2 array tasks x 2 trials of Office through scripts/slurm/grid.sh; the merged shards equal a local run bit for bit"
if [ -n "${PEARL_SKIP_SLURM:-}" ]; then
    echo "skipped (PEARL_SKIP_SLURM is set)"
else
    bash scripts/slurm/test.sh
fi

step "fuzz targets build (cargo-fuzz itself needs nightly; this checks they compile, warnings denied)"
RUSTFLAGS="-D warnings" cargo check --locked --manifest-path fuzz/Cargo.toml \
    --target-dir "${CARGO_TARGET_DIR:-target}/fuzz-check"
ci_drop "${CARGO_TARGET_DIR:-target}/fuzz-check"

step "Python bindings (python/, not a workspace member): clippy, wheel by maturin, pytest in a fresh venv"
# The venv and the build live under the target directory; nothing is written into python/.
# The tests compare with the `pearl` binary the workspace tests built (target/release/pearl).
(
    T="${CARGO_TARGET_DIR:-$PWD/target}"
    export CARGO_TARGET_DIR="$T" PYTHONDONTWRITEBYTECODE=1 PEARL_BIN="$T/release/pearl"
    cargo fmt --manifest-path python/Cargo.toml -- --check
    cargo clippy --locked --manifest-path python/Cargo.toml --all-targets -- -D warnings
    cargo build --release -p pearl-host --bin pearl
    rm -rf "$T/python-venv" "$T/python-wheels"
    python3 -m venv "$T/python-venv"
    "$T/python-venv/bin/pip" install -q maturin gymnasium numpy pandas pytest
    "$T/python-venv/bin/maturin" build --locked --release -q -m python/Cargo.toml \
        -i "$T/python-venv/bin/python" -o "$T/python-wheels"
    "$T/python-venv/bin/pip" install -q "$T"/python-wheels/pearl_rs-*.whl
    # Run from outside python/ so that the installed package is tested, not the source folder;
    # pytest's exit 5 (no tests collected) fails the step like any other non-zero exit.
    cd "$T" && "$T/python-venv/bin/pytest" -q -p no:cacheprovider "$OLDPWD/python/tests"
)
ci_drop "${CARGO_TARGET_DIR:-target}/python-venv"

step "docs without warnings"
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps

step "crates.io packages (pearl-core, pearl-envs, pearl-baselines, pearl-host), each built from its .crate"
# Fails on what a crates.io user would hit: a file the crate needs outside its package (an
# include_str! path, a readme), a path dependency without a version, a build that changes the
# sources. Workspace members are packaged together (pearl-envs and pearl-host are verified
# against the just-packaged pearl-core and pearl-envs), offline, with the committed Cargo.lock
# (--locked); everything is written under the target directory (target/package), nothing into
# the source tree. --allow-dirty only lets a checkout with uncommitted edits run the check.
# Two caches are cleared first. Cargo
# takes a registry crate's sources as immutable. The just-packaged crates come from a temporary
# registry (PKG_DIR/tmp-registry), are unpacked into $CARGO_HOME/registry/src/-<hash of that
# path>/ and compiled as registry crates. So a version unpacked or compiled by an earlier run
# (the same 0.1.0 with other sources) would be used again without a look at its files. Remove
# those unpacked copies of pearl's own crates (only there: the unnamed registries' folders start
# with "-"; crates.io's are untouched) and the debug build fingerprints of pearl's crates (the
# verification builds there; pearl's own crates are rebuilt, nothing else).
TARGET="${CARGO_TARGET_DIR:-$PWD/target}"
PKG_DIR="$TARGET/package"
rm -rf "${CARGO_HOME:-$HOME/.cargo}"/registry/src/-*/pearl-*-0.1.0 "$TARGET"/debug/.fingerprint/pearl-* "$PKG_DIR"
cargo package -p pearl-core -p pearl-envs -p pearl-baselines -p pearl-host --offline --locked --allow-dirty
# And each package's tests, examples and benches build from what the .crate holds (a test that
# include_bytes! a file of the repository outside the crate fails here). The unpacked packages
# find each other through a [patch] (they are not on crates.io yet); pearl-core's integration
# tests need its `alloc` feature from a package (the repository's self dev-dependency is
# path-only and not published). Only that they build is checked, so without debug information
# (it would triple the folder's size).
for crate in pearl-core pearl-envs pearl-baselines pearl-host; do
    (
        cd "$PKG_DIR/$crate-0.1.0"
        features=()
        [ "$crate" = pearl-core ] && features=(--features alloc,policy-rff)
        CARGO_PROFILE_DEV_DEBUG=0 cargo test --offline --no-run --all-targets "${features[@]}" \
            --config "patch.crates-io.pearl-core.path=\"$PKG_DIR/pearl-core-0.1.0\"" \
            --config "patch.crates-io.pearl-envs.path=\"$PKG_DIR/pearl-envs-0.1.0\"" \
            --config "patch.crates-io.pearl-baselines.path=\"$PKG_DIR/pearl-baselines-0.1.0\"" \
            --target-dir "$TARGET/package-tests" -q
    )
done

echo
echo "all checks passed"
