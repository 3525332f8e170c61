#!/usr/bin/env bash
# Builds the policy firmware for the Cortex-M4F (thumbv7em-none-eabihf, QEMU mps2-an386, f32)
# and the Cortex-M0 (thumbv6m-none-eabi, QEMU microbit, Q16.16 fixed point), runs each under
# QEMU (always inside `timeout`), runs the host rollout of the same blob, episodes and seed, and
# fails unless the report lines (success rate and action checksum) are identical.
#
#   scripts/firmware.sh            # Office on both targets; Pinball and Office RFF (f32 and
#                                  # Q16.16) on the M4F; then Office learned on the M4F
#   EPISODES=50 SEED=3 scripts/firmware.sh
#   LEARN_EPISODES=1000 LEARN_SEED=1 scripts/firmware.sh   # the learning run's budget and seed
#                                  # (LEARN_FIXED_EPISODES: the Q16.16 run's, default 600)
#   FIRMWARE_NO_LEARN=1 scripts/firmware.sh                # without the learning run
#   FIRMWARE_ONLY_LEARN=1 scripts/firmware.sh              # the learning run alone
#
# Needs qemu-system-arm and the two rustup targets. A missing qemu-system-arm is installed with
# apt-get, the least that runs these tests: no recommended packages (no GUI), and never removing
# an installed package (--no-remove: apt-get stops instead) unless told to: where the install
# would remove one (a newer qemu-utils, say), the script names it and stops, and goes on only
# with PEARL_APT_ALLOW_REMOVE=1 or under CI (CI set). Through sudo when not root, or, when sudo
# cannot run without a password, the exact command is printed and the script stops.
# Builds go under target/: every firmware build into one cargo target folder, target/firmware/build
# (the host-side build scripts and proc macros compile once, not once per firmware: about 250 MB
# each), the learning runs' files into target/firmware/<name>, the host's build into
# $HOST_TARGET_DIR (default target/firmware-host).
#
#   FIRMWARE_DRY_RUN=1 scripts/firmware.sh   # print the install command and build folders only
#                                            # (FIRMWARE_UID=1000 pretends not to be root)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
EPISODES=${EPISODES:-100}
PINBALL_EPISODES=${PINBALL_EPISODES:-20}
SEED=${SEED:-1}
QEMU_TIMEOUT=${QEMU_TIMEOUT:-300}
LEARN_EPISODES=${LEARN_EPISODES:-1500}
LEARN_FIXED_EPISODES=${LEARN_FIXED_EPISODES:-600}
LEARN_SEED=${LEARN_SEED:-4}
LEARN_TIMEOUT=${LEARN_TIMEOUT:-900}
FIRMWARE_TARGET_DIR=$ROOT/target/firmware
# One cargo target folder for all firmware builds; each build overwrites the ELF, which is run
# before the next build.
FIRMWARE_BUILD_DIR=$FIRMWARE_TARGET_DIR/build

APT_UPDATE=(apt-get update -qq)
APT_INSTALL=(apt-get install -y -qq --no-install-recommends --no-remove qemu-system-arm)
if [ "${FIRMWARE_UID:-$(id -u)}" -eq 0 ]; then
    SUDO=()
elif command -v sudo >/dev/null && sudo -n true 2>/dev/null; then
    SUDO=(sudo)
else
    SUDO=(none)
fi

install_qemu() {
    if [ "${SUDO[*]}" = none ]; then
        echo "qemu-system-arm is missing, and installing it needs root. Run:" >&2
        echo "  sudo ${APT_UPDATE[*]} && sudo DEBIAN_FRONTEND=noninteractive ${APT_INSTALL[*]}" >&2
        exit 1
    fi
    "${SUDO[@]}" "${APT_UPDATE[@]}"
    if "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive "${APT_INSTALL[@]}"; then
        return
    fi
    # apt-get refused because the install would remove a package (on some machines a newer
    # qemu-utils than Debian's qemu-system-arm accepts). Say which, and go on only when told to.
    local removed
    removed=$(apt-get install -s --no-install-recommends qemu-system-arm 2>/dev/null |
        awk '/^Remv/ {print $2}' | tr '\n' ' ')
    if [ -z "${CI:-}" ] && [ -z "${PEARL_APT_ALLOW_REMOVE:-}" ]; then
        echo "Installing qemu-system-arm would remove: ${removed:-(apt-get did not say)}" >&2
        echo "Run this script again with PEARL_APT_ALLOW_REMOVE=1 to allow that, or install" >&2
        echo "qemu-system-arm yourself." >&2
        exit 1
    fi
    echo "note: installing qemu-system-arm removes: ${removed:-(apt-get did not say)}" >&2
    "${SUDO[@]}" env DEBIAN_FRONTEND=noninteractive \
        "${APT_INSTALL[@]/--no-remove/--no-install-recommends}"
}

if [ -n "${FIRMWARE_DRY_RUN:-}" ]; then
    if [ "${SUDO[*]}" = none ]; then
        echo "install: (needs root) sudo ${APT_INSTALL[*]}"
    else
        echo "install: ${SUDO[*]}${SUDO[*]:+ }${APT_INSTALL[*]}"
    fi
    echo "firmware builds: $FIRMWARE_BUILD_DIR"
    echo "learning runs' files: $FIRMWARE_TARGET_DIR/<name>"
    echo "host build: ${HOST_TARGET_DIR:-$ROOT/target/firmware-host}"
    exit 0
fi

if ! command -v qemu-system-arm >/dev/null; then
    install_qemu
fi
for t in thumbv7em-none-eabihf thumbv6m-none-eabi; do
    rustup target list --installed | grep -qx "$t" || rustup target add "$t"
done

# The host side: `pearl rollout` once the CLI has it, else the example's rollout mode.
export CARGO_TARGET_DIR=${HOST_TARGET_DIR:-$ROOT/target/firmware-host}
cargo build -q --release -p pearl-host --bin pearl --example train_and_export --example learn_device
if "$CARGO_TARGET_DIR/release/pearl" rollout --help >/dev/null 2>&1; then
    HOST=("$CARGO_TARGET_DIR/release/pearl" rollout)
else
    HOST=("$CARGO_TARGET_DIR/release/examples/train_and_export" rollout)
fi

M4=(qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic
    -semihosting-config enable=on,target=native -kernel)
M0=(qemu-system-arm -cpu cortex-m0 -machine microbit -nographic
    -semihosting-config enable=on,target=native -kernel)
SIZE=$(ls ~/.rustup/toolchains/*/lib/rustlib/x86_64-unknown-linux-gnu/bin/llvm-size \
    /usr/lib/llvm-*/bin/llvm-size 2>/dev/null | head -1 || true)

fail=0
# run NAME TARGET FEATURES EPISODES FIXED QEMU...
run() {
    local name=$1 target=$2 features=$3 episodes=$4 fixed=$5
    shift 5
    local tdir=$FIRMWARE_BUILD_DIR
    local blob=firmware/policies/${name%%-*}.bin
    echo "== $name ($target${features:+, features $features})"
    (cd firmware && CARGO_TARGET_DIR=$tdir PEARL_EPISODES=$episodes PEARL_SEED=$SEED \
        cargo build -q --release --target "$target" ${features:+--features "$features"})
    local elf=$tdir/$target/release/pearl-firmware
    [ -n "$SIZE" ] && "$SIZE" "$elf" | tail -1 || true
    local out
    out=$(timeout "$QEMU_TIMEOUT" "$@" "$elf") || { echo "$out"; echo "FAIL: $name: QEMU exited $?"; fail=1; return; }
    echo "$out"
    local dev host
    dev=$(grep '^episodes=' <<<"$out" || true)
    host=$("${HOST[@]}" "$blob" --episodes "$episodes" --seed "$SEED" $fixed | grep '^episodes=' || true)
    echo "host: $host"
    if [ -n "$dev" ] && [ "$dev" = "$host" ]; then
        echo "OK: $name matches the host rollout"
    else
        echo "FAIL: $name: device '$dev' != host '$host'"
        fail=1
    fi
}

# learn: PEARL-uniform learns Office on the M4F from scratch (firmware feature `learn`, f32;
# then `learn fixed`, Q16.16, at a smaller budget); the host twin (`learn_device` example, the
# same envs::learn::run) must print the same lines and write the same policy.bin and
# model.bin, which `pearl rollout` and `pearl tree` then read. A capacity too small for the
# initial abstraction must fail the build, naming the arena (checked once, on the f32 build).
# check_refused NAME TARGET_DIR TARGET FEATURES: a build with 20 SPA-CAT nodes (the initial
# Office abstraction has 21) must fail, naming the shortfall.
check_refused() {
    local name=$1 tdir=$2 target=$3 features=$4 err
    if err=$(cd firmware && CARGO_TARGET_DIR=$tdir PEARL_LEARN_NODES=20 \
        cargo build -q --release --target "$target" --features "$features" 2>&1); then
        echo "FAIL: $name: a build with 20 SPA-CAT nodes was not refused"
        fail=1
    elif grep -q 'capacity `nodes` is below the 21 SPA-CAT nodes' <<<"$err"; then
        echo "OK: $name: a capacity of 20 nodes is refused at build time, naming the shortfall"
    else
        echo "$err" | tail -20
        echo "FAIL: $name: the build with 20 nodes failed without naming the shortfall"
        fail=1
    fi
}

# run_learn NAME FEATURES EPISODES [--fixed]
run_learn() {
    local name=$1 features=$2 episodes=$3 fixed=${4:-} target=thumbv7em-none-eabihf
    local tdir=$FIRMWARE_BUILD_DIR
    local dev_dir=$FIRMWARE_TARGET_DIR/$name/dump host_dir=$FIRMWARE_TARGET_DIR/$name/host
    echo "== $name ($target, features $features, $episodes episodes, seed $LEARN_SEED)"
    [ -z "$fixed" ] && check_refused "$name" "$tdir" "$target" "$features"
    (cd firmware && CARGO_TARGET_DIR=$tdir PEARL_EPISODES=$episodes PEARL_SEED=$LEARN_SEED \
        cargo build -q --release --target "$target" --features "$features")
    local elf=$tdir/$target/release/pearl-firmware
    [ -n "$SIZE" ] && "$SIZE" "$elf" | tail -1 || true
    rm -rf "$dev_dir" "$host_dir"
    mkdir -p "$dev_dir/trial_$LEARN_SEED"
    local out start=$SECONDS
    # Semihosting opens the files relative to QEMU's working directory.
    out=$(cd "$dev_dir/trial_$LEARN_SEED" && timeout "$LEARN_TIMEOUT" "${M4[@]}" "$elf") ||
        { echo "$out"; echo "FAIL: $name: QEMU exited $?"; fail=1; return; }
    echo "$out"
    echo "QEMU wall time: $((SECONDS - start)) s"
    local dev host
    dev=$(grep -E '^(eval|learned|dump) ' <<<"$out" || true)
    host=$("$CARGO_TARGET_DIR/release/examples/learn_device" --episodes "$episodes" \
        --seed "$LEARN_SEED" --out "$host_dir" $fixed | grep -E '^(eval|learned|dump) ' || true)
    if [ -n "$dev" ] && [ "$dev" = "$host" ]; then
        echo "OK: $name: the device's $(wc -l <<<"$dev") lines equal the host twin's"
    else
        diff <(echo "$dev") <(echo "$host") | head -20
        echo "FAIL: $name: device and host lines differ"
        fail=1
    fi
    local f
    for f in policy.bin model.bin; do
        if cmp "$dev_dir/trial_$LEARN_SEED/$f" "$host_dir/trial_$LEARN_SEED/$f"; then
            echo "OK: $name: the device's $f is the host twin's, byte for byte"
        else
            echo "FAIL: $name: the device's $f differs from the host twin's"
            fail=1
        fi
    done
    "$CARGO_TARGET_DIR/release/pearl" rollout "$dev_dir/trial_$LEARN_SEED/policy.bin" \
        --episodes "$EPISODES" --seed "$SEED" $fixed || { echo "FAIL: $name: pearl rollout"; fail=1; }
    "$CARGO_TARGET_DIR/release/pearl" tree "$dev_dir" --trial "$LEARN_SEED" \
        --out "$dev_dir/tree.dot" || { echo "FAIL: $name: pearl tree"; fail=1; }
}

learn_runs() {
    run_learn learn-m4 learn "$LEARN_EPISODES"
    run_learn learn-m4-fixed "learn fixed" "$LEARN_FIXED_EPISODES" --fixed
}
if [ -n "${FIRMWARE_ONLY_LEARN:-}" ]; then
    learn_runs
    exit $fail
fi
run office-m4 thumbv7em-none-eabihf "" "$EPISODES" "" "${M4[@]}"
run office-m0 thumbv6m-none-eabi "" "$EPISODES" --fixed "${M0[@]}"
run pinball-m4 thumbv7em-none-eabihf pinball "$PINBALL_EPISODES" "" "${M4[@]}"
run office_rff-m4 thumbv7em-none-eabihf rff "$EPISODES" "" "${M4[@]}"
run office_rff-m4-fixed thumbv7em-none-eabihf "rff fixed" "$EPISODES" --fixed "${M4[@]}"
if [ -z "${FIRMWARE_NO_LEARN:-}" ]; then
    learn_runs
fi
exit $fail
