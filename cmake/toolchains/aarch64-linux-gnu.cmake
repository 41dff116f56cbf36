# Cross build for a 64-bit ARM payload computer (Debian multiarch, arm64).
#   cmake --preset aarch64   (or -DCMAKE_TOOLCHAIN_FILE=cmake/toolchains/aarch64-linux-gnu.cmake)
# Needs: g++-aarch64-linux-gnu qemu-user zlib1g-dev:arm64 libtomlplusplus-dev:arm64
# (`make cross-test` installs them, and the runtime libc6:arm64 libstdc++6:arm64 that
# qemu-user runs the tests with). Header-only packages (Eigen, Catch2, CLI11)
# come from the host install; MAVLink headers are generated on the host.
set(SLANT_CROSS_TRIPLE aarch64-linux-gnu)
set(SLANT_CROSS_QEMU qemu-aarch64)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
include(${CMAKE_CURRENT_LIST_DIR}/debian-cross.cmake)
