#!/usr/bin/env bash
# Monitor benchmark: ns per check (best of 5 runs of 200,000 checks) and, when valgrind is
# installed, instructions per check from callgrind (difference of two run lengths, so the
# load and start-up cost cancels), with the monitor's own loop and with V as generated
# code. Prints Markdown tables.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p roaguard-tests --example bench_monitor
exe=target/release/examples/bench_monitor
$exe
if ! command -v valgrind >/dev/null; then
  echo "valgrind not installed (apt-get install valgrind): no instruction counts"
  exit 0
fi
irs() {
  valgrind --tool=callgrind --callgrind-out-file=/dev/null "$exe" --count "$1" "$2" "$3" 2>&1 \
    | sed -n 's/.*Collected : \([0-9]*\).*/\1/p'
}
echo
echo "| certificate | instr f64 loop | instr f64 generated | instr f32 loop | instr f32 generated |"
echo "|---|---|---|---|---|"
for name in "gtm-sp-cubic quartic" "gtm-sp-cubic sextic" "gtm-long quadratic" "gtm-long quartic" "gtm-long sextic" "f18 quadratic" "f18 quartic"; do
  row="| $name |"
  for form in loop-f64 gen-f64 loop-f32 gen-f32; do
    a=$(irs "$name" $form 1000)
    b=$(irs "$name" $form 11000)
    row="$row $(( (b - a) / 10000 )) |"
  done
  echo "$row"
done
