#!/usr/bin/env bash
# The smoke sweep through a real SLURM: a single-node cluster on loopback, every job submitted with sbatch.
#
# Installs Debian's slurmctld, slurmd and munge (apt) and requirements-cluster.txt (pip, into the venv),
# starts munged, slurmctld and slurmd with a private configuration under a temporary folder (nothing in
# /etc is changed), starts an MLflow tracking server on 127.0.0.1 (sqlite backend, --artifacts-destination
# in that folder) and exports MLFLOW_TRACKING_URI to the jobs, runs `snakemake --workflow-profile
# profiles/slurm` on config/smoke.yaml into that folder, checks that every target exists, that every job
# went through sbatch and, through the server's REST API (check_server_runs.py), that every cell has
# exactly one finished run, and stops what it started (trap, by process id). Needs root (apt, daemons).
# Run from anywhere:
#
#   tests/cluster/slurm_smoke.sh
#
# The one file outside that folder: /etc/slurm/slurm.conf links to the private configuration while the
# script runs (the job steps' srun reads only the default path; snakemake's jobstep executor drops
# SLURM_CONF), and a file already there is put back afterwards.
#
# Environment:
#   PYTHON               the venv's python (default: .venv/bin/python of the repository)
#   SWEEP_METHODS        override sweep.methods, e.g. "pca pca-ls" (default: config/smoke.yaml's)
#   MLFLOW_TRACKING_URI  an MLflow server to track to instead of starting one (the jobs get the URI
#                        through sbatch --export=ALL either way)
#   SLURM_SMOKE_MLFLOW_PORT  port of the MLflow server the script starts (default: a free one)
#   SLURM_SMOKE_KEEP=1   keep the temporary folder (results, logs) after a successful run
#   SLURM_SMOKE_PORT     slurmctld port (default 6817; slurmd uses the next one)
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
PYTHON="${PYTHON:-$ROOT/.venv/bin/python}"
PORT="${SLURM_SMOKE_PORT:-6817}"
NODE=lpvkit-smoke
START=$(date +%s)
WORK="$(mktemp -d /tmp/lpvkit-slurm.XXXXXX)"
PIDS=()
SERVER=
SYSTEM_CONF=/etc/slurm/slurm.conf

log() { printf '[slurm-smoke %3ds] %s\n' "$(( $(date +%s) - START ))" "$*"; }

cleanup() {
    local status=$?
    if [[ -n "${SLURM_CONF:-}" ]] && command -v scancel >/dev/null; then
        scancel --full --quiet --user=root 2>/dev/null || true
    fi
    if [[ -n "$SERVER" ]]; then  # the mlflow server's process group (uvicorn runs in a child process)
        kill -TERM -- "-$SERVER" 2>/dev/null || true
        for _ in $(seq 300); do kill -0 -- "-$SERVER" 2>/dev/null || break; sleep 0.1; done  # graceful: up to 30 s
        kill -KILL -- "-$SERVER" 2>/dev/null || true
    fi
    for (( i=${#PIDS[@]}-1; i>=0; i-- )); do
        kill "${PIDS[i]}" 2>/dev/null || true
        for _ in $(seq 50); do kill -0 "${PIDS[i]}" 2>/dev/null || break; sleep 0.1; done
        kill -9 "${PIDS[i]}" 2>/dev/null || true
    done
    if [[ -L "$SYSTEM_CONF" && "$(readlink "$SYSTEM_CONF")" == "$WORK/slurm.conf" ]]; then
        rm -f "$SYSTEM_CONF"
        if [[ -e "$WORK/slurm.conf.system" ]]; then mv "$WORK/slurm.conf.system" "$SYSTEM_CONF"; fi
    fi
    if [[ $status -eq 0 && "${SLURM_SMOKE_KEEP:-0}" != 1 ]]; then
        rm -rf "$WORK"
    else
        log "kept $WORK (snakemake.log, slurm/*.log, mlflow/server.log, results/)"
    fi
    log "$( [[ $status -eq 0 ]] && echo PASSED || echo "FAILED (exit $status)" ) in $(( $(date +%s) - START )) s"
}
trap cleanup EXIT

[[ $(id -u) -eq 0 ]] || { echo "run as root: apt-get and the SLURM daemons need it" >&2; exit 2; }

log "installing slurmctld, slurmd, munge (apt) and requirements-cluster.txt (pip)"
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v munged >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null
fi
"$PYTHON" -m pip install --quiet --disable-pip-version-check -r "$ROOT/requirements-cluster.txt"
export PATH="$(dirname "$PYTHON"):$PATH"

log "starting munged, slurmctld, slurmd under $WORK"
mkdir -p "$WORK/munge" "$WORK/state" "$WORK/spool" "$WORK/slurm"
chmod 711 "$WORK/munge"
dd if=/dev/urandom of="$WORK/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$WORK/munge/munge.key"
munged --force --foreground --key-file="$WORK/munge/munge.key" --socket="$WORK/munge/munge.socket" \
    --pid-file="$WORK/munge/munged.pid" --log-file="$WORK/munge/munged.log" --seed-file="$WORK/munge/munged.seed" \
    > "$WORK/munge/munged.out" 2>&1 &
PIDS+=($!)
for _ in $(seq 50); do [[ -S "$WORK/munge/munge.socket" ]] && break; sleep 0.1; done

CPUS=$(nproc)
QUEUE=$(( 4 * CPUS ))  # jobs queued in SLURM at once: the next one starts when a core frees, not at the next poll
MEMORY_MB=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 ))
export SLURM_CONF="$WORK/slurm.conf"
cat > "$SLURM_CONF" <<EOF
ClusterName=lpvkit-smoke
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$PORT
SlurmdPort=$(( PORT + 1 ))
CommunicationParameters=NoCtldInAddrAny,NoInAddrAny
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$WORK/munge/munge.socket
StateSaveLocation=$WORK/state
SlurmdSpoolDir=$WORK/spool
SlurmctldPidFile=$WORK/slurmctld.pid
SlurmdPidFile=$WORK/slurmd.pid
SlurmctldLogFile=$WORK/slurmctld.log
SlurmdLogFile=$WORK/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
MinJobAge=300
SlurmdParameters=config_overrides
NodeName=$NODE NodeAddr=127.0.0.1 NodeHostname=$NODE CPUs=$CPUS RealMemory=$MEMORY_MB State=UNKNOWN
PartitionName=smoke Nodes=$NODE Default=YES MaxTime=INFINITE State=UP
EOF
mkdir -p "$(dirname "$SYSTEM_CONF")"
if [[ -e "$SYSTEM_CONF" || -L "$SYSTEM_CONF" ]]; then mv "$SYSTEM_CONF" "$WORK/slurm.conf.system"; fi
ln -s "$SLURM_CONF" "$SYSTEM_CONF"
slurmctld -D -i -f "$SLURM_CONF" > "$WORK/slurmctld.out" 2>&1 &
PIDS+=($!)
slurmd -D -N "$NODE" -f "$SLURM_CONF" > "$WORK/slurmd.out" 2>&1 &
PIDS+=($!)
for _ in $(seq 120); do
    [[ "$(sinfo -h -n "$NODE" -o %T 2>/dev/null)" == idle ]] && break
    sleep 0.5
done
[[ "$(sinfo -h -n "$NODE" -o %T)" == idle ]] || { echo "node $NODE did not come up" >&2; sinfo >&2; tail -20 "$WORK/slurmctld.log" "$WORK/slurmd.log" >&2; exit 1; }
log "cluster up: $(sinfo -h -o '%P %D %c %m %T')"

if [[ -z "${MLFLOW_TRACKING_URI:-}" ]]; then
    MLFLOW_PORT="${SLURM_SMOKE_MLFLOW_PORT:-$("$PYTHON" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')}"
    MLFLOW_TRACKING_URI="http://127.0.0.1:$MLFLOW_PORT"
    log "starting mlflow server on $MLFLOW_TRACKING_URI (store and artifacts under $WORK/mlflow)"
    mkdir -p "$WORK/mlflow"
    # setsid: the server leads its own process group, which the trap stops as a whole. No job runner: its
    # huey workers (GenAI jobs, unused by the tracking) slow the start and the stop.
    MLFLOW_DISABLE_TELEMETRY=true MLFLOW_SERVER_ENABLE_JOB_EXECUTION=false setsid "$(dirname "$PYTHON")/mlflow" server \
        --backend-store-uri "sqlite:///$WORK/mlflow/server.db" --artifacts-destination "$WORK/mlflow/artifacts" \
        --host 127.0.0.1 --port "$MLFLOW_PORT" --workers 1 > "$WORK/mlflow/server.log" 2>&1 &
    SERVER=$!
    READY_BY=$(( SECONDS + 180 ))
    until "$PYTHON" -c 'import sys, urllib.request; urllib.request.urlopen(sys.argv[1] + "/health", timeout=2)' \
            "$MLFLOW_TRACKING_URI" 2>/dev/null; do
        kill -0 "$SERVER" 2>/dev/null || { echo "mlflow server exited:" >&2; tail -30 "$WORK/mlflow/server.log" >&2; exit 1; }
        (( SECONDS < READY_BY )) || { echo "mlflow server not ready in 180 s:" >&2; tail -30 "$WORK/mlflow/server.log" >&2; exit 1; }
        sleep 0.5
    done
fi
export MLFLOW_TRACKING_URI
log "jobs track to MLFLOW_TRACKING_URI=$MLFLOW_TRACKING_URI"

OVERRIDE="$WORK/override.yaml"
echo "results: $WORK/results" > "$OVERRIDE"
if [[ -n "${SWEEP_METHODS:-}" ]]; then
    printf 'sweep:\n  methods: [%s]\n' "$(echo $SWEEP_METHODS | tr ' ' ',')" >> "$OVERRIDE"
fi

log "snakemake --workflow-profile profiles/slurm on config/smoke.yaml -> $WORK/results"
cd "$ROOT"
SNAKEMAKE=(snakemake --workflow-profile profiles/slurm --configfile config/smoke.yaml "$OVERRIDE"
           --jobs "$QUEUE" --cores "$QUEUE" --slurm-no-account --slurm-status-command squeue
           --slurm-init-seconds-before-status-checks 5 --slurm-logdir "$WORK/slurm" --slurm-keep-successful-logs
           --set-threads "train_dnn_stack=$CPUS" "train_dnn=$CPUS" --latency-wait 10)
if ! "${SNAKEMAKE[@]}" > "$WORK/snakemake.log" 2>&1; then
    tail -60 "$WORK/snakemake.log" >&2
    exit 1
fi

log "checking the results and the sbatch submissions"
"${SNAKEMAKE[@]}" --dry-run > "$WORK/dry-run.log" 2>&1
grep -q "Nothing to be done" "$WORK/dry-run.log" || { echo "targets missing after the run:" >&2; tail -40 "$WORK/dry-run.log" >&2; exit 1; }
for target in summary.csv summary.md data/pi_train.parquet data/pi_validation.parquet; do
    [[ -s "$WORK/results/$target" ]] || { echo "missing $WORK/results/$target" >&2; exit 1; }
done
JOBS=$(grep -cE '^localrule |^rule ' "$WORK/snakemake.log" || true)
LOCAL=$(grep -c '^localrule ' "$WORK/snakemake.log" || true)
SUBMITTED=$(grep -c 'has been submitted with SLURM jobid' "$WORK/snakemake.log" || true)
ACCEPTED=$(grep -c '_slurm_rpc_submit_batch_job: JobId=' "$WORK/slurmctld.log" || true)
COMPLETED=$(grep -cE '_job_complete: JobId=[0-9]+ WEXITSTATUS 0$' "$WORK/slurmctld.log" || true)
log "jobs: $JOBS in the DAG ($LOCAL local), $SUBMITTED submitted by sbatch, $ACCEPTED accepted and $COMPLETED exited 0 in slurmctld"
if (( SUBMITTED == 0 || SUBMITTED != JOBS - LOCAL || ACCEPTED != SUBMITTED || COMPLETED != SUBMITTED )); then
    echo "not every job went through sbatch (see $WORK/snakemake.log, $WORK/slurmctld.log)" >&2
    exit 1
fi
log "every job ran through sbatch; cells: $(find "$WORK/results/sweep" -name model.npz | wc -l), figures: $(find "$WORK/results/figures" -type f | wc -l)"

log "checking the cell runs through the REST API of $MLFLOW_TRACKING_URI"
"$PYTHON" "$ROOT/tests/cluster/check_server_runs.py" "$MLFLOW_TRACKING_URI" "$WORK/results" config/smoke.yaml "$OVERRIDE"
