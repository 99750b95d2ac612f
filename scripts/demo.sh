#!/usr/bin/env bash
# The main job end to end on a built-in seed model: certify the GTM short period with cubic
# pitch damping (seed 000, shape N1) with Lyapunov degrees 2, 4, 6, and write the
# certificate, the JSON report (+ Markdown summary) and an SVG plot into out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
mkdir -p out
cargo run --release -q -p roaguard-certifier --bin roaguard -- certify gtm-sp-cubic --shape N1 --degree 6 \
  --out out/gtm-sp-cubic.cert --report out/gtm-sp-cubic.json --plot out/gtm-sp-cubic.svg
cargo run --release -q -p roaguard-certifier --bin roaguard -- inspect out/gtm-sp-cubic.cert
