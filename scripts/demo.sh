#!/usr/bin/env bash
# The main job end to end on a built-in seed model, the GTM short period with cubic pitch
# damping (seed 000, shape N1): certify with Lyapunov degrees 2, 4, 6, bound the region from
# outside by Monte Carlo, prove the certificate in exact arithmetic, and draw it. Writes into
# out/: gtm-sp-cubic.cert, .json and .md (report with both bounds and the proof), .svg
# (slice with the Monte Carlo ellipse and divergent point) and -history.svg (convergence).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
mkdir -p out
cargo build --release -q -p roaguard-certifier --bin roaguard
rg=target/release/roaguard
$rg certify gtm-sp-cubic --shape N1 --degree 6 --bound-sims 20000 --verify \
  --out out/gtm-sp-cubic.cert --report out/gtm-sp-cubic.json --plot out/gtm-sp-cubic.svg
$rg plot out/gtm-sp-cubic.cert --report out/gtm-sp-cubic.json \
  --out out/gtm-sp-cubic.svg --history out/gtm-sp-cubic-history.svg
$rg inspect out/gtm-sp-cubic.cert
