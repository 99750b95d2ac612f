#!/usr/bin/env bash
# The monitor on an emulated Cortex-M4F (QEMU mps2-an386): replays the host's recorded
# verdicts (exit code 1 on any difference), prints instructions per check, stack use, and
# the firmware's flash and RAM. Needs the thumbv7em-none-eabihf target and qemu-system-arm
# (scripts/setup.sh --embedded installs both); arm-none-eabi-size (binutils-arm-none-eabi)
# is used for the size table when present.
set -euo pipefail
cd "$(dirname "$0")/../monitor/targets/cortex-m4"
cargo run --release -q
elf=target/thumbv7em-none-eabihf/release/roaguard-monitor-cortex-m4
if command -v arm-none-eabi-size >/dev/null; then
  arm-none-eabi-size -A "$elf" | awk '
    $1==".vector_table"||$1==".text"{flash+=$2} $1==".rodata"{ro=$2}
    $1==".data"{data=$2} $1==".bss"{bss=$2}
    END{printf "firmware: flash %d bytes code + %d bytes rodata (certificates and replays included), RAM %d bytes data + %d bytes bss\n", flash, ro, data, bss}'
  python3 - "$elf" <<'PY'
import subprocess, sys
out = subprocess.run(["arm-none-eabi-nm", "--size-sort", "-S", "-C", sys.argv[1]],
                     capture_output=True, text=True).stdout.splitlines()
def total(keys):
    s = 0
    for l in out:
        p = l.split(None, 3)
        if len(p) == 4 and p[2] in "tT" and any(k in p[3] for k in keys):
            s += int(p[1], 16)
    return s
print("monitor code (roaguard_monitor, roaguard_shared, postcard, crc, heapless, serde): %d bytes"
      % total(["roaguard_monitor::", "roaguard_shared", "postcard", "crc", "heapless", "serde"]))
print("soft-float helpers (f64 on this FPU-less-for-double core): %d bytes"
      % total(["aeabi", "compiler_builtins"]))
PY
fi
