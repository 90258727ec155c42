#!/usr/bin/env bash
# Packs the initramfs of the SocketCAN test VM: static busybox, scripts/vm/init as /init, and
# the modules of kernel VERSION that the init loads (virtio 9p for the shared directories,
# can, can-raw, can-dev and vcan), with everything they depend on, in load order.
# Usage: scripts/vm/initramfs.sh VERSION OUT.cpio.gz
set -euo pipefail

version="$1"
out="$2"
here="$(cd "$(dirname "$0")" && pwd)"
root="$(mktemp -d)"
trap 'rm -rf "$root"' EXIT

mkdir -p "$root/bin" "$root/modules"
cp /bin/busybox "$root/bin/busybox"
cp "$here/init" "$root/init"
chmod +x "$root/init"

# Depth first over `modinfo -F depends`, so that each module comes after what it needs.
declare -A added=()
add() {
    local name="$1" dep file
    [ -n "${added[$name]:-}" ] && return
    added[$name]=1
    for dep in $(modinfo -k "$version" -F depends "$name" | tr ',' ' '); do
        add "$dep"
    done
    file="$(modinfo -k "$version" -n "$name")"
    case "$file" in
        *.xz) xz -dc "$file" ;;
        *) cat "$file" ;;
    esac >"$root/modules/$name.ko"
    echo "$name" >>"$root/modules/order"
}
for name in virtio_pci 9pnet_virtio 9p can can-raw vcan; do
    add "$name"
done

(cd "$root" && find . | /bin/busybox cpio -o -H newc 2>/dev/null) | gzip -1 >"$out"
