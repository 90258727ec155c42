#!/usr/bin/env bash
# Runs COMMAND in a throwaway VM whose kernel has SocketCAN with a `vcan0` up, for machines
# whose own kernel has no CAN. qemu under TCG boots Debian's linux-image-amd64 with a busybox
# initramfs (scripts/vm/initramfs.sh, built into DIR); the guest sees the host's root
# read-only and DIR read-write at the same path, and runs COMMAND in DIR as root, chrooted
# into the host's root, with scratch space in the guest's RAM at $TMPDIR. The serial console
# comes out on stdout and ends with `tauflow-vm: status N`, COMMAND's exit status. Exits 77
# when no VM can run here (no qemu, no kernel with its modules, or qemu does not start).
# Usage: scripts/vm/boot.sh DIR COMMAND [ARG...]   (DIR and COMMAND go on the kernel command
# line, split at spaces)
set -euo pipefail

dir="$(cd "$1" && pwd)"
shift
here="$(cd "$(dirname "$0")" && pwd)"

cannot() {
    echo "boot.sh: cannot run a VM here: $*" >&2
    exit 77
}

qemu=qemu-system-x86_64
command -v "$qemu" >/dev/null || cannot "no $qemu (apt-get install qemu-system-x86)"
kernel=""
for image in $(ls /boot/vmlinuz-* 2>/dev/null | sort -V -r); do
    version="${image#/boot/vmlinuz-}"
    if [ -r "$image" ] && [ -n "$(find "/lib/modules/$version" -name 'vcan.ko*' 2>/dev/null)" ]
    then
        kernel="$image"
        break
    fi
done
[ -n "$kernel" ] ||
    cannot "no readable /boot/vmlinuz-* with its CAN modules (apt-get install linux-image-amd64)"
echo quit |
    timeout 30 "$qemu" -machine none -accel tcg -display none -nodefaults -monitor stdio \
        >/dev/null 2>&1 ||
    cannot "$qemu does not start"

initrd="$dir/vm-initramfs.cpio.gz"
"$here/initramfs.sh" "$version" "$initrd"
# Decompressing the kernel takes the guest 7 s under TCG and the host 1.5 s: boot the ELF
# inside (qemu starts it at its PVH entry point) when it is xz-compressed, as Debian's are.
vmlinux="$dir/vm-vmlinux"
offset="$(LC_ALL=C grep -abo $'\xfd7zXZ' "$kernel" | head -n 1 | cut -d: -f1 || true)"
# (xz stops reading at the end of the stream: tail's SIGPIPE is no failure.)
if [ -n "$offset" ] &&
    { tail -c +"$((offset + 1))" "$kernel" || true; } | xz -dc --single-stream >"$vmlinux" 2>/dev/null
then
    kernel="$vmlinux"
fi

# -cpu max: the instruction set extensions of the host (AVX2, FMA), so that glibc's libm takes
# the same paths and a lockstep run computes the same numbers as on the host. One CPU: with
# two, the guest's TSC is unsynchronized (its clock falls back to the HPET) and a wake-up
# across vCPUs takes milliseconds, which a lockstep run pays several times a step.
exec "$qemu" -accel tcg -cpu max -smp 1 -m 1024 \
    -nodefaults -no-user-config -display none -no-reboot -serial stdio \
    -kernel "$kernel" -initrd "$initrd" \
    -virtfs local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap \
    -virtfs "local,path=$dir,mount_tag=shared,security_model=none,multidevs=remap" \
    -append "console=ttyS0 quiet panic=-1 -- $dir $*"
