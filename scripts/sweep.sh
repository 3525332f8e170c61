#!/usr/bin/env bash
# The paper's full experiment (AAAI 2026, "Empirical Results" and appendix), one command:
#
#   scripts/sweep.sh
#
# 1. The reference preset family (the reference code's YAML values and behaviour, which is what
#    produced the paper's curves), 50 trials per setting at the reference episode budgets:
#    every domain (office, pinball, transport, soccer) x {flexible, uniform}
#    -> runs/reference/<domain>_<variant>, and the beta ablations of PEARL-flexible, beta = 1
#    (td) and beta = 0 (v) -> runs/reference/<domain>_flexible_<beta>.
#    The paper's baselines on every domain, BASELINE_TRIALS (50) trials each, under the reference
#    protocol (PEARL's budgets, horizons and evaluation schedule; the paper's initialisation):
#    MP-DQN and HyAR -> runs/reference/<domain>_<algo>. A baseline that fails runs every episode to
#    the horizon, so these cost hours per trial (see docs/results/BASELINES.md); BASELINES="" skips
#    them, and scripts/slurm/ spreads them over a cluster.
# 2. The paper-tables preset family (the paper's tables 1 and 2 taken literally), PAPER_TRIALS
#    (10) trials per domain x {flexible, uniform}, no ablations -> runs/paper-tables/...
# 3. The compact per-trial data of both (`pearl compact`: done.json, eval.csv and the episodes
#    in blocks of 100, a few MB) -> $OUT/data/reference/<setting>, $OUT/data/paper-tables/...,
#    and the reports made FROM that data, so that the committed report is reproducible from the
#    committed data alone:
#      pearl report docs/results/data/reference/*    --out docs/results
#      pearl report docs/results/data/paper-tables/* --out docs/results/paper-tables
#
# Every run uses --resume: killed or stopped, the script continues where it was on the next
# call (finished trials, those with a done.json, are kept). Overridable by environment:
#
#   TRIALS=2 PAPER_TRIALS=2 EPISODES=300 RUNS=/tmp/quick OUT=/tmp/quick-report scripts/sweep.sh
#   THREADS=8                                   # worker threads per run (default: all CPUs)
#   RUNS=runs  OUT=docs/results                 # where runs and the reports go
#   DOMAINS="office transport"                  # a subset of the domains
#   BASELINES="mpdqn" BASELINE_TRIALS=3         # which baselines, and their trials
#   PEARL=target/release/pearl                  # the binary (default: built here with cargo)
#
# A quick run (EPISODES set) and a full one must not share RUNS: their configurations differ
# and `pearl train --resume` refuses to mix them.
set -euo pipefail
cd "$(dirname "$0")/.."

TRIALS="${TRIALS:-50}"
PAPER_TRIALS="${PAPER_TRIALS:-10}"
EPISODES="${EPISODES:-}"
RUNS="${RUNS:-runs}"
OUT="${OUT:-docs/results}"
DOMAINS="${DOMAINS:-office pinball transport soccer}"
THREADS="${THREADS:-}"
BASELINES="${BASELINES-mpdqn hyar}"
BASELINE_TRIALS="${BASELINE_TRIALS:-$TRIALS}"

if [[ -z "${PEARL:-}" ]]; then
    cargo build --release -p pearl-host
    PEARL="${CARGO_TARGET_DIR:-target}/release/pearl"
fi

common=(--resume --no-plot --quiet)
[[ -n "$EPISODES" ]] && common+=(--episodes "$EPISODES")
[[ -n "$THREADS" ]] && common+=(--threads "$THREADS")

run() { # run <out dir> <pearl train arguments...>
    local out="$1"
    shift
    printf '==> %s\n' "$out"
    "$PEARL" train "${common[@]}" --out "$out" "$@"
}

mkdir -p "$RUNS/reference" "$RUNS/paper-tables"
for domain in $DOMAINS; do
    for variant in uniform flexible; do
        run "$RUNS/reference/${domain}_${variant}" --preset reference --trials "$TRIALS" \
            --domain "$domain" --variant "$variant"
    done
    for beta in td v; do
        run "$RUNS/reference/${domain}_flexible_${beta}" --preset reference --trials "$TRIALS" \
            --domain "$domain" --variant flexible --beta "$beta"
    done
    for algo in $BASELINES; do
        run "$RUNS/reference/${domain}_${algo}" --preset reference --algo "$algo" \
            --trials "$BASELINE_TRIALS" --domain "$domain"
    done
done
for domain in $DOMAINS; do
    for variant in uniform flexible; do
        run "$RUNS/paper-tables/${domain}_${variant}" --preset paper-tables --trials "$PAPER_TRIALS" \
            --domain "$domain" --variant "$variant"
    done
done

for family in reference paper-tables; do
    "$PEARL" compact "$RUNS/$family"/* --out "$OUT/data/$family"
done
"$PEARL" report "$OUT"/data/reference/* --out "$OUT"
"$PEARL" report "$OUT"/data/paper-tables/* --out "$OUT/paper-tables"
