# slant-bench (Google Benchmark) and slant-bench-callgrind (the work callgrind
# counts instructions of). `make bench` runs both and prints the table.
add_library(slant_bench_flight STATIC flight.cpp)
target_include_directories(slant_bench_flight PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(slant_bench_flight PRIVATE SLANT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(slant_bench_flight PUBLIC slant::sim slant::config slant::hokuyo
  slant::mavlink slant::slog)
slant_warnings(slant_bench_flight)

add_executable(slant-bench bench_main.cpp)
target_link_libraries(slant-bench PRIVATE slant_bench_flight slant::onboard benchmark::benchmark)
slant_warnings(slant-bench)

add_executable(slant-bench-callgrind callgrind_main.cpp)
target_link_libraries(slant-bench-callgrind PRIVATE slant_bench_flight slant::onboard)
slant_warnings(slant-bench-callgrind)
