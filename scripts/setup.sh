#!/usr/bin/env bash
# Installs what building and testing tauflow needs, skipping what is already there:
# Debian packages (with sudo when not root) and a Python virtualenv for the test oracles.
# Usage: scripts/setup.sh [VENV_DIR]   (default .venv)
set -euo pipefail

venv="${1:-.venv}"
here="$(cd "$(dirname "$0")/.." && pwd)"

# ca-certificates: cargo and pip reach their registries over TLS (a bare Debian lacks it).
packages=(ca-certificates build-essential pkg-config clang libclang-dev libopencv-dev python3 python3-venv python3-pip tmux)
# The SocketCAN test's VM (scripts/vm/): qemu, a kernel with CAN modules, its initramfs, candump.
packages+=(qemu-system-x86 linux-image-amd64 busybox-static xz-utils can-utils)

sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "setup: not root and no sudo: install ${packages[*]} by hand" >&2; exit 1; }
    sudo_cmd=(sudo)
fi

missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing ${missing[*]}"
    "${sudo_cmd[@]}" apt-get update -qq
    DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

if ! command -v cargo >/dev/null; then
    echo "setup: no Rust toolchain: install rustup (https://rustup.rs) and Rust 1.95 or newer" >&2
    exit 1
fi
for component in clippy rustfmt; do
    cargo "${component/rustfmt/fmt}" --version >/dev/null 2>&1 || {
        echo "setup: cargo $component is missing: rustup component add $component" >&2; exit 1; }
done

requirements="$here/tests/requirements.txt"
stamp="$venv/.tauflow-requirements"
if [ ! -x "$venv/bin/python" ]; then
    echo "setup: creating the test virtualenv in $venv"
    python3 -m venv "$venv"
fi
if ! cmp -s "$requirements" "$stamp"; then
    echo "setup: installing the test oracles into $venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check -r "$requirements"
    cp "$requirements" "$stamp"
fi
