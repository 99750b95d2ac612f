#!/usr/bin/env bash
# A single-node Slurm cluster on this machine, for tests: munged, slurmctld and slurmd on
# localhost with the machine's cores, configured under a state folder (default
# target/slurm). Debian packages: slurm-wlm, munge (installed when missing; needs root).
#
#   bash scripts/slurm/local-cluster.sh start [DIR]   # prints the SLURM_CONF to export
#   bash scripts/slurm/local-cluster.sh stop [DIR]
#
# Exit code 3 when the daemons cannot start here (no root, no packages, a sandbox that
# refuses them): callers print "SKIPPED: slurm unavailable".
set -euo pipefail
cmd=${1:-start}
dir=$(realpath -m "${2:-target/slurm}")
conf="$dir/slurm.conf"

stop() {
  for p in slurmd slurmctld munged; do
    [ -f "$dir/$p.pid" ] && kill "$(cat "$dir/$p.pid")" 2>/dev/null || true
    rm -f "$dir/$p.pid"
  done
}

if [ "$cmd" = stop ]; then
  stop
  exit 0
fi

if [ "$(id -u)" != 0 ]; then
  echo "local-cluster: needs root (slurmd runs jobs as their users)" >&2
  exit 3
fi
if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
  echo "local-cluster: installing slurm-wlm and munge"
  { DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null 2>&1 \
    || { apt-get update -qq >/dev/null 2>&1 \
      && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null 2>&1; }; } || {
    echo "local-cluster: could not install slurm-wlm and munge" >&2
    exit 3
  }
fi
stop
mkdir -p "$dir"/{spool,state,munge,log}
chmod 700 "$dir/munge"
host=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 512 ))
cat > "$conf" <<CONF
# Written by scripts/slurm/local-cluster.sh: one node, this machine.
ClusterName=roaguard-local
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
SlurmctldPort=6817
SlurmdPort=6818
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
NodeName=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
# Munge: a fresh key, a socket in the state folder.
dd if=/dev/urandom bs=1 count=1024 of="$dir/munge/munge.key" 2>/dev/null
chmod 400 "$dir/munge/munge.key"
munged --force --key-file="$dir/munge/munge.key" --socket="$dir/munge/socket" \
  --pid-file="$dir/munged.pid" --log-file="$dir/log/munged.log" --seed-file="$dir/munge/seed" \
  || { echo "local-cluster: munged did not start (see $dir/log/munged.log)" >&2; exit 3; }
# Slurm's auth/munge plugin finds the socket through its own option.
echo "AuthInfo=socket=$dir/munge/socket" >> "$conf"
export SLURM_CONF="$conf"
slurmctld -f "$conf" || { echo "local-cluster: slurmctld did not start (see $dir/log/slurmctld.log)" >&2; stop; exit 3; }
slurmd -f "$conf" || { echo "local-cluster: slurmd did not start (see $dir/log/slurmd.log)" >&2; stop; exit 3; }
for _ in $(seq 1 30); do
  if sinfo -h -o %T 2>/dev/null | grep -qE '^(idle|mixed|allocated)'; then
    echo "SLURM_CONF=$conf"
    exit 0
  fi
  sleep 1
done
echo "local-cluster: the node did not come up (sinfo: $(sinfo -h 2>&1 | head -1); logs in $dir/log)" >&2
stop
exit 3
