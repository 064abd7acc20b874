#!/usr/bin/env bash
# A real single-node Slurm, started and stopped by this script, running
# bench-suite/slurm-results.sbatch as an array over a reduced protocol; then
# `hgb-bench merge` must find every job.
#
#   scripts/slurm-smoke.sh            # installs Debian's slurm-wlm and munge if missing
#
# Everything lives in a temporary directory: a MUNGE key and socket, a slurm.conf for this
# machine (its real CPUs and memory, from `slurmd -C`), state, spool and logs. munged,
# slurmctld and slurmd run in the foreground as children of this script, on their own ports
# and socket, and are stopped by their pids on exit, however the script ends. Needs root
# (as CI runs), since slurmd starts the tasks.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$root/target}"

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    apt_get() { if [ "$(id -u)" = 0 ]; then apt-get "$@"; else sudo apt-get "$@"; fi; }
    apt_get update -qq
    DEBIAN_FRONTEND=noninteractive apt_get install -y -qq --no-install-recommends \
        slurm-wlm munge >/dev/null
fi

bench="${HGB_BENCH:-$CARGO_TARGET_DIR/release/hgb-bench}"
if [ ! -x "$bench" ]; then
    cargo build --release -p hgb-bench
fi

work=$(mktemp -d /tmp/hgb-slurm.XXXXXX)
pids=()
stop() {
    local status=$?
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
    for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
    if [ "$status" != 0 ]; then
        echo "slurm-smoke: failed; the daemons' logs:" >&2
        tail -n 20 "$work"/*.log "$work"/*.out >&2 || true
    fi
    rm -rf "$work"
    exit "$status"
}
trap stop EXIT

mkdir -p "$work"/{state,spool,out}
host=$(hostname -s)
# Free ports above the defaults (6817, 6818), so that a Slurm already on the machine is
# left alone.
port() { python3 -c 'import socket; s=socket.socket(); s.bind(("", 0)); print(s.getsockname()[1])'; }
ctld_port=$(port)
slurmd_port=$(port)

dd if=/dev/urandom of="$work/munge.key" bs=1024 count=1 status=none
chmod 600 "$work/munge.key"
munged --foreground --force --socket="$work/munge.socket" --key-file="$work/munge.key" \
    --pid-file="$work/munged.pid" --log-file="$work/munged.log" \
    --seed-file="$work/munged.seed" >"$work/munged.out" 2>&1 &
pids+=($!)

node=$(slurmd -C | head -n 1)
cat >"$work/slurm.conf" <<EOF
ClusterName=hgbsmoke
SlurmctldHost=$host
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge.socket
CredType=cred/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
MinJobAge=3600
$node State=UNKNOWN
PartitionName=smoke Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF=$work/slurm.conf

# wait for munged's socket before the Slurm daemons authenticate through it
for _ in $(seq 50); do [ -S "$work/munge.socket" ] && break; sleep 0.1; done
slurmctld -D -f "$SLURM_CONF" >"$work/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -f "$SLURM_CONF" >"$work/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 100); do
    sinfo -h -N -o '%T' 2>/dev/null | grep -qE '^(idle|mixed|allocated)' && break
    sleep 0.2
done
sinfo -h -N -o '%N %T %c CPUs %m MB'

# The reduced protocol: two variants, both agents, one seed, the quick budget: 4 jobs over
# 2 array tasks.
tasks=2
started=$(date +%s)
job=$(OUT="$work/out" BACKENDS=native PROTOCOLS=indist SEEDS=1 HGB_BENCH="$bench" \
    EXTRA="--quick --variants empty-close,oneline-mid" \
    sbatch --parsable --array=0-$((tasks - 1)) --chdir="$root" \
    --output="$work/task-%a.out" bench-suite/slurm-results.sbatch)
echo "slurm-smoke: submitted array job $job ($tasks tasks)"
while [ -n "$(squeue -h -j "$job" -o %i 2>/dev/null)" ]; do
    if [ $(($(date +%s) - started)) -gt 600 ]; then
        echo "slurm-smoke: job $job still queued or running after 10 minutes" >&2
        squeue -j "$job" >&2
        exit 1
    fi
    sleep 2
done
# every task of the array completed with exit code 0
states=$(scontrol -o show job "$job" | grep -o 'JobState=[A-Z_]* .*ExitCode=[0-9:]*' |
    sed -E 's/JobState=([A-Z_]+).*ExitCode=([0-9:]+)/\1 \2/')
echo "$states" | sed 's/^/slurm-smoke: task /'
if [ "$(echo "$states" | grep -c '^COMPLETED 0:0$')" != "$tasks" ]; then
    echo "slurm-smoke: not every task completed" >&2
    cat "$work"/task-*.out >&2
    exit 1
fi

"$bench" merge "$work/out"
jobs=$(python3 -c 'import json, sys; print(len(json.load(open(sys.argv[1]))["runs"]))' \
    "$work/out/report.json")
if [ "$jobs" != 4 ]; then
    echo "slurm-smoke: the merged report has $jobs jobs, not 4" >&2
    exit 1
fi
echo "slurm-smoke: $tasks tasks, 4 jobs merged, $(($(date +%s) - started)) s"
