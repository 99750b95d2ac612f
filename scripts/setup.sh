#!/usr/bin/env bash
# Installs what a fresh Debian machine lacks for roaguard: the system BLAS/LAPACK that
# Clarabel's SDP support links (libopenblas-dev), the CSDP solver's C library, linked in at
# build time (libsdp-dev), its program (coinor-csdp, `--sdp-solver csdp-program`) and a C
# compiler for the C ABI test and the CSDP shim (gcc, libc6-dev). With --embedded also the emulated flight computer: the thumbv7em-none-eabihf
# Rust target, qemu-system-arm and binutils-arm-none-eabi (sizes). With --python a Python 3
# with venv and pip, for the Python package (python/). Safe to run again.
# Needs root (or sudo) for apt.
set -euo pipefail
embedded=0
python=0
[ "${1:-}" = "--embedded" ] && embedded=1
[ "${1:-}" = "--python" ] && python=1
need=()
for pkg in libopenblas-dev coinor-csdp libsdp-dev gcc libc6-dev; do
  dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ $python = 1 ] && ! python3 -c "import venv, ensurepip" >/dev/null 2>&1; then
  need+=(python3 python3-venv python3-pip python3-dev)
fi
if [ $embedded = 1 ]; then
  for pkg in qemu-system-arm binutils-arm-none-eabi; do
    dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
  done
fi
if [ ${#need[@]} -gt 0 ]; then
  echo "setup: installing ${need[*]}"
  if [ "$(id -u)" = 0 ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need[@]}"
fi
command -v cargo >/dev/null || { echo "setup: cargo not found; install Rust (rustup) first" >&2; exit 1; }
if [ $embedded = 1 ] && ! rustup target list --installed 2>/dev/null | grep -q thumbv7em-none-eabihf; then
  echo "setup: adding the thumbv7em-none-eabihf target"
  timeout 300 rustup target add thumbv7em-none-eabihf
fi
