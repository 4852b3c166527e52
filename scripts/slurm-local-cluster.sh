#!/usr/bin/env bash
# A one-node Slurm cluster on localhost, for trying `pigoal sweep --backend slurm` and for CI.
#
#   bash scripts/slurm-local-cluster.sh COMMAND [ARG…]
#
# installs Slurm and munge from Debian's packages where they are missing (as root), starts
# munged, slurmctld and slurmd with their files in a fresh temporary folder, runs COMMAND with
# SLURM_CONF pointing at the cluster, and stops every daemon it started, by its PID, however
# COMMAND ends. Its exit status is COMMAND's.
#
# Environment: PIGOAL_SLURM_CPUS, the CPUs the node advertises (default 4: more than this
# machine has, so that array tasks run side by side); PIGOAL_SLURM_BASE, the folder to use.
#
# The cluster has no slurmdbd, so no sacct; pigoal does not need it (each task writes its run's
# status.json, and squeue keeps ended tasks for MinJobAge = 600 s).
set -euo pipefail

if [ $# -eq 0 ]; then
  echo "usage: bash scripts/slurm-local-cluster.sh COMMAND [ARG…]" >&2
  exit 2
fi
if [ "$(id -u)" -ne 0 ]; then
  echo "slurm-local-cluster.sh runs the daemons as root; run it as root (or under sudo)" >&2
  exit 2
fi

START=$(date +%s)
say() { echo "[slurm-local-cluster $(($(date +%s) - START))s] $*"; }

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
  || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
  say "installing slurmctld slurmd slurm-client munge from Debian's packages"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null
fi

BASE=${PIGOAL_SLURM_BASE:-$(mktemp -d /tmp/pigoal-slurm.XXXXXX)}
CPUS=${PIGOAL_SLURM_CPUS:-4}
# munged runs as its own user and must reach its folders: mktemp's 0700 would stop it.
chmod 755 "$BASE"
mkdir -p "$BASE"/{etc,log,run,spool/ctld,spool/d,munge/etc,munge/run,munge/log,munge/lib}
export SLURM_CONF=$BASE/etc/slurm.conf
PID_FILES=() # in start order; stopped in reverse

stop_daemons() {
  local status=$?
  set +e
  for ((i = ${#PID_FILES[@]} - 1; i >= 0; i--)); do
    local file=${PID_FILES[$i]}
    [ -s "$file" ] || continue
    local pid
    pid=$(cat "$file")
    kill "$pid" 2>/dev/null || continue
    for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    if kill -0 "$pid" 2>/dev/null; then
      say "$(basename "$file" .pid) (pid $pid) ignored SIGTERM; SIGKILL"
      kill -9 "$pid"
    fi
  done
  if [ "$status" -ne 0 ]; then
    for log in slurmctld slurmd; do
      echo "--- last lines of $BASE/log/$log.log"
      tail -15 "$BASE/log/$log.log" 2>/dev/null
    done
  fi
  say "daemons stopped; exit $status"
  exit "$status"
}
trap stop_daemons EXIT

# munge: the key folder private, the socket folder world-readable, or munged refuses to start.
MUNGE=$BASE/munge
dd if=/dev/urandom of="$MUNGE/etc/munge.key" bs=1024 count=1 status=none
chown -R munge:munge "$MUNGE"
chmod 755 "$MUNGE" "$MUNGE/run"
chmod 700 "$MUNGE/etc" "$MUNGE/log" "$MUNGE/lib"
chmod 400 "$MUNGE/etc/munge.key"
PID_FILES+=("$MUNGE/run/munged.pid")
runuser -u munge -- munged --key-file="$MUNGE/etc/munge.key" --socket="$MUNGE/run/munge.socket" \
  --pid-file="$MUNGE/run/munged.pid" --log-file="$MUNGE/log/munged.log" --seed-file="$MUNGE/lib/munged.seed"

cat >"$SLURM_CONF" <<EOF
ClusterName=pigoal-local
SlurmctldHost=localhost
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$MUNGE/run/munge.socket
SlurmctldPort=6817
SlurmdPort=6818
StateSaveLocation=$BASE/spool/ctld
SlurmdSpoolDir=$BASE/spool/d
SlurmctldPidFile=$BASE/run/slurmctld.pid
SlurmdPidFile=$BASE/run/slurmd.pid
SlurmctldLogFile=$BASE/log/slurmctld.log
SlurmdLogFile=$BASE/log/slurmd.log
# No cgroups and no systemd here: processes are tracked through /proc.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
# Schedule at once on submission and at each job's end.
SchedulerParameters=batch_sched_delay=0,sched_min_interval=0
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
KillWait=5
MinJobAge=600
# The node may advertise more CPUs than the machine has.
SlurmdParameters=config_overrides
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$CPUS RealMemory=16000 State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF

PID_FILES+=("$BASE/run/slurmctld.pid")
slurmctld
PID_FILES+=("$BASE/run/slurmd.pid")
slurmd -N localhost
for _ in $(seq 300); do
  [ "$(sinfo -h -n localhost -o %T 2>/dev/null)" = idle ] && break
  sleep 0.1
done
if [ "$(sinfo -h -n localhost -o %T 2>/dev/null)" != idle ]; then
  say "the node did not come up: $(sinfo -N 2>&1)"
  exit 1
fi
say "cluster up in $BASE: $(sinfo -h -o '%P %D nodes, %c CPUs, %T')"

set +e
"$@"
status=$?
set -e
say "$1 exited with $status"
exit "$status"
