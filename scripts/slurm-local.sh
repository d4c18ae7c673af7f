#!/usr/bin/env bash
# A single-node Slurm on this machine, for running a study as a job array where no cluster is at
# hand (and for testing that path): Debian's slurm-wlm and munge, one node with 2 CPUs, everything
# (configuration, munge key and socket, state, spool, logs, pid files) under one state directory.
#
#   scripts/slurm-local.sh start    install the packages if missing, start munged, slurmctld and
#                                   slurmd, wait until the node is idle
#   scripts/slurm-local.sh stop     cancel the cluster's jobs, end the three daemons by their pid
#                                   files (nothing else)
#   scripts/slurm-local.sh status   which daemons run, and sinfo
#
# Clients (sbatch, squeue, scontrol, scripts/slurm-study.sh) find this cluster through
# SLURM_CONF=$REACH_SLURM_STATE/etc/slurm.conf; scripts/slurm-study.sh sets it itself when the file
# exists. State directory: $REACH_SLURM_STATE, default /var/lib/reach-slurm. start and stop are
# idempotent; start and stop need root (apt-get, and slurmd runs jobs as their users).
set -euo pipefail

STATE=${REACH_SLURM_STATE:-/var/lib/reach-slurm}
CONF=$STATE/etc/slurm.conf
RUN=$STATE/run
# The key stays in munge/ (root only); the socket lives in munge-run/, which every user must
# be able to enter (jobs of other users authenticate through it too).
MUNGE_SOCKET=$STATE/munge-run/munge.socket.2
# How long start waits for the node to turn idle, and stop for a daemon to exit. Units: s.
IDLE_TIMEOUT=${REACH_SLURM_IDLE_TIMEOUT:-60}
STOP_TIMEOUT=20

die() {
  echo "slurm-local.sh: $*" >&2
  exit 1
}

need_root() {
  if [ "$(id -u)" -ne 0 ]; then
    die "$1 must run as root (it installs Debian packages and starts slurmd, which runs jobs as their users); run it with sudo or as root"
  fi
}

# The pid in FILE if that process is alive and is the daemon NAME; empty otherwise. Checking the
# command name keeps a stale pid file, whose pid was reused, from pointing stop at a stranger.
live_pid() {
  local file=$1 name=$2 pid
  [ -s "$file" ] || return 0
  pid=$(tr -dc '0-9' <"$file")
  [ -n "$pid" ] || return 0
  if [ -r "/proc/$pid/comm" ] && [ "$(cat "/proc/$pid/comm")" = "$name" ]; then
    echo "$pid"
  fi
}

install_packages() {
  local missing=()
  command -v munged >/dev/null 2>&1 || missing+=(munge)
  command -v slurmctld >/dev/null 2>&1 || missing+=(slurmctld)
  command -v slurmd >/dev/null 2>&1 || missing+=(slurmd)
  command -v sbatch >/dev/null 2>&1 || missing+=(slurm-client)
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "slurm-local.sh: installing slurm-wlm munge (missing: ${missing[*]})" >&2
  export DEBIAN_FRONTEND=noninteractive
  # Package lists on a fresh machine may be stale (their versions gone from the mirror).
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
}

write_config() {
  local host
  host=$(hostname -s)
  mkdir -p "$STATE"/{etc,munge,munge-run,ctld,spool,log} "$RUN"
  chmod 0700 "$STATE/munge"
  chmod 0755 "$STATE" "$STATE/munge-run"
  if [ ! -s "$STATE/munge/munge.key" ]; then
    # munge wants 32 to 1024 bytes of key, readable by its user only.
    (umask 077 && head -c 1024 /dev/urandom >"$STATE/munge/munge.key")
  fi
  # Written anew on each start (idempotent: the same host gives the same file), so a change of
  # host name or state directory cannot leave a stale node definition behind.
  cat >"$CONF.tmp" <<EOF
# Written by scripts/slurm-local.sh: a single-node cluster for reach studies.
ClusterName=reach-local
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$MUNGE_SOCKET
StateSaveLocation=$STATE/ctld
SlurmdSpoolDir=$STATE/spool
SlurmctldPidFile=$RUN/slurmctld.pid
SlurmdPidFile=$RUN/slurmd.pid
SlurmctldLogFile=$STATE/log/slurmctld.log
SlurmdLogFile=$STATE/log/slurmd.log
# No cgroups: this machine may not delegate them; processes are tracked by parentage.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
# No accounting database (sacct needs slurmdbd and MariaDB); each finished job is one line here.
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/filetxt
JobCompLoc=$STATE/log/jobcomp.log
# Finished jobs stay visible to squeue and scontrol for an hour.
MinJobAge=3600
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
SwitchType=switch/none
ReturnToService=2
# The node is what this file says (2 CPUs), whatever slurmd detects.
SlurmdParameters=config_overrides
SlurmctldTimeout=30
SlurmdTimeout=60
NodeName=$host NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
  mv "$CONF.tmp" "$CONF"
}

start_munged() {
  if [ -n "$(live_pid "$RUN/munged.pid" munged)" ]; then
    return 0
  fi
  # --force: munged refuses a key or socket directory owned by root unless told to; here root
  # owns everything by design.
  munged --force \
    --key-file="$STATE/munge/munge.key" \
    --socket="$MUNGE_SOCKET" \
    --pid-file="$RUN/munged.pid" \
    --log-file="$STATE/log/munged.log" \
    --seed-file="$STATE/munge/munged.seed"
}

start_slurmctld() {
  if [ -n "$(live_pid "$RUN/slurmctld.pid" slurmctld)" ]; then
    return 0
  fi
  # -c: a clean cluster on each start. Jobs saved by an earlier controller (one ended with jobs
  # still running, or a machine that went down) would otherwise hold the node for minutes, until
  # slurmctld gives up waiting for them to report.
  slurmctld -c -f "$CONF"
}

start_slurmd() {
  if [ -n "$(live_pid "$RUN/slurmd.pid" slurmd)" ]; then
    return 0
  fi
  slurmd -f "$CONF"
}

# Wait until the node is in one of the states given (sinfo's long names).
wait_node() {
  local deadline=$((SECONDS + IDLE_TIMEOUT)) state="" want
  while [ $SECONDS -lt $deadline ]; do
    state=$(SLURM_CONF=$CONF sinfo -h -N -o '%T' 2>/dev/null | head -n 1 || true)
    for want in "$@"; do
      [ "$state" = "$want" ] && return 0
    done
    sleep 0.5
  done
  echo "slurm-local.sh: the node is not idle after ${IDLE_TIMEOUT} s (state: ${state:-none})" >&2
  tail -n 20 "$STATE/log/slurmctld.log" "$STATE/log/slurmd.log" >&2 || true
  return 1
}

stop_daemon() {
  local name=$1 file=$RUN/$1.pid pid i
  pid=$(live_pid "$file" "$name")
  if [ -n "$pid" ]; then
    kill -TERM "$pid"
    for ((i = 0; i < STOP_TIMEOUT * 10; i++)); do
      [ -d "/proc/$pid" ] || break
      sleep 0.1
    done
    if [ -d "/proc/$pid" ]; then
      echo "slurm-local.sh: $name ($pid) did not exit after ${STOP_TIMEOUT} s; killing it" >&2
      kill -KILL "$pid" 2>/dev/null || true
    fi
    echo "stopped $name ($pid)"
  fi
  rm -f "$file"
}

cmd_start() {
  need_root start
  local t0=$SECONDS
  install_packages
  if [ -n "$(live_pid "$RUN/munged.pid" munged)" ] &&
    [ -n "$(live_pid "$RUN/slurmctld.pid" slurmctld)" ] &&
    [ -n "$(live_pid "$RUN/slurmd.pid" slurmd)" ]; then
    # Already up: leave it alone (its jobs too).
    wait_node idle mixed allocated
    echo "slurm-local.sh: already running; clients: export SLURM_CONF=$CONF"
    return 0
  fi
  write_config
  start_munged
  start_slurmctld
  start_slurmd
  wait_node idle
  echo "slurm-local.sh: node $(hostname -s) idle ($((SECONDS - t0)) s); clients: export SLURM_CONF=$CONF"
}

cmd_stop() {
  need_root stop
  # Jobs still in the cluster would outlive slurmd (slurmstepd and the job's processes): cancel
  # them while slurmctld can still deliver the signal.
  if [ -n "$(live_pid "$RUN/slurmctld.pid" slurmctld)" ] && [ -s "$CONF" ]; then
    local jobs i
    jobs=$(SLURM_CONF=$CONF squeue -h -t all -o '%T %A' 2>/dev/null | awk '$1 == "PENDING" || $1 == "RUNNING" || $1 == "SUSPENDED" || $1 == "COMPLETING" || $1 == "CONFIGURING" { print $2 }' || true)
    if [ -n "$jobs" ]; then
      echo "cancelling jobs ${jobs//$'\n'/ }"
      # shellcheck disable=SC2086
      SLURM_CONF=$CONF scancel $jobs 2>/dev/null || true
      for ((i = 0; i < STOP_TIMEOUT * 2; i++)); do
        [ -z "$(SLURM_CONF=$CONF squeue -h -t PENDING,RUNNING,SUSPENDED,COMPLETING,CONFIGURING -o '%A' 2>/dev/null || true)" ] && break
        sleep 0.5
      done
    fi
  fi
  stop_daemon slurmd
  stop_daemon slurmctld
  stop_daemon munged
}

cmd_status() {
  local up=0 name pid
  for name in munged slurmctld slurmd; do
    pid=$(live_pid "$RUN/$name.pid" "$name")
    if [ -n "$pid" ]; then
      echo "$name: running ($pid)"
      up=$((up + 1))
    else
      echo "$name: not running"
    fi
  done
  if [ -n "$(live_pid "$RUN/slurmctld.pid" slurmctld)" ]; then
    SLURM_CONF=$CONF sinfo -N || true
  fi
  [ $up -eq 3 ]
}

case ${1:-} in
  start) cmd_start ;;
  stop) cmd_stop ;;
  status) cmd_status ;;
  *)
    echo "usage: $0 start|stop|status   (state directory: $STATE)" >&2
    exit 2
    ;;
esac
