#!/usr/bin/env bash
# A surgbench sweep on a Slurm cluster: one job array (a shard a task) and a merge job after it.
#
#   bash deploy/slurm/sweep.sbatch [SWEEP] [OUT]      # on a login node, from the repository
#
# submits this same file twice and returns at once:
#   1. a job array, task I = shard I of SHARDS, at most THROTTLE tasks at a time (Slurm's %K):
#        surgbench sweep SWEEP --out OUT --jobs $SLURM_CPUS_PER_TASK --resume
#      (surgbench takes the shard from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT and writes
#      OUT/shard-I-of-SHARDS/; --resume lets a requeued or resubmitted task continue);
#   2. a merge job that starts only when every task has succeeded (afterok):
#        surgbench sweep merge OUT/shard-*-of-SHARDS --out OUT
#      (it is cancelled, not left pending, when a task fails).
# It prints what it submitted on stderr and, as its last line on stdout, `array=<id> merge=<id>`.
# Logs: OUT/logs/sweep-<array id>_<shard>.out and OUT/logs/merge-<job id>.out.
# OUT, SWEEP and the binary must be on a file system that the compute nodes share.
#
# A failed or timed-out shard: run the same command again with the same OUT; every shard
# resumes from what it has (finished shards end at once) and the merge follows.
#
# What to edit for a site: the #SBATCH lines below (time, partition, account, memory) and the
# defaults under "What to run". Every default can also be overridden from the environment,
# e.g. SHARDS=32 THROTTLE=8 CPUS_PER_TASK=4 bash deploy/slurm/sweep.sbatch sweeps/x.toml,
# and sbatch's own variables work too (SBATCH_PARTITION, SBATCH_ACCOUNT, SBATCH_TIMELIMIT, ...).
#
# ---- Slurm options (read by sbatch for both jobs; "##SBATCH" lines are switched off) --------
#SBATCH --job-name=surgbench-sweep
#SBATCH --time=04:00:00
##SBATCH --partition=compute
##SBATCH --account=my-project
##SBATCH --mem-per-cpu=1G
#SBATCH --requeue
#SBATCH --open-mode=append
# (--time: the wall time of one shard, and of the merge. --requeue: a task that is preempted or
# whose node fails runs again and resumes. --open-mode=append: a requeued task adds to its log.
# The CPUs of a task are CPUS_PER_TASK below, not an #SBATCH line.)

set -euo pipefail

# ---- What to run: edit the defaults, or override them (positional arguments, environment) ---
SWEEP=${1:-${SWEEP:-sweeps/tracker_rate.toml}}          # the sweep file
OUT=${2:-${OUT:-results/$(basename -- "$SWEEP" .toml)}}   # the result folder (shared file system)
SHARDS=${SHARDS:-8}                             # the number of shards = array tasks
THROTTLE=${THROTTLE:-4}                         # at most this many tasks at once (0: no limit)
CPUS_PER_TASK=${CPUS_PER_TASK:-4}               # CPUs (= surgbench worker threads) a task
SURGBENCH=${SURGBENCH:-}                        # the binary; empty: target/release/surgbench
# ----------------------------------------------------------------------------------------------

die() { # exit code, message
  echo "sweep.sbatch: $2" >&2
  exit "$1"
}
abs() { case "$1" in /*) printf '%s\n' "$1" ;; *) printf '%s\n' "$PWD/$1" ;; esac; }
is_uint() { case "$1" in '' | *[!0-9]*) return 1 ;; *) return 0 ;; esac; }

if [ -n "${SLURM_ARRAY_TASK_ID:-}" ]; then
  # ---- inside an array task: one shard ----
  SURGBENCH=${SURGBENCH:-surgbench}
  # surgbench derives the shard from SLURM_ARRAY_TASK_ID (minus SLURM_ARRAY_TASK_MIN) and
  # SLURM_ARRAY_TASK_COUNT; that is shard I of SHARDS only for the whole array 0..SHARDS-1.
  count=${SLURM_ARRAY_TASK_COUNT:-}
  if [ -n "${SURGBENCH_SWEEP_SHARDS:-}" ] &&
    { [ "$count" != "$SURGBENCH_SWEEP_SHARDS" ] || [ "${SLURM_ARRAY_TASK_MIN:-0}" != 0 ]; }; then
    die 2 "this array has $count task(s) from index ${SLURM_ARRAY_TASK_MIN:-?}, but the sweep has $SURGBENCH_SWEEP_SHARDS shards: submit the whole array 0-$((SURGBENCH_SWEEP_SHARDS - 1)) (run 'bash deploy/slurm/sweep.sbatch' again with the same SWEEP and OUT; the shards resume)"
  fi
  echo "surgbench sweep: shard $SLURM_ARRAY_TASK_ID of $count, job ${SLURM_ARRAY_JOB_ID:-?}_$SLURM_ARRAY_TASK_ID" \
    "on $(hostname), ${SLURM_CPUS_PER_TASK:-1} CPUs, restart ${SLURM_RESTART_COUNT:-0}, $(date -Is)" >&2
  exec "$SURGBENCH" sweep "$SWEEP" --out "$OUT" --jobs "${SLURM_CPUS_PER_TASK:-1}" --resume
fi

if [ "${SURGBENCH_SWEEP_STAGE:-}" = merge ] && [ -n "${SLURM_JOB_ID:-}" ]; then
  # ---- the merge job, after every task has succeeded ----
  SURGBENCH=${SURGBENCH:-surgbench}
  shopt -s nullglob
  shards=("$OUT"/shard-*-of-"$SHARDS")
  [ ${#shards[@]} -gt 0 ] || die 1 "no shard folders $OUT/shard-*-of-$SHARDS to merge"
  echo "surgbench sweep merge: ${#shards[@]} shard folder(s) of $SHARDS into $OUT, job $SLURM_JOB_ID on $(hostname), $(date -Is)" >&2
  exec "$SURGBENCH" sweep merge "${shards[@]}" --out "$OUT"
fi

# ---- on a login node: check the input, submit the array and the merge ----
command -v sbatch >/dev/null 2>&1 || die 2 "sbatch is not on PATH (run this on a Slurm login node)"
is_count() { is_uint "$1" && [ "$1" -ge 1 ]; }
is_count "$SHARDS" || die 2 "SHARDS = '$SHARDS': must be a whole number >= 1"
is_uint "$THROTTLE" || die 2 "THROTTLE = '$THROTTLE': must be a whole number (0: no limit)"
is_count "$CPUS_PER_TASK" || die 2 "CPUS_PER_TASK = '$CPUS_PER_TASK': must be a whole number >= 1"
[ -f "$SWEEP" ] || die 2 "the sweep file '$SWEEP' does not exist (pass it, or set SWEEP)"
script=$(abs "${BASH_SOURCE[0]}")
if [ -z "$SURGBENCH" ]; then
  SURGBENCH=$(dirname -- "$script")/../../target/release/surgbench
elif [ "${SURGBENCH#*/}" = "$SURGBENCH" ]; then # a bare name: look it up on PATH now
  name=$SURGBENCH
  SURGBENCH=$(command -v -- "$name") || die 2 "SURGBENCH: '$name' is not on PATH"
fi
[ -x "$SURGBENCH" ] || die 2 "no surgbench binary at '$SURGBENCH' (cargo build --release, or set SURGBENCH)"
# Absolute paths: a job does not run this file from here, but a copy in Slurm's spool folder.
SWEEP=$(abs "$SWEEP")
OUT=$(abs "$OUT")
SURGBENCH=$(abs "$SURGBENCH")
mkdir -p "$OUT/logs" # Slurm does not create the folder of --output; a job without it fails
export SWEEP OUT SHARDS SURGBENCH

throttle="" at_once="all at once"
if [ "$THROTTLE" -gt 0 ]; then
  throttle="%$THROTTLE"
  at_once="at most $THROTTLE at once"
fi
# --export=ALL: the jobs see SWEEP, OUT, SHARDS, SURGBENCH (whatever the site's default).
array_id=$(SURGBENCH_SWEEP_SHARDS=$SHARDS sbatch --parsable --export=ALL \
  --array="0-$((SHARDS - 1))$throttle" --cpus-per-task="$CPUS_PER_TASK" \
  --output="$OUT/logs/sweep-%A_%a.out" "$script") || die 1 "sbatch refused the job array"
array_id=${array_id%%;*} # --parsable prints "id" or "id;cluster"
merge_id=$(SURGBENCH_SWEEP_STAGE=merge sbatch --parsable --export=ALL \
  --dependency="afterok:$array_id" --kill-on-invalid-dep=yes \
  --job-name=surgbench-merge --cpus-per-task=1 \
  --output="$OUT/logs/merge-%j.out" "$script") ||
  die 1 "sbatch refused the merge job; the array $array_id runs; merge by hand afterwards: $SURGBENCH sweep merge $OUT/shard-*-of-$SHARDS --out $OUT"
merge_id=${merge_id%%;*}

echo "sweep.sbatch: $SWEEP: $SHARDS shards as job array $array_id ($CPUS_PER_TASK CPUs each," \
  "$at_once); merge job $merge_id after all succeed -> $OUT (logs: $OUT/logs/)" >&2
echo "array=$array_id merge=$merge_id"
