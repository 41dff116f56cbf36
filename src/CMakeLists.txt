# slant::core — the perception method, free of I/O (Eigen only).
add_library(slant_core
  geometry.cpp
  mount.cpp
  height.cpp
  ground.cpp
  boxes.cpp
  gate.cpp
  gate_tracker.cpp
  nav_buffer.cpp
  terrain.cpp
  height_filter.cpp
  scan_filter.cpp
  pipeline.cpp)
add_library(slant::core ALIAS slant_core)
target_include_directories(slant_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(slant_core PUBLIC Eigen3::Eigen)
slant_warnings(slant_core)

add_subdirectory(slog)
add_subdirectory(mavlink)
add_subdirectory(cli)
add_subdirectory(sim)

# slant::config — the configuration file (toml++), shared by the daemon and the replay.
add_library(slant_config config_file.cpp)
add_library(slant::config ALIAS slant_config)
target_link_libraries(slant_config PUBLIC slant_core PRIVATE tomlplusplus::tomlplusplus)
slant_warnings(slant_config)
