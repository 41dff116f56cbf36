# slant-sim — scenario -> .slog recording + truth CSV (the library: src/sim/).

# The program needs the SCIP encoder, the recording writer and the MAVLink
# encoders; it is built once those libraries exist.
if(TARGET slant::hokuyo AND TARGET slant::slog AND TARGET slant::mavlink AND TARGET slant_cli
   AND EXISTS ${PROJECT_SOURCE_DIR}/drivers/hokuyo/include/slant/hokuyo/encoder.hpp)
  add_executable(slant-sim sim_main.cpp)
  target_link_libraries(slant-sim PRIVATE slant::sim slant::hokuyo slant::slog slant::mavlink
    slant_cli tomlplusplus::tomlplusplus)
  slant_warnings(slant-sim)
  install(TARGETS slant-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

# Speed of the simulator (Google Benchmark, not a test): bench_sim.
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(bench_sim bench_sim.cpp)
  target_link_libraries(bench_sim PRIVATE slant::sim benchmark::benchmark)
  target_compile_definitions(bench_sim PRIVATE SLANT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  slant_warnings(bench_sim)
endif()
