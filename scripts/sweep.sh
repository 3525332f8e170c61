#!/usr/bin/env bash
# The paper's full experiment (AAAI 2026, "Empirical Results" and appendix), one command:
#
#   scripts/sweep.sh
#
# - every domain (office, pinball, transport, soccer) x {flexible, uniform}, paper preset, at
#   the preset's reference episode budget, 50 trials each -> runs/paper/<domain>_<variant>;
# - the beta ablations of PEARL-flexible, beta = 1 (td) and beta = 0 (v) ->
#   runs/paper/<domain>_flexible_<beta>;
# - then `pearl report runs/paper/* --out docs/results`.
#
# Every run uses --resume: killed or stopped, the script continues where it was on the next
# call (finished trials, those with a done.json, are kept). Overridable by environment:
#
#   TRIALS=2 EPISODES=300 scripts/sweep.sh      # a quick check of the whole pipeline
#   THREADS=8                                   # worker threads per run (default: all CPUs)
#   RUNS=runs/paper  OUT=docs/results           # where runs and the report go
#   DOMAINS="office transport"                  # a subset of the domains
#   PEARL=target/release/pearl                  # the binary (default: built here with cargo)
#
# A quick run (EPISODES set) and a full one must not share RUNS: their configurations differ
# and `pearl train --resume` refuses to mix them.
set -euo pipefail
cd "$(dirname "$0")/.."

TRIALS="${TRIALS:-50}"
EPISODES="${EPISODES:-}"
RUNS="${RUNS:-runs/paper}"
OUT="${OUT:-docs/results}"
DOMAINS="${DOMAINS:-office pinball transport soccer}"
THREADS="${THREADS:-}"

if [[ -z "${PEARL:-}" ]]; then
    cargo build --release -p pearl-host
    PEARL="${CARGO_TARGET_DIR:-target}/release/pearl"
fi

common=(--trials "$TRIALS" --resume --no-plot --quiet)
[[ -n "$EPISODES" ]] && common+=(--episodes "$EPISODES")
[[ -n "$THREADS" ]] && common+=(--threads "$THREADS")

run() { # run <out dir> <pearl train arguments...>
    local out="$1"
    shift
    printf '==> %s\n' "$out"
    "$PEARL" train "${common[@]}" --out "$out" "$@"
}

mkdir -p "$RUNS"
for domain in $DOMAINS; do
    for variant in flexible uniform; do
        run "$RUNS/${domain}_${variant}" --domain "$domain" --variant "$variant"
    done
    for beta in td v; do
        run "$RUNS/${domain}_flexible_${beta}" --domain "$domain" --variant flexible \
            --set "beta_mode=$beta"
    done
done

"$PEARL" report "$RUNS"/* --out "$OUT"
