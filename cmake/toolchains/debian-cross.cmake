# Shared part of the Debian cross toolchain files: set SLANT_CROSS_TRIPLE,
# SLANT_CROSS_QEMU and CMAKE_SYSTEM_PROCESSOR, then include this file.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_C_COMPILER ${SLANT_CROSS_TRIPLE}-gcc)
set(CMAKE_CXX_COMPILER ${SLANT_CROSS_TRIPLE}-g++)
set(CMAKE_LIBRARY_ARCHITECTURE ${SLANT_CROSS_TRIPLE})

# Target libraries from the multiarch paths (/usr/lib/<triple>), target headers
# and packages from /usr/<triple> or the host's /usr (header-only ones).
set(CMAKE_FIND_ROOT_PATH "/usr/${SLANT_CROSS_TRIPLE};/")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)

# ctest (and catch_discover_tests at build time) run the target binaries under
# qemu-user. The target's loader and libraries are the multiarch runtime
# packages (libc6:arm64, libstdc++6:arm64, ... at /lib/<triple>), not the cross
# sysroot: with `-L /usr/<triple>` (the cross packages' older libc build) qemu 7.2
# hangs in pthread_create on aarch64 and crashes in it on armhf.
find_program(SLANT_QEMU_PROGRAM ${SLANT_CROSS_QEMU} REQUIRED)
set(CMAKE_CROSSCOMPILING_EMULATOR "${SLANT_QEMU_PROGRAM}")
