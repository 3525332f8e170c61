#!/bin/bash
# For each finished trial of a run directory: the final evaluation's greedy success (eval.csv's
# last row), the success of `pearl rollout` of its policy.bin over 100 episodes with the trial's
# seed, and the blob's format version (3: plain greedy; 4: with the stuck escape). CSV on stdout:
#
#   PEARL=target/release/pearl docs/results/data/plus/rollout_check.sh RUN_DIR > out.csv
set -euo pipefail
PEARL=${PEARL:-pearl}
run=${1:?usage: rollout_check.sh RUN_DIR}
echo "trial,final_eval_success,rollout_success,policy_version"
for t in "$run"/trial_*; do
    k=${t##*_}
    [ -f "$t/done.json" ] || { echo "$t: not finished (no done.json)" >&2; exit 1; }
    f=$(tail -n 1 "$t/eval.csv" | cut -d, -f2)
    r=$("$PEARL" rollout "$t/policy.bin" --episodes 100 --seed "$k" | sed 's/.*success_rate=\([0-9.]*\).*/\1/')
    v=$(od -An -tu1 -j4 -N1 "$t/policy.bin" | tr -d ' ')
    echo "$k,$f,$r,$v"
done | sort -t, -k1,1n
