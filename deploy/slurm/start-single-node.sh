#!/usr/bin/env bash
# A real one-node Slurm cluster on this machine, for deploy/slurm/slurm-test.sh and for developers
# who want to try deploy/slurm/cursus.sbatch: Debian's slurm-wlm and munge, run as root.
#
#   deploy/slurm/start-single-node.sh install   # apt-get update + install slurm-wlm and munge (quiet)
#   deploy/slurm/start-single-node.sh start     # configure and start munged, slurmctld, slurmd
#   deploy/slurm/start-single-node.sh stop      # stop the daemons this script started
#
# `start` writes /etc/slurm/slurm.conf (only if there is none, or it is one this script wrote),
# creates a munge key if there is none, starts the daemons and waits (at most 90 s) until the node
# is idle. One node with the machine's CPUs and memory, a default partition `debug`, no
# accounting (sacct says so: use the job's output file and `scontrol show job`). With 2 CPUs, a job
# of more tasks than CPUs needs `sbatch --overcommit`. `stop` ends only the daemons whose pid files
# this script's configuration names (and munged if it started it), so that a rerun starts clean.
set -euo pipefail

conf=/etc/slurm/slurm.conf
marker="# written by cursus deploy/slurm/start-single-node.sh"
run_dir=/run/cursus-slurm
log_dir=/var/log/cursus-slurm

fail() {
  echo "start-single-node: $*" >&2
  exit 1
}

install_packages() {
  [ "$(id -u)" = 0 ] || fail "must run as root (apt-get install)"
  if command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v munged >/dev/null; then
    echo "start-single-node: slurm-wlm and munge already installed"
    return
  fi
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null
  echo "start-single-node: installed slurm-wlm and munge"
}

start_munge() {
  if [ ! -s /etc/munge/munge.key ]; then
    mkdir -p /etc/munge
    head -c 1024 /dev/urandom >/etc/munge/munge.key
  fi
  chown munge:munge /etc/munge /etc/munge/munge.key
  chmod 700 /etc/munge
  chmod 400 /etc/munge/munge.key
  mkdir -p /run/munge /var/log/munge /var/lib/munge
  chown munge:munge /run/munge /var/log/munge /var/lib/munge
  chmod 755 /run/munge
  if [ -S /run/munge/munge.socket.2 ] && munge -n </dev/null | unmunge >/dev/null 2>&1; then
    echo "start-single-node: munged already running"
    return
  fi
  runuser -u munge -- /usr/sbin/munged --force
  mkdir -p "$run_dir"
  touch "$run_dir/munged.ours"
  for _ in $(seq 50); do
    munge -n </dev/null | unmunge >/dev/null 2>&1 && return
    sleep 0.2
  done
  fail "munged did not answer within 10 s (see /var/log/munge/munged.log)"
}

write_conf() {
  if [ -e "$conf" ] && ! grep -qF "$marker" "$conf"; then
    fail "$conf exists and was not written by this script: not replacing it"
  fi
  local host cpus memory
  host="$(hostname -s)"
  cpus="$(nproc)"
  # RealMemory a little under the free memory, so that slurmd does not drain the node.
  memory="$(free -m | awk '/^Mem:/ { print int($2 * 0.9) }')"
  mkdir -p /etc/slurm "$run_dir" "$log_dir" /var/spool/cursus-slurm/ctld /var/spool/cursus-slurm/d
  cat >"$conf" <<EOF
$marker
ClusterName=cursus
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
StateSaveLocation=/var/spool/cursus-slurm/ctld
SlurmdSpoolDir=/var/spool/cursus-slurm/d
SlurmctldPidFile=$run_dir/slurmctld.pid
SlurmdPidFile=$run_dir/slurmd.pid
SlurmctldLogFile=$log_dir/slurmctld.log
SlurmdLogFile=$log_dir/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
# Jobs share the node by CPU (select/linear would give each job the whole node), so that the
# tasks of a job array run at the same time, as on a real cluster.
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SwitchType=switch/none
ReturnToService=2
SlurmdTimeout=60
InactiveLimit=0
KillWait=10
MinJobAge=600
NodeName=$host CPUs=$cpus RealMemory=$memory State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
}

daemon_running() {
  local pid_file="$run_dir/$1.pid"
  [ -s "$pid_file" ] && kill -0 "$(cat "$pid_file")" 2>/dev/null
}

start() {
  [ "$(id -u)" = 0 ] || fail "must run as root"
  command -v slurmctld >/dev/null || fail "slurm-wlm is not installed (run: $0 install)"
  start_munge
  write_conf
  # -c: no state from an earlier cluster (a rerun starts clean).
  daemon_running slurmctld || slurmctld -c
  for _ in $(seq 50); do
    scontrol ping 2>/dev/null | grep -q UP && break
    sleep 0.2
  done
  daemon_running slurmd || slurmd
  local host
  host="$(hostname -s)"
  for _ in $(seq 90); do
    state="$(sinfo --noheader --nodes="$host" --format=%t 2>/dev/null || true)"
    case "$state" in
      idle | mix | alloc)
        echo "start-single-node: node $host is $state ($(nproc) CPUs)"
        return
        ;;
      down* | drain*) scontrol update nodename="$host" state=resume 2>/dev/null || true ;;
    esac
    sleep 1
  done
  tail -20 "$log_dir/slurmctld.log" "$log_dir/slurmd.log" >&2 || true
  fail "node $host not idle after 90 s (state: ${state:-unknown})"
}

stop_daemon() {
  local name="$1" pid_file="$run_dir/$1.pid" pid
  [ -s "$pid_file" ] || return 0
  pid="$(cat "$pid_file")"
  kill "$pid" 2>/dev/null || return 0
  for _ in $(seq 50); do
    kill -0 "$pid" 2>/dev/null || return 0
    sleep 0.2
  done
  echo "start-single-node: $name (pid $pid) did not stop within 10 s: killing it" >&2
  kill -9 "$pid" 2>/dev/null || true
}

stop() {
  stop_daemon slurmd
  stop_daemon slurmctld
  if [ -e "$run_dir/munged.ours" ] && [ -s /run/munge/munged.pid ]; then
    kill "$(cat /run/munge/munged.pid)" 2>/dev/null || true
    rm -f "$run_dir/munged.ours"
  fi
  echo "start-single-node: stopped"
}

case "${1:-}" in
  install) install_packages ;;
  start) start ;;
  stop) stop ;;
  *)
    echo "usage: $0 install|start|stop" >&2
    exit 2
    ;;
esac
