#!/usr/bin/env bash
# One shard of an envelope sweep per array task: task K of N runs `roaguard sweep ... --shard K/N`,
# writing its points' certificates and reports into the shared output folder. Points whose
# certificate is already there and valid are not computed again, so a task that was killed
# or failed can simply be run again.
#
#   sbatch --array=1-N scripts/slurm/sweep-array.sbatch MODEL SPEEDS OUT_DIR [sweep flags...]
#
# ROAGUARD names the roaguard program (default: roaguard on PATH).
#SBATCH --job-name=roaguard-sweep
#SBATCH --cpus-per-task=1
#SBATCH --output=roaguard-sweep-%A_%a.out
set -euo pipefail
: "${SLURM_ARRAY_TASK_ID:?run this with sbatch --array=1-N}"
model=$1 speeds=$2 out_dir=$3
shift 3
export RAYON_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}" OPENBLAS_NUM_THREADS=1
exec "${ROAGUARD:-roaguard}" sweep "$model" --speeds "$speeds" --out-dir "$out_dir" \
  --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" "$@"
