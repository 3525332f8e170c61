#!/usr/bin/env bash
# The body of the Slurm jobs that scripts/slurm/grid.sh submits (sbatch copies this file when it
# submits, so editing it later changes no queued job). Not meant to be run by hand, though it can
# be: outside Slurm, SLURM_ARRAY_TASK_ID picks the shard.
#
#   task.sh train PEARL SETTING_DIR TRIALS SHARD [pearl train arguments...]
#       Array task i runs trials K..K+N of the setting, K = i * SHARD, N = min(SHARD, TRIALS - K),
#       into SETTING_DIR/shard_K with --resume (a task that is requeued, or the whole grid
#       submitted again, keeps the trials that have a done.json). Threads: the task's CPUs
#       (SLURM_CPUS_PER_TASK, default 1).
#   task.sh merge PEARL SETTING_DIR TRIALS SHARD
#       Merges the setting's shards, exactly those the train tasks wrote (no glob: a shard left
#       by an earlier submission with another SHARD is not mixed in), with `pearl summary`,
#       into SETTING_DIR/summary.json.
#   task.sh report PEARL OUT_DIR TRIALS SHARD SETTING_DIR...
#       `pearl report` over the shards of the settings (of one family: TRIALS trials each) into
#       OUT_DIR (README.md and the figures).
set -euo pipefail

die() {
    echo "scripts/slurm/task.sh: $*" >&2
    exit 2
}

[ $# -ge 5 ] || die "usage: task.sh train|merge|report PEARL DIR TRIALS SHARD [arguments...]"
mode=$1 pearl=$2 dir=$3 trials=$4 shard=$5
shift 5
[[ "$trials" =~ ^[1-9][0-9]*$ ]] || die "TRIALS must be a positive integer, got '$trials'"
[[ "$shard" =~ ^[1-9][0-9]*$ ]] || die "SHARD must be a positive integer, got '$shard'"
[ -x "$pearl" ] || die "the pearl binary '$pearl' is not an executable file on $(hostname)"

case "$mode" in
train)
    task=${SLURM_ARRAY_TASK_ID:?SLURM_ARRAY_TASK_ID is not set (run this as an sbatch --array task)}
    [[ "$task" =~ ^[0-9]+$ ]] || die "SLURM_ARRAY_TASK_ID must be a non-negative integer, got '$task'"
    first=$((task * shard))
    [ "$first" -lt "$trials" ] ||
        die "array task $task starts at trial $first, past the setting's $trials trials"
    n=$((trials - first < shard ? trials - first : shard))
    threads=${SLURM_CPUS_PER_TASK:-1}
    echo "task $task on $(hostname): trials $first..$((first + n)) of $trials into $dir/shard_$first"
    exec "$pearl" train --resume --no-plot --quiet --threads "$threads" \
        --first-trial "$first" --trials "$n" --out "$dir/shard_$first" "$@"
    ;;
merge)
    [ $# -eq 0 ] || die "merge takes no pearl arguments, got: $*"
    shards=()
    for ((k = 0; k < trials; k += shard)); do
        shards+=("$dir/shard_$k")
    done
    exec "$pearl" summary "${shards[@]}" --out "$dir/summary.json"
    ;;
report)
    [ $# -gt 0 ] || die "report needs the setting directories"
    shards=()
    for setting in "$@"; do
        for ((k = 0; k < trials; k += shard)); do
            shards+=("$setting/shard_$k")
        done
    done
    exec "$pearl" report "${shards[@]}" --out "$dir"
    ;;
*)
    die "unknown mode '$mode' (train, merge or report)"
    ;;
esac
