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
# No panic path in the per-frame code: walk the call graph of the firmware from the check
# functions and fail if any function they can reach is a panic (bounds checks, unwraps and
# slice splits that the clippy lints do not see all end there).
if command -v arm-none-eabi-objdump >/dev/null; then
  python3 - "$elf" <<'PY'
import re, subprocess, sys
dis = subprocess.run(["arm-none-eabi-objdump", "-d", "--no-show-raw-insn", "-C", sys.argv[1]],
                     capture_output=True, text=True).stdout
funcs, cur = {}, None
for line in dis.splitlines():
    m = re.match(r"^([0-9a-f]+) <(.*)>:$", line)
    if m:
        cur = m.group(2)
        funcs[cur] = set()
        continue
    m = re.search(r"\b(?:bl|b\.w|b)\s+[0-9a-f]+ <([^>+]+)(?:\+0x[0-9a-f]+)?>", line)
    if m and cur is not None and m.group(1) != cur:
        funcs[cur].add(m.group(1))
roots = [f for f in funcs if re.search(r"roaguard_monitor::(Monitor::check(_f32)?|Guard::update|ScheduledSet<.*>::check)$|::v_f(32|64)$", f)]
seen, stack, bad = set(), list(roots), []
while stack:
    f = stack.pop()
    if f in seen:
        continue
    seen.add(f)
    if "panic" in f:
        bad.append(f)
    stack.extend(funcs.get(f, ()))
print("per-frame functions checked for panic paths: %d roots (Monitor::check, check_f32, generated v_f32/v_f64), %d reachable functions, no panic" % (len(roots), len(seen)))
if not roots or bad:
    print("FAIL: panic reachable from the per-frame code: %s" % ", ".join(sorted(bad)) if bad else "FAIL: no check functions found")
    sys.exit(1)
PY
fi
