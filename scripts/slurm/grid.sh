#!/usr/bin/env bash
# The experiment grid of scripts/sweep.sh (and the baselines) as Slurm job arrays:
#
#   scripts/slurm/grid.sh             # submit: per setting an array job and a merge job, per
#                                     # family a report job
#   scripts/slurm/grid.sh --dry-run   # print the commands (a bash script), submit nothing
#
# The grid: a setting is (family, method, domain, variant, beta).
#   - method pearl: family reference, every domain x VARIANTS (beta TD-to-V)
#       -> RUNS/reference/<domain>_<variant>; and the beta ablations of PEARL-flexible (ABLATIONS:
#       beta = 1 "td" and beta = 0 "v") -> RUNS/reference/<domain>_flexible_<beta>; TRIALS each.
#     family paper-tables: every domain x VARIANTS, no ablations, PAPER_TRIALS each
#       -> RUNS/paper-tables/<domain>_<variant>.
#   - any other method (the baselines: mpdqn, hyar): family reference only, one setting per
#     domain (variant and beta are PEARL's), TRIALS each -> RUNS/reference/<domain>_<method>,
#     run as `pearl train --algo <method>`. A new method is one more word in METHODS.
# PEARL's settings are sweep.sh's (names and pearl train arguments), so the runs are the same
# trials (trial k has seed k): a shard is bit-identical to the same trials of an unsharded run
# (scripts/slurm/test.sh checks that on a real one-node Slurm).
#
# Each setting is one `sbatch --array=0-(S-1)` job, S = ceil(trials / SHARD): array task i runs
# `pearl train ... --first-trial K --trials N --resume --out RUNS/<family>/<setting>/shard_K`
# (K = i * SHARD, N = min(SHARD, trials - K)) on CPUS threads; and one job
# `--dependency=afterok:<array> --kill-on-invalid-dep=yes` merges the shards with
# `pearl summary` into RUNS/<family>/<setting>/summary.json. Per family, one job afterok all
# its merges runs `pearl report` over its shards into RUNS/<family>/report/ (REPORT=0: none).
# Slurm's logs go beside them (slurm-<array>_<task>.out, slurm-merge-<job>.out,
# RUNS/<family>/slurm-report-<job>.out). The job bodies are scripts/slurm/task.sh.
# Submitting again resubmits every setting; --resume makes finished trials cost nothing.
#
# Overridable by environment (defaults in brackets):
#   RUNS [runs/slurm]             where the runs go (must be visible from the compute nodes)
#   PEARL [built here: target/release/pearl]  the binary (on a path the compute nodes see)
#   TRIALS [50]  PAPER_TRIALS [10]  SHARD [5]  trials per setting; trials per array task
#   EPISODES []                   a shorter budget (pearl train --episodes); a quick run and a
#                                 full one must not share RUNS (--resume refuses to mix them)
#   METHODS [pearl mpdqn hyar]       DOMAINS [office pinball transport soccer]
#   FAMILIES [reference paper-tables]  VARIANTS [uniform flexible]  ABLATIONS [td v]
#   CPUS [1]                      CPUs (= pearl threads) per array task
#   TIME [per method: pearl 00:30:00, others 24:00:00]  a task's time limit (sbatch --time)
#   MERGE_TIME [00:10:00]  REPORT [1]  REPORT_TIME [00:30:00]
#   MEM []  (sbatch --mem-per-cpu)  PARTITION []  ACCOUNT []  QOS []
#   MAX_PARALLEL []               at most this many tasks of one array at once (--array=...%M)
#   SBATCH_EXTRA []               more sbatch options, split on spaces, e.g. "--nice=10"
#   JOBS_FILE [RUNS/slurm-jobs.tsv]  one line per submitted job: kind (train, merge, report),
#                                 setting (or family), job id
# See scripts/slurm/README.md for the full-budget grid and its cost.
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD

die() {
    echo "scripts/slurm/grid.sh: $*" >&2
    exit 2
}

DRY_RUN=
case "${1:-}" in
"") ;;
--dry-run | -n) DRY_RUN=1 ;;
-h | --help)
    sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'
    exit 0
    ;;
*) die "unknown argument '$1' (--dry-run or nothing; --help for the options)" ;;
esac
[ $# -le 1 ] || die "one argument at most (--dry-run)"

TRIALS="${TRIALS:-50}"
PAPER_TRIALS="${PAPER_TRIALS:-10}"
SHARD="${SHARD:-5}"
EPISODES="${EPISODES:-}"
RUNS="${RUNS:-runs/slurm}"
METHODS="${METHODS:-pearl mpdqn hyar}"
DOMAINS="${DOMAINS:-office pinball transport soccer}"
FAMILIES="${FAMILIES:-reference paper-tables}"
VARIANTS="${VARIANTS:-uniform flexible}"
ABLATIONS="${ABLATIONS-td v}"
CPUS="${CPUS:-1}"
TIME="${TIME:-}"
MERGE_TIME="${MERGE_TIME:-00:10:00}"
MEM="${MEM:-}"
PARTITION="${PARTITION:-}"
ACCOUNT="${ACCOUNT:-}"
QOS="${QOS:-}"
MAX_PARALLEL="${MAX_PARALLEL:-}"
SBATCH_EXTRA="${SBATCH_EXTRA:-}"
REPORT="${REPORT:-1}"
REPORT_TIME="${REPORT_TIME:-00:30:00}"

positive() { # positive NAME VALUE
    [[ "$2" =~ ^[1-9][0-9]*$ ]] || die "$1 must be a positive integer, got '$2'"
}
one_of() { # one_of NAME VALUE ALLOWED...
    local name=$1 value=$2
    shift 2
    local a
    for a in "$@"; do [ "$value" = "$a" ] && return 0; done
    die "$name: unknown value '$value' (one of: $*)"
}
positive TRIALS "$TRIALS"
positive PAPER_TRIALS "$PAPER_TRIALS"
positive SHARD "$SHARD"
positive CPUS "$CPUS"
[ -z "$EPISODES" ] || positive EPISODES "$EPISODES"
[ -z "$MAX_PARALLEL" ] || positive MAX_PARALLEL "$MAX_PARALLEL"
one_of REPORT "$REPORT" 0 1
[ -n "$METHODS" ] || die "METHODS is empty"
[ -n "$DOMAINS" ] || die "DOMAINS is empty"
for d in $DOMAINS; do one_of DOMAINS "$d" office pinball transport soccer; done
for f in $FAMILIES; do one_of FAMILIES "$f" reference paper-tables; done
for v in $VARIANTS; do one_of VARIANTS "$v" uniform flexible; done
for b in $ABLATIONS; do one_of ABLATIONS "$b" td v; done
for m in $METHODS; do
    [[ "$m" =~ ^[a-z][a-z0-9-]*$ ]] || die "METHODS: '$m' is not a method name"
done

absolute() { # the absolute form of a path that may not exist yet
    case "$1" in
    /*) printf '%s\n' "$1" ;;
    *) printf '%s\n' "$ROOT/$1" ;;
    esac
}
RUNS=$(absolute "$RUNS")
JOBS_FILE=$(absolute "${JOBS_FILE:-$RUNS/slurm-jobs.tsv}")
TASK="$ROOT/scripts/slurm/task.sh"

if [[ -z "${PEARL:-}" ]]; then
    PEARL="${CARGO_TARGET_DIR:-target}/release/pearl"
    # A dry run builds nothing; a submission builds the binary the tasks will run.
    [ -n "$DRY_RUN" ] || cargo build --release -p pearl-host --bin pearl
fi
PEARL=$(absolute "$PEARL")
if [ -x "$PEARL" ]; then
    # Every method must be one this binary's `pearl train --algo` accepts (a typo, or hyar on
    # a binary without it, fails here and not on the cluster an hour later).
    algos=$("$PEARL" train --help | sed -n '/--algo/,/default:/p' |
        sed -n 's/^ *- \([a-z0-9-]*\):.*/\1/p' | tr '\n' ' ')
    for m in $METHODS; do
        [[ " $algos" == *" $m "* ]] ||
            die "METHODS: '$m' is not a learner of $PEARL (pearl train --algo accepts: ${algos% })"
    done
elif [ -z "$DRY_RUN" ]; then
    die "PEARL: '$PEARL' is not an executable file (build it: cargo build --release -p pearl-host)"
fi

if [ -z "$DRY_RUN" ]; then
    command -v sbatch >/dev/null ||
        die "sbatch is not on PATH (run this on a Slurm login node, or use --dry-run)"
fi

# The settings of a family, one line each: name method trials pearl-train-arguments...
settings() {
    local family=$1 domain variant beta method trials
    for method in $METHODS; do
        for domain in $DOMAINS; do
            if [ "$method" = pearl ]; then
                trials=$TRIALS
                [ "$family" = paper-tables ] && trials=$PAPER_TRIALS
                for variant in $VARIANTS; do
                    echo "${domain}_$variant pearl $trials --preset $family" \
                        "--domain $domain --variant $variant"
                done
                [ "$family" = reference ] || continue
                for beta in $ABLATIONS; do
                    echo "${domain}_flexible_$beta pearl $trials --preset $family" \
                        "--domain $domain --variant flexible --beta $beta"
                done
            else
                [ "$family" = reference ] || continue
                echo "${domain}_$method $method $TRIALS --algo $method" \
                    "--preset $family --domain $domain"
            fi
        done
    done
}

time_for() { # the time limit of one array task of a method
    if [ -n "$TIME" ]; then
        echo "$TIME"
    elif [ "$1" = pearl ]; then
        echo 00:30:00
    else
        echo 24:00:00
    fi
}

common=(--parsable)
[ -n "$PARTITION" ] && common+=("--partition=$PARTITION")
[ -n "$ACCOUNT" ] && common+=("--account=$ACCOUNT")
[ -n "$QOS" ] && common+=("--qos=$QOS")
# shellcheck disable=SC2206 # split on spaces, as documented
[ -n "$SBATCH_EXTRA" ] && common+=($SBATCH_EXTRA)

quoted() { # a command line, quoted for the shell
    local out="" a
    for a in "$@"; do out+="${out:+ }$(printf '%q' "$a")"; done
    printf '%s\n' "$out"
}

n_settings=0 n_tasks=0 n_trials=0 n_reports=0
if [ -n "$DRY_RUN" ]; then
    echo "#!/usr/bin/env bash"
    echo "# scripts/slurm/grid.sh --dry-run: the commands a submission runs."
    echo "set -euo pipefail"
else
    mkdir -p "$(dirname "$JOBS_FILE")"
fi
for family in $FAMILIES; do
    dirs=() after="" family_trials=""
    while read -r name method trials args; do
        # shellcheck disable=SC2206 # the arguments are single words
        train_args=($args)
        [ -n "$EPISODES" ] && train_args+=(--episodes "$EPISODES")
        dir="$RUNS/$family/$name"
        dirs+=("$dir")
        family_trials=$trials
        shards=$(((trials + SHARD - 1) / SHARD))
        array="0-$((shards - 1))${MAX_PARALLEL:+%$MAX_PARALLEL}"
        train=(sbatch "${common[@]}" "--job-name=pearl-$family-$name" "--array=$array"
            --ntasks=1 "--cpus-per-task=$CPUS" "--time=$(time_for "$method")"
            ${MEM:+"--mem-per-cpu=$MEM"} "--chdir=$dir" "--output=$dir/slurm-%A_%a.out"
            "$TASK" train "$PEARL" "$dir" "$trials" "$SHARD" "${train_args[@]}")
        merge_opts=(--kill-on-invalid-dep=yes "--job-name=pearl-merge-$family-$name" --ntasks=1
            --cpus-per-task=1 "--time=$MERGE_TIME" ${MEM:+"--mem-per-cpu=$MEM"} "--chdir=$dir"
            "--output=$dir/slurm-merge-%j.out")
        merge_tail=("$TASK" merge "$PEARL" "$dir" "$trials" "$SHARD")
        n_settings=$((n_settings + 1))
        n_tasks=$((n_tasks + shards))
        n_trials=$((n_trials + trials))
        if [ -n "$DRY_RUN" ]; then
            echo "# $family/$name: $method, $trials trials in $shards array task(s) of $SHARD"
            quoted mkdir -p "$dir"
            echo "job=\$($(quoted "${train[@]}"))"
            echo "merge=\$($(quoted sbatch "${common[@]}" "${merge_opts[@]}")" \
                "--dependency=afterok:\${job%%;*} $(quoted "${merge_tail[@]}"))"
            echo "after_${family//-/_}+=\":\${merge%%;*}\""
            continue
        fi
        mkdir -p "$dir"
        job=$("${train[@]}")
        job=${job%%;*}
        merge=$(sbatch "${common[@]}" "${merge_opts[@]}" "--dependency=afterok:$job" \
            "${merge_tail[@]}")
        merge=${merge%%;*}
        after+=":$merge"
        printf 'train\t%s/%s\t%s\nmerge\t%s/%s\t%s\n' "$family" "$name" "$job" \
            "$family" "$name" "$merge" >>"$JOBS_FILE"
        echo "$family/$name: array job $job ($shards task(s), $trials trials), merge job $merge"
    done < <(settings "$family")
    if [ "$REPORT" != 1 ] || [ ${#dirs[@]} -eq 0 ]; then
        continue
    fi
    # The family's report, once every one of its merges has succeeded.
    out="$RUNS/$family/report"
    report_opts=(--kill-on-invalid-dep=yes "--job-name=pearl-report-$family" --ntasks=1
        --cpus-per-task=1 "--time=$REPORT_TIME" ${MEM:+"--mem-per-cpu=$MEM"}
        "--chdir=$RUNS/$family" "--output=$RUNS/$family/slurm-report-%j.out")
    report_tail=("$TASK" report "$PEARL" "$out" "$family_trials" "$SHARD" "${dirs[@]}")
    n_reports=$((n_reports + 1))
    if [ -n "$DRY_RUN" ]; then
        echo "# $family: the report of its ${#dirs[@]} settings -> $out/README.md"
        echo "$(quoted sbatch "${common[@]}" "${report_opts[@]}")" \
            "--dependency=afterok\${after_${family//-/_}} $(quoted "${report_tail[@]}")"
        continue
    fi
    report=$(sbatch "${common[@]}" "${report_opts[@]}" "--dependency=afterok$after" \
        "${report_tail[@]}")
    report=${report%%;*}
    printf 'report\t%s\t%s\n' "$family" "$report" >>"$JOBS_FILE"
    echo "$family: report job $report -> $out/README.md"
done

[ "$n_settings" -gt 0 ] || die "the grid is empty (METHODS, DOMAINS, FAMILIES, VARIANTS)"
summary="$n_settings settings: $n_tasks array tasks, $n_settings merge jobs, $n_reports report"
summary+=" job(s); $n_trials trials"
if [ -n "$DRY_RUN" ]; then
    echo "# $summary"
else
    echo "submitted $summary; job ids in $JOBS_FILE; results in $RUNS/<family>/<setting>/"
fi
