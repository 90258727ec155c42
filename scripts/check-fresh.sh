#!/usr/bin/env bash
# Runs the README's two quick-start commands, `make demo` and `make test`, as a new user
# would: in a bare Debian 12 root made with `debootstrap --variant=minbase` (what the
# `debian:12` container image is), with nothing added but `make` (to type the commands),
# this checkout's committed HEAD (cloned in) and the Rust toolchain that runs this script
# (bind-mounted read-only). The root shares this machine's network and kernel; everything
# else the commands must install themselves.
#
# Usage: scripts/check-fresh.sh [ROOT]
#   ROOT   where to make the root (default: a new directory under /var/tmp); it is removed
#          at the end unless KEEP_ROOT=1. A root kept from an earlier run is used as it is
#          (no longer bare: that is for trying a fix again quickly).
# Environment: MIRROR (a Debian mirror for debootstrap; default: the first one this
# machine's apt sources name), KEEP_ROOT=1, STEPS (default "demo test": which make targets).
# Needs root (or sudo) for debootstrap, chroot and the mounts. Writes each step's output to
# ROOT-<step>.log (beside ROOT) and prints its last lines; exits non-zero if a step failed.
set -euo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
steps="${STEPS:-demo test}"

if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null || { echo "check-fresh: needs root (or sudo)" >&2; exit 1; }
    exec sudo --preserve-env=MIRROR,KEEP_ROOT,STEPS,PATH "$0" "$@"
fi
command -v debootstrap >/dev/null || {
    echo "check-fresh: installing debootstrap"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends debootstrap >/dev/null
}
rustc="$(command -v rustc)" || { echo "check-fresh: no Rust toolchain on this machine" >&2; exit 1; }
# The toolchain's own directory (rustup's proxy in ~/.cargo/bin is not it): bin/, lib/.
toolchain="$("$rustc" --print sysroot)"
[ -x "$toolchain/bin/cargo" ] || { echo "check-fresh: no cargo in $toolchain/bin" >&2; exit 1; }

root="${1:-$(mktemp -d /var/tmp/tauflow-fresh.XXXXXX)}"
mkdir -p "$root"
root="$(cd "$root" && pwd)"

mounted=()
cleanup() {
    for ((i = ${#mounted[@]} - 1; i >= 0; i--)); do
        umount -l "${mounted[$i]}" 2>/dev/null || true
    done
    if [ "${KEEP_ROOT:-0}" != 1 ]; then
        rm -rf --one-file-system "$root"
    else
        echo "check-fresh: the root is kept in $root"
    fi
}
trap cleanup EXIT

mirror="${MIRROR:-}"
if [ -z "$mirror" ]; then
    # deb822 sources (`URIs:`) first, then one-line ones (`deb URI suite ...`).
    mirror="$(grep -hs '^URIs:' /etc/apt/sources.list.d/*.sources | awk '{print $2}' |
        grep -v security | head -n 1 || true)"
    [ -n "$mirror" ] || mirror="$(grep -hs '^deb ' /etc/apt/sources.list | awk '{print $2}' | head -n 1 || true)"
fi
if [ ! -x "$root/usr/bin/apt-get" ]; then
    echo "check-fresh: debootstrap --variant=minbase bookworm $root ${mirror:-(its default mirror)}"
    debootstrap --variant=minbase --include=make bookworm "$root" ${mirror:+"$mirror"} >"$root-debootstrap.log" 2>&1 || {
        tail -n 20 "$root-debootstrap.log" >&2
        exit 1
    }
fi

# What a machine on this network has that no package gives: its name server, and the
# certificate authorities added locally (a proxy's), which `ca-certificates` takes in when
# the setup installs it.
cp /etc/resolv.conf "$root/etc/resolv.conf"
if compgen -G "/usr/local/share/ca-certificates/*.crt" >/dev/null; then
    mkdir -p "$root/usr/local/share/ca-certificates"
    cp /usr/local/share/ca-certificates/*.crt "$root/usr/local/share/ca-certificates/"
fi

bind() { # bind SOURCE TARGET [ro]
    mkdir -p "$2"
    mount --bind "$1" "$2"
    mounted+=("$2")
    [ "${3:-}" != ro ] || mount -o remount,bind,ro "$2"
}
mkdir -p "$root/proc" "$root/sys"
mount -t proc proc "$root/proc" && mounted+=("$root/proc")
mount -t sysfs sysfs "$root/sys" && mounted+=("$root/sys")
bind /dev "$root/dev"
bind /dev/pts "$root/dev/pts"
bind "$toolchain" "$root/opt/rust" ro

rm -rf "$root/root/tauflow"
git clone --quiet --no-hardlinks "$here" "$root/root/tauflow"

status=0
for step in $steps; do
    echo "check-fresh: make $step (log: $root-$step.log)"
    step_status=0
    chroot "$root" /usr/bin/env -i HOME=/root TERM=dumb LANG=C.UTF-8 \
        PATH=/opt/rust/bin:/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
        /bin/bash -c 'cd /root/tauflow && make "$0"' "$step" >"$root-$step.log" 2>&1 ||
        step_status=$?
    tail -n 12 "$root-$step.log"
    echo "check-fresh: make $step exited with status $step_status"
    [ "$step_status" -eq 0 ] || status=1
done
exit "$status"
