#!/usr/bin/env bash
# Runs a `rigidseg farm slurm` job on a single-node Slurm started here, and checks its labels.
#
#   slurm.sh RIGIDSEG WORKDIR
#
# WORKDIR holds poses/ (pose-*.obj, rest.obj) and segment/ (one `rigidseg segment` run).
# Installs slurmctld, slurmd and munge with apt-get when missing (needs root), starts munged,
# slurmctld and slurmd with a minimal config under a fixed state directory, submits the map
# array and the afterok reduce job, waits, compares labels, and stops the daemons by PID —
# also any left running by an earlier, interrupted run.
set -euo pipefail
exe=$1
work=$2
here=$(cd "$(dirname "$0")" && pwd)
state=/tmp/rigidseg-slurm-test
pids=$state/pids

stop_daemons() {
    [ -d "$pids" ] || return 0
    for name in slurmd slurmctld munged; do
        local file=$pids/$name pid
        [ -f "$file" ] || continue
        pid=$(cat "$file")
        # Only our own daemon: the PID must still run the program we started.
        if kill -0 "$pid" 2>/dev/null && grep -q "$name" "/proc/$pid/comm" 2>/dev/null; then
            kill "$pid" 2>/dev/null || true
            for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
            kill -9 "$pid" 2>/dev/null || true
        fi
        rm -f "$file"
    done
}

show_logs() {
    for f in "$state"/*.log "$work"/slurm/*/logs/*.log; do
        [ -f "$f" ] && { echo "--- $f"; tail -n 20 "$f"; }
    done
}

stop_daemons
trap 'stop_daemons' EXIT

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null || ! command -v sbatch >/dev/null \
    || ! command -v munged >/dev/null; then
    if [ "$(id -u)" != 0 ]; then
        echo "slurm.sh: slurmctld, slurmd, slurm-client and munge are missing and only root can install them" >&2
        exit 1
    fi
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends \
        slurmctld slurmd slurm-client munge >/dev/null
fi

rm -rf "$state"
mkdir -p "$state/ctld" "$state/spool" "$state/munge" "$pids"
chmod 700 "$state/munge"
dd if=/dev/urandom of="$state/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$state/munge/munge.key"
socket=$state/munge/munge.socket
munged --foreground --force --key-file="$state/munge/munge.key" --socket="$socket" \
    --pid-file="$state/munge/munged.pid" --seed-file="$state/munge/munge.seed" \
    --log-file="$state/munged.log" >>"$state/munged.out" 2>&1 &
echo $! > "$pids/munged"
for _ in $(seq 50); do [ -S "$socket" ] && break; sleep 0.1; done

host=$(hostname -s)
# The node line as slurmd sees this machine (CPUs, sockets, memory), so it registers cleanly.
node=$(slurmd -C | head -n 1 | sed "s/^NodeName=[^ ]*/NodeName=$host NodeAddr=127.0.0.1/")
conf=$state/slurm.conf
cat > "$conf" <<CONF
ClusterName=rigidsegtest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=6917
SlurmdPort=6918
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/slurmctld.log
SlurmdLogFile=$state/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
MinJobAge=600
$node State=UNKNOWN
PartitionName=farmtest Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$conf

slurmctld -D -c -f "$conf" >>"$state/slurmctld.out" 2>&1 &
echo $! > "$pids/slurmctld"
slurmd -D -f "$conf" >>"$state/slurmd.out" 2>&1 &
echo $! > "$pids/slurmd"

idle=
for _ in $(seq 120); do
    if sinfo -h -o '%T' 2>/dev/null | grep -qx 'idle'; then idle=1; break; fi
    sleep 0.5
done
if [ -z "$idle" ]; then
    echo "slurm.sh: the node did not come up" >&2
    show_logs >&2
    exit 1
fi

# A blank and a quote in the job directory: sbatch, the array tasks and the reduce must keep it whole.
job="$work/slurm/a job's dir"
"$exe" farm slurm --cache "$work"/poses/pose-*.obj --mesh "$work/poses/rest.obj" --frames 1-24 --chunk 5 \
    --threads 1 --out "$job" --rigidseg "$exe" >/dev/null
ids=$(bash "$job/submit.sh")
echo "slurm.sh: submitted $ids"
reduce=${ids##*reduce=}

final=
for _ in $(seq 600); do
    info=$(scontrol show job "$reduce" 2>/dev/null || true)
    final=$(grep -o 'JobState=[A-Z_]*' <<<"$info" | cut -d= -f2 || true)
    case $final in
        COMPLETED | FAILED | CANCELLED | TIMEOUT | NODE_FAIL | OUT_OF_MEMORY) break ;;
    esac
    # A failed map task leaves the afterok reduce waiting for ever.
    if grep -q 'Reason=DependencyNeverSatisfied' <<<"$info"; then
        final="never run: a map task failed"
        break
    fi
    sleep 0.5
done
if [ "$final" != COMPLETED ]; then
    echo "slurm.sh: the reduce job ended as '${final:-unknown}'" >&2
    scontrol show job "$reduce" >&2 || true
    show_logs >&2
    exit 1
fi
"$here/same_labels.sh" "$work/segment" "$job/result" slurm
