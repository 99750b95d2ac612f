#!/usr/bin/env bash
# Submits an envelope sweep to Slurm: an array job with one shard per task, and the assembly
# as a job that depends on it (afterok). Prints the two job ids.
#
#   bash scripts/slurm/submit.sh [--tasks N] [--wait] MODEL SPEEDS OUT_DIR [sweep flags...]
#
# --tasks N   array tasks (default 4); --wait   block until the assembly ends, exit with its code.
# Extra sbatch options go in SBATCH_OPTS (for example "--partition=short --time=02:00:00");
# ROAGUARD names the roaguard program the jobs run (an absolute path on a shared file system).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
tasks=4
wait=()
while [ $# -gt 0 ]; do
  case $1 in
    --tasks) tasks=$2; shift 2 ;;
    --wait) wait=(--wait); shift ;;
    *) break ;;
  esac
done
[ $# -ge 3 ] || { echo "usage: $0 [--tasks N] [--wait] MODEL SPEEDS OUT_DIR [sweep flags...]" >&2; exit 2; }
mkdir -p "$3"
logs="$3/slurm-logs"
mkdir -p "$logs"
# shellcheck disable=SC2086
array=$(sbatch --parsable ${SBATCH_OPTS:-} --array="1-$tasks" --output="$logs/sweep-%A_%a.out" \
  "$here/sweep-array.sbatch" "$@")
echo "array job $array: $tasks tasks"
# shellcheck disable=SC2086
assemble=$(sbatch --parsable ${SBATCH_OPTS:-} --dependency="afterok:$array" --kill-on-invalid-dep=yes \
  --output="$logs/assemble-%j.out" "${wait[@]}" "$here/assemble.sbatch" "$@") || {
  echo "assembly job failed (see $logs)" >&2
  exit 1
}
echo "assembly job $assemble (after $array)"
