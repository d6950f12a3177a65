#!/usr/bin/env bash
# A real one-node Slurm cluster on this machine, from Debian's packages
# (munge, slurmctld, slurmd, slurm-client), to try `geoalign batch --engine
# slurm` and for its tests. Run as root (it writes /etc/slurm/slurm.conf and
# starts the daemons without systemd, so it also works in containers and CI).
#   slurm-local.sh start    write slurm.conf, start munged, slurmctld, slurmd;
#                           return once `sinfo` shows the node idle
#   slurm-local.sh stop     stop the daemons this script started
#   slurm-local.sh status   exit 0 when the node answers, print its state
# Idempotent: `start` on a running cluster returns at once. The node is
# `localhost` with this machine's CPUs and memory, in partition `debug`; no
# accounting (sacct is not available: geoalign reads squeue/scontrol).
# It refuses to overwrite a slurm.conf it did not write.
set -euo pipefail

CONF=/etc/slurm/slurm.conf
MARK="# written by geoalign scripts/slurm-local.sh"
STATE=/var/lib/slurm
LOGS=/var/log/slurm
CTLD_PID=/run/slurmctld.pid
SLURMD_PID=/run/slurmd.pid
MUNGE_PID=/run/munge/munged.pid

die() { echo "slurm-local: $*" >&2; exit 1; }

need_root() {
  [ "$(id -u)" -eq 0 ] || die "run as root (sudo $0 $*)"
  for b in munged slurmctld slurmd sinfo scontrol; do
    command -v "$b" >/dev/null || PATH=$PATH:/usr/sbin
    command -v "$b" >/dev/null || die "$b not installed (bash scripts/install-deps.sh)"
  done
}

alive() { [ -f "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

node_state() { sinfo -h -N -n localhost -o '%T' 2>/dev/null | head -1; }

write_conf() {
  local node ncpu mem
  # slurmd -C: this machine's CPUs, sockets, cores, threads and memory.
  node=$(slurmd -C | head -1 | sed -e 's/^NodeName=[^ ]* *//')
  ncpu=$(sed -n 's/.*CPUs=\([0-9]*\).*/\1/p' <<<"$node")
  mem=$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$node")
  local tmp
  tmp=$(mktemp)
  cat >"$tmp" <<EOF
$MARK
ClusterName=geoalign-local
SlurmctldHost=$(hostname -s)(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
StateSaveLocation=$STATE/slurmctld
SlurmdSpoolDir=$STATE/slurmd
SlurmctldPidFile=$CTLD_PID
SlurmdPidFile=$SLURMD_PID
SlurmctldLogFile=$LOGS/slurmctld.log
SlurmdLogFile=$LOGS/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=2,bf_interval=5
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
DefMemPerCPU=$((mem / ncpu))
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
ReturnToService=2
MinJobAge=900
KillWait=5
InactiveLimit=0
SlurmdTimeout=60
NodeName=localhost NodeAddr=127.0.0.1 $node State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
  if [ -f "$CONF" ] && ! grep -qxF "$MARK" "$CONF"; then
    rm -f "$tmp"
    die "$CONF exists and was not written by this script; not touching it"
  fi
  mkdir -p "$(dirname "$CONF")"
  if ! cmp -s "$tmp" "$CONF"; then install -m 0644 "$tmp" "$CONF"; fi
  rm -f "$tmp"
}

start_munge() {
  if munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then return; fi
  install -d -o munge -g munge -m 0755 /run/munge
  install -d -o munge -g munge -m 0700 /var/log/munge /etc/munge
  install -d -o munge -g munge -m 0711 /var/lib/munge
  [ -s /etc/munge/munge.key ] || runuser -u munge -- mungekey --create --keyfile=/etc/munge/munge.key
  runuser -u munge -- munged
  for _ in $(seq 50); do
    munge -n 2>/dev/null | unmunge >/dev/null 2>&1 && return
    sleep 0.1
  done
  die "munged did not start (see /var/log/munge/munged.log)"
}

start() {
  need_root
  case "$(node_state)" in
    idle* | mixed* | allocated* | completing*)
      echo "slurm-local: running (node localhost $(node_state))"
      return ;;
  esac
  write_conf
  mkdir -p "$STATE/slurmctld" "$STATE/slurmd" "$LOGS"
  start_munge
  alive "$CTLD_PID" || slurmctld
  alive "$SLURMD_PID" || slurmd -N localhost
  local state=""
  for _ in $(seq 300); do
    state=$(node_state || true)
    case "$state" in
      idle*) echo "slurm-local: started (node localhost idle, partition debug)"; return ;;
      down* | drain*) scontrol update nodename=localhost state=resume 2>/dev/null || true ;;
    esac
    sleep 0.1
  done
  die "node not idle after 30 s (state '${state}'; see $LOGS/slurmctld.log, $LOGS/slurmd.log)"
}

stop_pid() {  # stop_pid PIDFILE NAME
  alive "$1" || return 0
  local pid
  pid=$(cat "$1")
  kill "$pid"
  for _ in $(seq 100); do
    kill -0 "$pid" 2>/dev/null || return 0
    sleep 0.1
  done
  echo "slurm-local: $2 ($pid) did not stop in 10 s; sending SIGKILL" >&2
  kill -9 "$pid" 2>/dev/null || true
}

stop() {
  need_root
  [ -f "$CONF" ] && ! grep -qxF "$MARK" "$CONF" && die "$CONF was not written by this script"
  stop_pid "$SLURMD_PID" slurmd
  stop_pid "$CTLD_PID" slurmctld
  stop_pid "$MUNGE_PID" munged
  echo "slurm-local: stopped"
}

status() {
  local state
  state=$(node_state || true)
  if [ -z "$state" ]; then
    echo "slurm-local: not running"
    return 1
  fi
  echo "slurm-local: running (node localhost $state)"
  sinfo
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  status) status ;;
  *) sed -n '2,13p' "$0" >&2; exit 2 ;;
esac
