# Cross build for a 32-bit ARM (hard-float) payload computer (Debian multiarch, armhf).
#   cmake --preset armhf   (or -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/arm-linux-gnueabihf.cmake)
# Needs: g++-arm-linux-gnueabihf qemu-user zlib1g-dev:armhf libtomlplusplus-dev:armhf
# (`make cross-test` installs them, and the runtime libc6:armhf libstdc++6:armhf that
# qemu-user runs the tests with).
set(SLANT_CROSS_TRIPLE arm-linux-gnueabihf)
set(SLANT_CROSS_QEMU qemu-arm)
set(CMAKE_SYSTEM_PROCESSOR arm)
include(${CMAKE_CURRENT_LIST_DIR}/debian-cross.cmake)
# GCC notes on armhf that std::vector iterators are passed differently than
# before GCC 7.1: an ABI remark about old compilers, not about this code.
set(CMAKE_CXX_FLAGS_INIT "-Wno-psabi")
