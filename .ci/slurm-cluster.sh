#!/usr/bin/env bash
# A throw-away single-node Slurm cluster (munged, slurmctld, slurmd) for testing sweeps as real
# job arrays (tests/slurm.rs; deploy/slurm/sweep.sbatch).
#
#   .ci/slurm-cluster.sh start DIR   # start the daemons, state under DIR; wait until the node is idle
#   set -a; . DIR/env; set +a        # SLURM_CONF=DIR/slurm.conf, for sbatch, squeue, sinfo, scancel
#   .ci/slurm-cluster.sh stop DIR    # cancel the cluster's jobs, stop the daemons, wait for them
#
# Everything lives under DIR: slurm.conf, state and spool folders, logs (DIR/log/), a fresh munge
# key, munged's socket, pid and seed files. Nothing under /etc, /run or /var is read or written,
# so several clusters (own DIR, own ports) can run side by side and none touches a real
# installation. `stop` ends exactly the daemons `start` started, by their pid files (never by
# name) and waits until they have exited.
#
# Needs Debian's slurm-wlm and munge (apt-get install slurm-wlm munge); tested with Slurm 22.05
# and munge 0.5.15 as root, with no systemd and no cgroups (proctrack/linuxproc, task/none).
# Ports: the first free pair from 6817/6818 upwards, or SLURM_TEST_CTLD_PORT/SLURM_TEST_SLURMD_PORT.
set -euo pipefail
export PATH="$PATH:/usr/sbin:/sbin:/usr/local/sbin"   # the daemons live in sbin

usage() {
  echo "usage: $0 start|stop DIR" >&2
  exit 2
}
[ $# -eq 2 ] || usage
cmd=$1
case "$2" in
  /*) dir=$2 ;;
  *) dir=$PWD/$2 ;;
esac
case "$dir" in
  *[[:space:]]*) echo "$0: DIR must not contain white space: '$dir'" >&2; exit 2 ;;
esac

# pid file -> the program that must be running under that pid (a check against a stale pid
# file whose number the system has given to another process; nothing is looked up by name).
daemons=(
  "$dir/slurmd.pid slurmd"
  "$dir/slurmctld.pid slurmctld"
  "$dir/munge/munged.pid munged"
)

# The pid in pid file $1 if that process is alive (not a zombie) and runs program $2.
live_pid() {
  local file=$1 prog=$2 pid state exe
  [ -s "$file" ] || return 1
  pid=$(tr -dc '0-9' <"$file")
  [ -n "$pid" ] && [ -d "/proc/$pid" ] || return 1
  state=$(sed -e 's/^.*) //' -e 's/ .*//' "/proc/$pid/stat" 2>/dev/null) || return 1
  [ "$state" != Z ] && [ "$state" != X ] || return 1
  exe=$(tr '\0' ' ' <"/proc/$pid/cmdline" 2>/dev/null | cut -d' ' -f1) || return 1
  case "$(basename -- "$exe")" in
    "$prog" | "$prog"-wlm) echo "$pid" ;;
    *) return 1 ;;
  esac
}

port_in_use() {   # a TCP socket listens on port $1 (IPv4 or IPv6, any address)
  local hex
  hex=$(printf '%04X' "$1")
  grep -qE "^ *[0-9]+: [0-9A-F]+:$hex [0-9A-F]+:[0-9A-F]+ 0A " /proc/net/tcp /proc/net/tcp6 2>/dev/null
}

stop_cluster() {
  # Jobs first: a running job's slurmstepd outlives slurmd, so cancel and give them a moment.
  if [ -f "$dir/slurm.conf" ] && live_pid "$dir/slurmctld.pid" slurmctld >/dev/null; then
    local ids
    ids=$(SLURM_CONF="$dir/slurm.conf" squeue -h -o %A 2>/dev/null | sort -u | tr '\n' ' ') || ids=
    if [ -n "${ids// /}" ]; then
      # shellcheck disable=SC2086
      SLURM_CONF="$dir/slurm.conf" scancel $ids 2>/dev/null || true
      for _ in $(seq 1 50); do
        [ -z "$(SLURM_CONF="$dir/slurm.conf" squeue -h -o %A 2>/dev/null)" ] && break
        sleep 0.2
      done
    fi
  fi
  local entry file prog pid
  for entry in "${daemons[@]}"; do
    read -r file prog <<<"$entry"
    if pid=$(live_pid "$file" "$prog"); then
      kill -TERM "$pid" 2>/dev/null || true
      for _ in $(seq 1 100); do   # up to 10 s, then SIGKILL
        live_pid "$file" "$prog" >/dev/null || break
        sleep 0.1
      done
      if live_pid "$file" "$prog" >/dev/null; then
        echo "$0: $prog (pid $pid) ignored SIGTERM; sending SIGKILL" >&2
        kill -KILL "$pid" 2>/dev/null || true
        for _ in $(seq 1 50); do
          live_pid "$file" "$prog" >/dev/null || break
          sleep 0.1
        done
      fi
      if live_pid "$file" "$prog" >/dev/null; then
        echo "$0: $prog (pid $pid) is still running" >&2
        return 1
      fi
    fi
    rm -f "$file"
  done
}

start_cluster() {
  local missing="" p
  for p in munged mungekey slurmctld slurmd sinfo sbatch squeue scancel; do
    command -v "$p" >/dev/null 2>&1 || missing="$missing $p"
  done
  if [ -n "$missing" ]; then
    echo "$0: not installed:$missing (apt-get install slurm-wlm munge)" >&2
    exit 2
  fi
  local entry file prog
  for entry in "${daemons[@]}"; do
    read -r file prog <<<"$entry"
    if live_pid "$file" "$prog" >/dev/null; then
      echo "$0: a cluster is already running in $dir ($prog); stop it first" >&2
      exit 1
    fi
  done

  mkdir -p "$dir/state" "$dir/spool" "$dir/log" "$dir/munge"
  # munged insists that every folder above its socket is searchable by all, that the socket's
  # folder is not writable by others and that the key is private.
  chmod 755 "$dir" "$dir/munge"
  rm -f "$dir/munge/munge.key"
  mungekey --create --keyfile="$dir/munge/munge.key"
  chmod 600 "$dir/munge/munge.key"

  # Two free TCP ports: slurmctld's and slurmd's.
  local ctld=${SLURM_TEST_CTLD_PORT:-} slurmd_port=${SLURM_TEST_SLURMD_PORT:-}
  if [ -z "$ctld" ] || [ -z "$slurmd_port" ]; then
    ctld=6817
    while port_in_use "$ctld" || port_in_use $((ctld + 1)); do
      ctld=$((ctld + 2))
      [ "$ctld" -lt 7817 ] || { echo "$0: no free port pair in 6817-7817" >&2; exit 1; }
    done
    slurmd_port=$((ctld + 1))
  fi

  # The node as slurmd will see it: all CPUs, and a little less memory than the machine has
  # (a node that reports less than RealMemory would be drained).
  local cpus mem_mb user
  cpus=$(nproc)
  mem_mb=$(awk '/^MemTotal:/ { printf "%d", $2 / 1024 * 0.9 }' /proc/meminfo)
  user=$(id -un)

  cat >"$dir/slurm.conf" <<EOF
# Written by .ci/slurm-cluster.sh: a single-node test cluster, everything under $dir.
ClusterName=local
SlurmctldHost=localhost
SlurmctldPort=$ctld
SlurmdPort=$slurmd_port
SlurmUser=$user
SlurmdUser=$user
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
ReturnToService=2
MpiDefault=none
JobCompType=jobcomp/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MaxArraySize=10001
MinJobAge=3600
NodeName=localhost CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF

  local t0 state
  t0=$(date +%s.%N)
  munged --socket="$dir/munge/munge.socket" --pid-file="$dir/munge/munged.pid" \
    --key-file="$dir/munge/munge.key" --log-file="$dir/log/munged.log" \
    --seed-file="$dir/munge/munged.seed" \
    || { echo "$0: munged did not start:" >&2; tail -n 5 "$dir/log/munged.log" >&2 || true; stop_cluster; exit 1; }
  export SLURM_CONF="$dir/slurm.conf"
  # -i: ignore any saved state (a fresh cluster every time).
  slurmctld -i -f "$SLURM_CONF" \
    || { echo "$0: slurmctld did not start" >&2; tail -n 20 "$dir/log/slurmctld.log" >&2 || true; stop_cluster; exit 1; }
  slurmd -f "$SLURM_CONF" -N localhost \
    || { echo "$0: slurmd did not start" >&2; tail -n 20 "$dir/log/slurmd.log" >&2 || true; stop_cluster; exit 1; }

  state=
  local n=0 dead=""
  for n in $(seq 1 300); do   # up to 30 s
    state=$(sinfo -h -n localhost -o %t 2>/dev/null | head -n 1) || state=
    [ "$state" = idle ] && break
    if [ "$n" -ge 20 ]; then  # after 2 s, a daemon that has died will not come back
      for entry in "${daemons[@]}"; do
        read -r file prog <<<"$entry"
        live_pid "$file" "$prog" >/dev/null || dead="$dead $prog"
      done
      [ -z "$dead" ] || { state="${state:-none}; exited:$dead"; break; }
    fi
    sleep 0.1
  done
  if [ "$state" != idle ]; then
    echo "$0: the node did not become idle (after $((n / 10)) s, state: '${state:-none}'); logs:" >&2
    for f in "$dir"/log/*.log; do
      echo "== $f" >&2
      tail -n 20 "$f" >&2 || true
    done
    stop_cluster
    exit 1
  fi

  cat >"$dir/env" <<EOF
SLURM_CONF=$dir/slurm.conf
EOF
  echo "slurm cluster up in $(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }') s:" \
    "SLURM_CONF=$dir/slurm.conf (ports $ctld, $slurmd_port; $cpus CPUs)" >&2
}

case "$cmd" in
  start) start_cluster ;;
  stop) stop_cluster ;;
  *) usage ;;
esac
