cmake_minimum_required(VERSION 3.16)
project(slant VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(SLANT_BUILD_TESTS "Build the ctest suite" ON)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(SlantWarnings)
include(GNUInstallDirs)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(Threads REQUIRED)

include(MavlinkGenerate)

add_subdirectory(src)
add_subdirectory(drivers/hokuyo)
add_subdirectory(src/onboard)
add_subdirectory(apps)
add_subdirectory(tools)

# Benchmarks (bench/, Google Benchmark) and libFuzzer targets (fuzz/, clang only).
find_package(benchmark QUIET)
option(SLANT_BUILD_BENCHMARKS "Build slant-bench (needs Google Benchmark)" ${benchmark_FOUND})
option(SLANT_BUILD_FUZZERS "Build the libFuzzer targets (needs clang and libclang-rt)" OFF)
if(SLANT_BUILD_BENCHMARKS)
  if(NOT benchmark_FOUND)
    message(FATAL_ERROR "slant: SLANT_BUILD_BENCHMARKS is ON but Google Benchmark was not found "
                        "(Debian: libbenchmark-dev)")
  endif()
  add_subdirectory(bench)
endif()
if(SLANT_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "slant: SLANT_BUILD_FUZZERS needs clang (libFuzzer); use the `fuzz` preset")
  endif()
  add_subdirectory(fuzz)
endif()

if(SLANT_BUILD_TESTS)
  enable_testing()
  find_package(Catch2 2 REQUIRED)
  include(Catch)
  add_subdirectory(tests)
endif()

# --- install: the libraries as a CMake package --------------------------------
# `find_package(slant)` then gives, layer by layer: slant::core (the method,
# Eigen only), slant::config (the configuration file), slant::slog (recordings),
# slant::mavlink (navigation in, outputs out), slant::hokuyo (the SCIP 2.0
# driver), slant::onboard (the chain behind the links), slant::scenario and
# slant::sim (the simulator). Components: Development (libraries, headers,
# package files) and Daemon (slantd, its configuration, the systemd unit;
# apps/slantd). A plain `cmake --install` installs everything.
include(CMakePackageConfigHelpers)
set(SLANT_EXPORTED_LIBRARIES
  slant_core:core slant_config:config slant_slog:slog slant_mavlink:mavlink
  slant_mavlink_headers:mavlink_headers slant_hokuyo:hokuyo slant_onboard:onboard
  slant_scenario:scenario slant_sim:sim)
foreach(entry ${SLANT_EXPORTED_LIBRARIES})
  string(REPLACE ":" ";" pair ${entry})
  list(GET pair 0 target)
  list(GET pair 1 name)
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${name})
  install(TARGETS ${target} EXPORT slantTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT Development
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT Development)
endforeach()
foreach(dir include/slant src/slog/include/slant src/mavlink/include/slant drivers/hokuyo/include/slant
            src/onboard/include/slant src/sim/include/slant)
  install(DIRECTORY ${dir} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT Development
          FILES_MATCHING PATTERN "*.hpp")
endforeach()
install(EXPORT slantTargets NAMESPACE slant:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/slant
        COMPONENT Development)
configure_package_config_file(cmake/slantConfig.cmake.in ${PROJECT_BINARY_DIR}/slantConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/slant)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/slantConfigVersion.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/slantConfig.cmake ${PROJECT_BINARY_DIR}/slantConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/slant COMPONENT Development)
# --- end install
