#!/usr/bin/env bash
# The Slurm test: a single-node cluster on this machine (local-cluster.sh), a 4-task array
# sweep of the GTM short period submitted with submit.sh, its assembly after it (afterok),
# and the assembled set compared byte for byte with the set a single-process sweep writes;
# the same for a two-variable envelope (speed x flight-path angle, 3 tasks).
# Then a killed shard: one point's certificate removed and another corrupted, the task run
# again, and the count of points it did not recompute. Prints "SKIPPED: slurm unavailable"
# (exit 0) where the daemons cannot start.
#
#   bash scripts/slurm/test.sh      # needs root; builds target/release/roaguard
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD
work=$root/target/slurm-test
rm -rf "$work"
mkdir -p "$work"
cargo build --release -q --bin roaguard
export ROAGUARD=$root/target/release/roaguard
model=gtm-sp-cubic speeds=40:55:5 flags=(--degree 2)
if ! out=$(bash scripts/slurm/local-cluster.sh start "$work/cluster" 2>&1); then
  echo "$out"
  echo "SKIPPED: slurm unavailable (the Slurm sweep test did not run)"
  exit 0
fi
export "${out##*$'\n'}"   # SLURM_CONF=...
trap 'bash scripts/slurm/local-cluster.sh stop "$work/cluster"' EXIT
echo "== a 4-task array sweep and its assembly on Slurm ($(sinfo -h -o '%P %D nodes, %c cpus' | head -1))"
(cd "$work" && bash "$root/scripts/slurm/submit.sh" --tasks 4 --wait "$model" "$speeds" "$work/slurm" "${flags[@]}")
cat "$work"/slurm/slurm-logs/sweep-*.out
echo "== the same sweep in one process"
"$ROAGUARD" -q sweep "$model" --speeds "$speeds" --out-dir "$work/single" "${flags[@]}"
cmp "$work/slurm/$model.set" "$work/single/$model.set"
echo "the set from Slurm is byte for byte the single-process set ($(stat -c %s "$work/single/$model.set") bytes)"
echo "== a two-variable envelope (trim speed x flight-path angle) on Slurm, 3 tasks"
(cd "$work" && bash "$root/scripts/slurm/submit.sh" --tasks 3 --wait "$model" 40,50 "$work/slurm2" --second fpa=-2,0,2 "${flags[@]}")
"$ROAGUARD" -q sweep "$model" --speeds 40,50 --second fpa=-2,0,2 --out-dir "$work/single2" "${flags[@]}"
cmp "$work/slurm2/$model.set" "$work/single2/$model.set"
echo "the two-variable set from Slurm is byte for byte the single-process set ($(stat -c %s "$work/single2/$model.set") bytes)"
echo "== a shard killed while it runs, then run again on Slurm"
killed=$work/killed
mkdir -p "$killed"
RAYON_NUM_THREADS=1 "$ROAGUARD" -q sweep "$model" --speeds "$speeds" --out-dir "$killed" --degree 4 &
pid=$!
for _ in $(seq 1 600); do
  [ "$(find "$killed" -name '*.json' | wc -l)" -ge 2 ] && break
  sleep 0.1
done
kill -9 $pid 2>/dev/null || true
wait $pid 2>/dev/null || true
done_before=$(find "$killed" -name '*.json' | wc -l)
echo "killed after $done_before of 4 points; corrupting one of them"
first=$(find "$killed" -name '*.json' | sort | head -1)
printf 'not a certificate' > "${first%.json}.cert"
kept=$((done_before - 1))
jid=$(sbatch --parsable --wait --array=1 --output="$killed/rerun-%A_%a.out" \
  "$root/scripts/slurm/sweep-array.sbatch" "$model" "$speeds" "$killed" --degree 4)
cat "$killed"/rerun-*.out
grep -q "not a valid certificate" "$killed"/rerun-*.out
grep -q "$kept of 4 points already done, $((4 - kept)) computed" "$killed"/rerun-*.out
"$ROAGUARD" -q sweep "$model" --speeds "$speeds" --out-dir "$work/single4" --degree 4
cmp "$killed/$model.set" "$work/single4/$model.set"
echo "resumed: $kept points kept, $((4 - kept)) computed (one corrupted, reported); the set is byte for byte the single-process set"
echo "slurm test: PASS (array job and rerun $jid)"
