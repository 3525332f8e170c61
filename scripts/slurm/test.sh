#!/usr/bin/env bash
# A real Slurm on this machine runs a small part of the grid through scripts/slurm/grid.sh, and
# its merged result must equal a local run bit for bit:
#
#   scripts/slurm/test.sh
#
# 1. Installs Slurm (slurm-wlm: slurmctld, slurmd, the client commands) and munge from the
#    distribution's packages (apt-get, no recommended packages, never removing one) when sbatch,
#    squeue, sinfo, scontrol, slurmctld, slurmd or munged is missing. Runs as root only: it
#    starts the daemons as root.
# 2. In a temporary directory: a munge key and a munged on its own socket; a slurm.conf for one
#    node, this host with the CPUs and memory `slurmd -C` reports (proctrack/linuxproc,
#    task/none, no cgroups, select/cons_tres, no accounting, two free TCP ports); slurmctld and
#    slurmd as root; waits until `sinfo` shows the node idle.
# 3. Submits, with grid.sh, the setting reference/office_flexible with TEST_TRIALS (4) trials
#    in array tasks of TEST_SHARD (2) trials each, TEST_EPISODES (1000) episodes per trial, one
#    CPU per task (the other options of grid.sh set here, none taken from the environment);
#    waits until the array, its merge job and the report job have left the queue, checks that
#    every one of them COMPLETED with exit code 0 (scontrol) and that the report lists the run.
# 4. Runs the same trials locally in one `pearl train` (on 2 threads) and compares: the trial
#    directories (the same files; each byte-identical, but done.json, equal without its
#    "wall_s"), every shard's config.toml with the local one (byte-identical), and the merged
#    summary.json with the local one (equal without "command", "wall_s_mean" and each trial's
#    "wall_s"). Those three keys differ by design: wall-clock times and the command line
#    (`pearl summary ...` vs `pearl train ...`). Nothing else is excluded.
#
# Any mismatch, failed job or timeout (TEST_TIMEOUT seconds for the jobs, default 600) fails the
# script with a message. On exit, whatever the outcome, the daemons it started are stopped and
# the temporary directory is deleted (KEEP=1 keeps it and prints where it is). PEARL: the
# binary (default: built with cargo into the target directory).
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
TRIALS=${TEST_TRIALS:-4}
SHARD=${TEST_SHARD:-2}
EPISODES=${TEST_EPISODES:-1000}
TIMEOUT=${TEST_TIMEOUT:-600}
START=$SECONDS

say() { printf '[slurm test %3ds] %s\n' $((SECONDS - START)) "$*"; }
fail() {
    echo "scripts/slurm/test.sh: FAILED: $*" >&2
    exit 1
}

# --- 1. Slurm and munge ----------------------------------------------------------------------
# slurmctld and slurmd run as root here (SlurmUser=root: slurmd starts the jobs).
[ "$(id -u)" -eq 0 ] ||
    fail "needs root (it starts slurmctld, slurmd and munged); scripts/test.sh skips it with PEARL_SKIP_SLURM=1"
missing=()
for c in sbatch squeue sinfo scontrol slurmctld slurmd munged; do
    command -v "$c" >/dev/null || missing+=("$c")
done
if [ ${#missing[@]} -gt 0 ]; then
    say "installing slurm-wlm and munge (missing: ${missing[*]})"
    # No recommended packages; never removing an installed one (--no-remove: apt-get stops).
    # The packages' own services are not used (this script starts its own daemons; where a
    # policy-rc.d forbids starting services, as in containers, they are not even started).
    # apt-get's output is shown only when it fails.
    if ! apt_log=$(apt-get update -qq 2>&1 && DEBIAN_FRONTEND=noninteractive \
        apt-get install -y -qq --no-install-recommends --no-remove slurm-wlm munge 2>&1); then
        printf '%s\n' "$apt_log" >&2
        fail "apt-get could not install slurm-wlm and munge (its output above)"
    fi
    for c in "${missing[@]}"; do
        command -v "$c" >/dev/null || fail "$c is still missing after installing slurm-wlm and munge"
    done
    say "installed $(dpkg-query -W -f '${Package} ${Version}' slurm-wlm), $(dpkg-query -W -f '${Package} ${Version}' munge)"
fi

if [[ -z "${PEARL:-}" ]]; then
    cargo build -q --release -p pearl-host --bin pearl
    PEARL="${CARGO_TARGET_DIR:-$ROOT/target}/release/pearl"
    say "built $PEARL"
fi
case "$PEARL" in /*) ;; *) PEARL="$ROOT/$PEARL" ;; esac
[ -x "$PEARL" ] || fail "PEARL: '$PEARL' is not an executable file"

# --- 2. The daemons, in a temporary directory --------------------------------------------------
T=$(mktemp -d "${TMPDIR:-/tmp}/pearl-slurm-test.XXXXXX")
chmod 700 "$T"
PIDS=()
JOBS=""
cleanup() {
    local rc=$? pid ids
    # Jobs still queued or running (a timeout, an interrupt) are cancelled first, so that no
    # job step outlives the daemons.
    if [ -n "$JOBS" ] && [ -n "$(squeue -h -j "$JOBS" -o %i 2>/dev/null)" ]; then
        IFS=, read -ra ids <<<"$JOBS"
        scancel "${ids[@]}" 2>/dev/null || true
        for _ in $(seq 50); do
            [ -z "$(squeue -h -j "$JOBS" -o %i 2>/dev/null)" ] && break
            sleep 0.2
        done
    fi
    for pid in "${PIDS[@]}"; do kill "$pid" 2>/dev/null || true; done
    for pid in "${PIDS[@]}"; do
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -9 "$pid" 2>/dev/null || true
    done
    if [ "$rc" -ne 0 ]; then
        for log in "$T"/log/*.log; do
            [ -f "$log" ] || continue
            echo "--- last lines of $log" >&2
            tail -n 20 "$log" >&2
        done
    fi
    if [ -n "${KEEP:-}" ]; then
        echo "kept $T" >&2
    else
        rm -rf "$T"
    fi
    exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT TERM
mkdir -p "$T/munge" "$T/state" "$T/spool" "$T/log" "$T/runs"
chmod 700 "$T/munge"

wait_for() { # wait_for SECONDS WHAT COMMAND...: until COMMAND succeeds
    local limit=$1 what=$2 i
    shift 2
    for ((i = 0; i < limit * 5; i++)); do
        "$@" >/dev/null 2>&1 && return 0
        sleep 0.2
    done
    fail "timeout after ${limit}s waiting for $what"
}

# munged on its own key and socket (--force: it runs as root, under a /tmp path).
if command -v mungekey >/dev/null; then
    mungekey --create --keyfile="$T/munge/munge.key"
else
    dd if=/dev/urandom of="$T/munge/munge.key" bs=1024 count=1 status=none
fi
chmod 600 "$T/munge/munge.key"
SOCKET="$T/munge/munge.socket"
munged --force --socket="$SOCKET" --key-file="$T/munge/munge.key" \
    --pid-file="$T/munge/munged.pid" --log-file="$T/log/munged.log" \
    --seed-file="$T/munge/munged.seed"
wait_for 10 "munged's pid file" test -s "$T/munge/munged.pid"
PIDS+=("$(cat "$T/munge/munged.pid")")

free_ports() { # two free TCP ports on this host
    python3 -c 'import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*[x.getsockname()[1] for x in s])
for x in s: x.close()'
}
read -r CTLD_PORT SLURMD_PORT < <(free_ports)
# This host as the node: NodeName and the hardware from `slurmd -C` (its first line).
NODE_LINE=$(slurmd -C | head -n 1)
NODE=$(sed -n 's/^NodeName=\([^ ]*\).*/\1/p' <<<"$NODE_LINE")
[ -n "$NODE" ] || fail "slurmd -C printed no NodeName: $NODE_LINE"
HW=$(sed 's/^NodeName=[^ ]* //; s/ UpTime=.*//' <<<"$NODE_LINE")
export SLURM_CONF="$T/slurm.conf"
cat >"$SLURM_CONF" <<EOF
# pearl's scripts/slurm/test.sh: one node, this host; everything under $T.
ClusterName=pearltest
SlurmctldHost=$NODE(127.0.0.1)
SlurmctldPort=$CTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$SOCKET
StateSaveLocation=$T/state
SlurmdSpoolDir=$T/spool
SlurmctldPidFile=$T/slurmctld.pid
SlurmdPidFile=$T/slurmd.pid
SlurmctldLogFile=$T/log/slurmctld.log
SlurmdLogFile=$T/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
# Finished jobs stay visible to scontrol for 10 minutes: their states are checked after.
MinJobAge=600
NodeName=$NODE NodeAddr=127.0.0.1 $HW State=UNKNOWN
PartitionName=test Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
say "slurm.conf: node $NODE ($HW), ports $CTLD_PORT/$SLURMD_PORT, in $T"

slurmctld -f "$SLURM_CONF"
wait_for 20 "slurmctld's pid file" test -s "$T/slurmctld.pid"
PIDS+=("$(cat "$T/slurmctld.pid")")
slurmd -f "$SLURM_CONF" -N "$NODE"
wait_for 20 "slurmd's pid file" test -s "$T/slurmd.pid"
PIDS+=("$(cat "$T/slurmd.pid")")
node_idle() { [ "$(sinfo -h -n "$NODE" -o %t)" = idle ]; }
wait_for 60 "node $NODE to be idle in sinfo" node_idle
say "slurmctld and slurmd up; sinfo: $(sinfo -h -o '%P %a %D %t %c')"

# --- 3. A small array through grid.sh ----------------------------------------------------------
RUNS="$T/runs" JOBS_FILE="$T/jobs.tsv" PEARL="$PEARL" TRIALS=$TRIALS SHARD=$SHARD \
    EPISODES=$EPISODES METHODS=pearl DOMAINS=office FAMILIES=reference VARIANTS=flexible \
    ABLATIONS="" CPUS=1 TIME=00:10:00 MERGE_TIME=00:05:00 MEM="" PARTITION="" ACCOUNT="" QOS="" \
    MAX_PARALLEL="" SBATCH_EXTRA="" bash scripts/slurm/grid.sh
job_of() { awk -F'\t' -v k="$1" '$1 == k { print $3 }' "$T/jobs.tsv"; }
setting=$(awk -F'\t' '$1 == "train" { print $2 }' "$T/jobs.tsv")
array_job=$(job_of train) merge_job=$(job_of merge) report_job=$(job_of report)
[ "$setting" = reference/office_flexible ] || fail "grid.sh submitted '$setting'"
if [ -z "$array_job" ] || [ -z "$merge_job" ] || [ -z "$report_job" ]; then
    fail "grid.sh wrote no array, merge or report job id: $(cat "$T/jobs.tsv")"
fi
DIR="$T/runs/$setting"
JOBS="$array_job,$merge_job,$report_job"
in_queue() { [ -n "$(squeue -h -j "$JOBS" -o %i 2>/dev/null)" ]; }
for ((i = 0; i < TIMEOUT; i++)); do
    in_queue || break
    sleep 1
done
if in_queue; then
    squeue -j "$JOBS" >&2 || true
    fail "the jobs were still queued after ${TIMEOUT}s"
fi
# Every array task, the merge job and the report job, from scontrol: COMPLETED, exit code 0:0.
states=$(for j in $array_job $merge_job $report_job; do scontrol -o show job "$j"; done)
n_jobs=$(grep -c JobId= <<<"$states" || true)
n_ok=$(grep -c 'JobState=COMPLETED .*ExitCode=0:0' <<<"$states" || true)
tasks=$(((TRIALS + SHARD - 1) / SHARD))
expected=$((tasks + 2))
if [ "$n_jobs" -ne "$expected" ] || [ "$n_ok" -ne "$expected" ]; then
    grep -o 'JobId=[^ ]* .*JobState=[^ ]*\|ExitCode=[^ ]*' <<<"$states" >&2 || true
    for log in "$DIR"/slurm-*.out "$T/runs/reference"/slurm-report-*.out; do
        [ -f "$log" ] && { echo "--- $log" >&2; cat "$log" >&2; }
    done
    fail "expected $expected jobs COMPLETED with exit code 0:0, scontrol shows $n_ok of $n_jobs"
fi
say "array job $array_job ($tasks tasks), merge job $merge_job, report job $report_job: COMPLETED, exit 0"
# The report job's README lists the setting with its trials and episodes.
row="| office | flexible | TD-to-V | $TRIALS | $EPISODES | 0 |"
grep -qF "$row" "$T/runs/reference/report/README.md" ||
    fail "the report $T/runs/reference/report/README.md has no row '$row'"

# --- 4. The same trials locally, and the comparison ------------------------------------------
"$PEARL" train --resume --no-plot --quiet --threads 2 --preset reference --domain office \
    --variant flexible --episodes "$EPISODES" --trials "$TRIALS" --out "$T/local" >/dev/null
say "local run: $TRIALS trials in one pearl train"
if ! python3 - "$DIR" "$T/local" "$TRIALS" "$SHARD" <<'EOF'
import json, os, sys

merged, local, trials, shard = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
errors = []
compared = 0

def read(path):
    with open(path, "rb") as f:
        return f.read()

# Keys that differ by design: wall-clock times, and the command line that wrote the file.
def without(d, keys):
    return {k: v for k, v in d.items() if k not in keys}

for k in range(trials):
    shard_dir = os.path.join(merged, f"shard_{k // shard * shard}", f"trial_{k}")
    local_dir = os.path.join(local, f"trial_{k}")
    a, b = sorted(os.listdir(shard_dir)), sorted(os.listdir(local_dir))
    if a != b:
        errors.append(f"trial {k}: files {a} (Slurm) vs {b} (local)")
        continue
    for name in a:
        x, y = read(os.path.join(shard_dir, name)), read(os.path.join(local_dir, name))
        compared += 1
        if name == "done.json":
            x, y = without(json.loads(x), {"wall_s"}), without(json.loads(y), {"wall_s"})
        if x != y:
            errors.append(f"trial {k}: {name} differs")
for first in range(0, trials, shard):
    compared += 1
    if read(os.path.join(merged, f"shard_{first}", "config.toml")) != read(
        os.path.join(local, "config.toml")
    ):
        errors.append(f"shard_{first}/config.toml differs from the local config.toml")

m = json.loads(read(os.path.join(merged, "summary.json")))
l = json.loads(read(os.path.join(local, "summary.json")))
top = {"command", "wall_s_mean"}
compared += 1
if without(m, top | {"trials"}) != without(l, top | {"trials"}):
    errors.append("summary.json differs outside its trials (beyond command and wall_s_mean)")
mt = [without(t, {"wall_s"}) for t in m.get("trials", [])]
lt = [without(t, {"wall_s"}) for t in l.get("trials", [])]
if len(mt) != trials or mt != lt:
    errors.append(f"summary.json's per-trial numbers differ ({len(mt)} merged, {len(lt)} local)")

if errors:
    print("MISMATCH between the Slurm shards and the local run:", *errors, sep="\n  ", file=sys.stderr)
    sys.exit(1)
print(f"bit-identical: {compared} files ({trials} trials' files, {trials // shard + (trials % shard > 0)} "
      f"config.toml, the merged summary.json); excluded by design: done.json wall_s, "
      f"summary.json command, wall_s_mean and trials[].wall_s")
EOF
then
    fail "the merged Slurm result differs from the local run"
fi
say "passed: $(grep -o '"final_success_mean": [^,]*' "$DIR/summary.json")"
