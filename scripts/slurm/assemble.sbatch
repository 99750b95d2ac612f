#!/usr/bin/env bash
# Assembles a sweep's certificate set from the points the array tasks wrote; submitted with
# --dependency=afterok on the array job, so it runs when every task has succeeded. It names
# every point that is missing or invalid and fails then.
#
#   sbatch --dependency=afterok:ARRAY_JOB scripts/slurm/assemble.sbatch MODEL SPEEDS OUT_DIR [sweep flags...]
#SBATCH --job-name=roaguard-assemble
#SBATCH --cpus-per-task=1
#SBATCH --output=roaguard-assemble-%j.out
set -euo pipefail
model=$1 speeds=$2 out_dir=$3
shift 3
exec "${ROAGUARD:-roaguard}" sweep "$model" --speeds "$speeds" --out-dir "$out_dir" --assemble "$@"
