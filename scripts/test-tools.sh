#!/usr/bin/env bash
# Checks, before `make test` runs a test, that the programs the tests run outside Rust are
# here, and names the Debian package of each one missing (scripts/setup.sh installs them).
# Everything else the tests do in Rust (signals through nix, processes through /proc).
set -euo pipefail

python="${TAUFLOW_PYTHON:-.venv/bin/python}"
missing=()
need() { # need COMMAND PACKAGE
    command -v "$1" >/dev/null || missing+=("$1 (package $2)")
}
need tmux tmux                          # tests/tests/console.rs: the console in a terminal
need qemu-system-x86_64 qemu-system-x86 # tests/tests/socketcan_vm.rs: the VM with vcan0
need busybox busybox-static             #   its initramfs (scripts/vm/initramfs.sh)
need xz xz-utils                        #   its kernel, decompressed (scripts/vm/boot.sh)
need candump can-utils                  #   the capture inside it
if ! compgen -G "/lib/modules/*/kernel/drivers/net/can/vcan.ko*" >/dev/null; then
    missing+=("a kernel with its CAN modules for the VM (package linux-image-amd64)")
fi
"$python" -c 'import dronecan, zenoh, mcap' 2>/dev/null ||
    missing+=("the Python test oracles in $python (make setup creates them)")

if [ ${#missing[@]} -gt 0 ]; then
    echo "make test: missing what the tests run:" >&2
    printf '  %s\n' "${missing[@]}" >&2
    echo "run scripts/setup.sh (Debian 12), or install those by hand" >&2
    exit 1
fi
