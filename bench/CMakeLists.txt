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

# --- PCL baseline: slant-bench-pcl, built only when PCL is found -----
# Plane RANSAC + Euclidean clusters over the same points as Pipeline::process(),
# timed side by side (bench/pcl/). Debian: libpcl-dev. PCL's imported targets
# carry its include directories as SYSTEM, so its headers' warnings stay out of
# -Werror while our own code keeps every warning.
find_package(PCL 1.10 QUIET COMPONENTS common segmentation search kdtree sample_consensus)
if(PCL_FOUND)
  add_executable(slant-bench-pcl pcl/pcl_main.cpp)
  target_link_libraries(slant-bench-pcl PRIVATE slant_bench_flight slant::onboard
    pcl_common pcl_segmentation pcl_search pcl_kdtree pcl_sample_consensus)
  slant_warnings(slant-bench-pcl)
else()
  message(STATUS "slant: PCL >= 1.10 not found: no slant-bench-pcl (Debian: libpcl-dev)")
endif()
# --- end of the PCL baseline ---------------------------------------------------
