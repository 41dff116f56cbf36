#!/usr/bin/env bash
# Lets the kernel start ARM programs through qemu-user (binfmt_misc), so that
# tests which start a cross-built program themselves (a Python peer, `sh -c`, a
# test that spawns the simulator) work like those ctest starts through
# CMAKE_CROSSCOMPILING_EMULATOR. Uses the rules Debian's qemu-user-binfmt ships
# (/usr/lib/binfmt.d/qemu-<arch>.conf); the target's loader and libraries come
# from the multiarch packages (libc6:arm64, libstdc++6:armhf, ...).
# Idempotent; says clearly what it could not do and fails then.
set -euo pipefail
dir=/proc/sys/fs/binfmt_misc
if [ ! -e "$dir/register" ]; then
  mount -t binfmt_misc binfmt_misc "$dir" 2>/dev/null || {
    echo "qemu-binfmt: cannot mount binfmt_misc at $dir (needs root with CAP_SYS_ADMIN);" \
         "tests that start ARM programs themselves will fail" >&2
    exit 1
  }
fi
for arch in "$@"; do
  rule=/usr/lib/binfmt.d/qemu-$arch.conf
  if [ -e "$dir/qemu-$arch" ]; then
    grep -q '^enabled' "$dir/qemu-$arch" || echo 1 > "$dir/qemu-$arch"
    continue
  fi
  [ -r "$rule" ] || { echo "qemu-binfmt: $rule missing (Debian package qemu-user-binfmt)" >&2; exit 1; }
  cat "$rule" > "$dir/register"
  echo "qemu-binfmt: registered qemu-$arch"
done
