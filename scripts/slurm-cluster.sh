#!/usr/bin/env bash
# A one-node Slurm cluster on this machine (controller and node daemons on
# localhost), to try and test the grid's job arrays; see docs/cluster.md.
#
#   scripts/slurm-cluster.sh up       install what is missing, configure, start, wait for the node
#   scripts/slurm-cluster.sh down     cancel its jobs, stop every daemon it started
#   scripts/slurm-cluster.sh status   what is running
#   scripts/slurm-cluster.sh env      the line to source so that sinfo, sbatch, … use it
#
# Needs root (apt-get, daemons). Configuration, state and logs live under
# $LPOPL_SLURM_DIR (default /var/lib/lpopl-slurm); /etc/slurm is never touched, so
# the commands need SLURM_CONF=$LPOPL_SLURM_DIR/slurm.conf (`eval "$(… env)"`).
# Both commands are idempotent: `up` on a running cluster only checks it, `down`
# on a stopped one does nothing. A munged that was running before `up` (a machine's
# own) is used and left alone.
set -euo pipefail

BASE=${LPOPL_SLURM_DIR:-/var/lib/lpopl-slurm}
CONF=$BASE/slurm.conf
WAIT=${LPOPL_SLURM_WAIT:-60} # seconds to wait for the node to come up
PARTITION=lpopl

say() { echo "slurm-cluster: $*" >&2; }
die() {
  say "error: $*"
  exit 1
}

need_root() {
  [ "$(id -u)" -eq 0 ] || die "must run as root (it installs packages and starts daemons)"
}

# The pid in file $1 if that process is alive.
live_pid() {
  local pid
  [ -s "$1" ] || return 1
  pid=$(cat "$1")
  [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null && echo "$pid"
}

install_missing() {
  local missing=()
  command -v slurmctld >/dev/null || missing+=(slurmctld)
  command -v slurmd >/dev/null || missing+=(slurmd)
  command -v sbatch >/dev/null || missing+=(slurm-client)
  command -v munged >/dev/null || missing+=(munge)
  [ ${#missing[@]} -eq 0 ] && return 0
  command -v apt-get >/dev/null ||
    die "missing ${missing[*]} and no apt-get to install them; install Slurm (slurmctld, slurmd, client) and munge"
  say "installing ${missing[*]} (apt-get)"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  # The packages' own service scripts cannot start anything without an init
  # system; the daemons are started below.
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  for c in slurmctld slurmd sbatch munged; do
    command -v "$c" >/dev/null || die "$c is still missing after apt-get install"
  done
}

munge_works() { munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }

start_munge() {
  if munge_works; then
    [ -n "$(live_pid "$BASE/munged.pid" || true)" ] || say "using the munged already running"
    return 0
  fi
  if [ ! -s /etc/munge/munge.key ]; then
    say "creating /etc/munge/munge.key"
    mkdir -p /etc/munge
    if command -v mungekey >/dev/null; then
      mungekey --create --keyfile=/etc/munge/munge.key
    else
      dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
    fi
  fi
  local user=root
  id munge >/dev/null 2>&1 && user=munge
  mkdir -p /run/munge /var/lib/munge /var/log/munge
  chown "$user" /etc/munge /etc/munge/munge.key /run/munge /var/lib/munge /var/log/munge
  chmod 0700 /etc/munge
  chmod 0400 /etc/munge/munge.key
  chmod 0755 /run/munge
  say "starting munged (as $user)"
  rm -f /run/munge/munged.pid
  if [ "$user" = root ]; then
    munged --force
  else
    runuser -u munge -- munged
  fi
  for _ in $(seq 50); do
    munge_works && break
    sleep 0.1
  done
  munge_works || die "munged does not answer; see /var/log/munge/munged.log"
  cp /run/munge/munged.pid "$BASE/munged.pid"
}

write_conf() {
  local host cpus mem_mb
  host=$(hostname -s)
  cpus=$(nproc)
  # Leave a tenth of the memory (at least 256 MB) to the system.
  mem_mb=$(free -m | awk '/^Mem:/ { m = int($2 * 0.9); if ($2 - m < 256) m = $2 - 256; print m }')
  [ "$mem_mb" -gt 0 ] || die "cannot read this machine's memory from free -m"
  mkdir -p "$BASE/state" "$BASE/spool" "$BASE/log"
  local tmp=$CONF.tmp
  cat >"$tmp" <<EOF
# One-node Slurm for lpopl, written by scripts/slurm-cluster.sh; rewritten by every \`up\`.
ClusterName=lpopl
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$BASE/state
SlurmdSpoolDir=$BASE/spool
SlurmctldPidFile=$BASE/slurmctld.pid
SlurmdPidFile=$BASE/slurmd.pid
SlurmctldLogFile=$BASE/log/slurmctld.log
SlurmdLogFile=$BASE/log/slurmd.log
# No cgroups needed: processes are tracked by parentage, tasks are not confined.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
# Jobs may be requeued (scontrol requeue, sbatch --requeue, a failed node).
JobRequeue=1
ReturnToService=2
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
# Keep finished jobs visible to scontrol for 10 minutes.
MinJobAge=600
# SIGTERM, then SIGKILL this many seconds later, on scancel and requeue.
KillWait=5
# The node as written here (this machine's cores and memory), not as probed.
SlurmdParameters=config_overrides
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=$PARTITION Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  mv "$tmp" "$CONF"
  say "wrote $CONF: node $host, $cpus CPUs, $mem_mb MB, partition $PARTITION"
}

node_state() { SLURM_CONF=$CONF sinfo -h -N -o %T 2>/dev/null | head -n1; }

up() {
  need_root
  install_missing
  mkdir -p "$BASE"
  if [ -n "$(live_pid "$BASE/slurmctld.pid" || true)" ] && [ -n "$(live_pid "$BASE/slurmd.pid" || true)" ]; then
    say "already running"
  else
    write_conf
    start_munge
    if [ -z "$(live_pid "$BASE/slurmctld.pid" || true)" ]; then
      say "starting slurmctld"
      slurmctld -f "$CONF"
    fi
    if [ -z "$(live_pid "$BASE/slurmd.pid" || true)" ]; then
      say "starting slurmd"
      slurmd -f "$CONF"
    fi
  fi
  local state="" t=0
  while [ "$t" -lt "$WAIT" ]; do
    state=$(node_state)
    case $state in
    idle | mixed | allocated | completing) break ;;
    esac
    sleep 1
    t=$((t + 1))
  done
  case $state in
  idle | mixed | allocated | completing) ;;
  *)
    say "error: the node is '${state:-unknown}' after ${WAIT}s, not idle; the logs say:"
    tail -n 5 "$BASE/log/slurmctld.log" "$BASE/log/slurmd.log" >&2 || true
    exit 1
    ;;
  esac
  say "up: node $(hostname -s) is $state (${t}s); use it with: export SLURM_CONF=$CONF"
  SLURM_CONF=$CONF sinfo >&2
}

# Sends SIGTERM to the pid in file $2 (daemon $1), waits, then SIGKILL.
stop_daemon() {
  local pid
  pid=$(live_pid "$2" || true)
  if [ -z "$pid" ]; then
    rm -f "$2"
    return 0
  fi
  say "stopping $1 (pid $pid)"
  kill "$pid" 2>/dev/null || true
  for _ in $(seq 100); do
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.1
  done
  if kill -0 "$pid" 2>/dev/null; then
    say "$1 did not stop in 10 s; killing it"
    kill -9 "$pid" 2>/dev/null || true
  fi
  rm -f "$2"
}

down() {
  need_root
  if [ -n "$(live_pid "$BASE/slurmctld.pid" || true)" ]; then
    local jobs
    jobs=$(SLURM_CONF=$CONF squeue -h -o %i 2>/dev/null | wc -l)
    if [ "$jobs" -gt 0 ]; then
      say "cancelling $jobs job(s)"
      SLURM_CONF=$CONF scancel --full --quiet --partition=$PARTITION || true
      for _ in $(seq 30); do
        [ "$(SLURM_CONF=$CONF squeue -h -o %i 2>/dev/null | wc -l)" -eq 0 ] && break
        sleep 1
      done
    fi
  fi
  stop_daemon slurmd "$BASE/slurmd.pid"
  stop_daemon slurmctld "$BASE/slurmctld.pid"
  stop_daemon munged "$BASE/munged.pid"
  # A job step whose slurmd went away first would be left behind; none may be
  # (only looked for when no other slurmd runs here, whose steps these could be).
  local steps=""
  pgrep -x slurmd >/dev/null || steps=$(pgrep -x slurmstepd || true)
  if [ -n "$steps" ]; then
    say "stopping leftover slurmstepd: $steps"
    # shellcheck disable=SC2086
    kill $steps 2>/dev/null || true
  fi
  say "down"
}

status() {
  local d
  for d in slurmctld slurmd munged; do
    if pid=$(live_pid "$BASE/$d.pid"); then
      echo "$d: running (pid $pid)"
    else
      echo "$d: not running"
    fi
  done
  if [ -n "$(live_pid "$BASE/slurmctld.pid" || true)" ]; then
    SLURM_CONF=$CONF sinfo
  fi
}

case ${1:-} in
up) up ;;
down) down ;;
status) status ;;
env) echo "export SLURM_CONF=$CONF" ;;
*)
  echo "usage: $0 up|down|status|env" >&2
  exit 2
  ;;
esac
