# slant::scenario — the scenario file (toml++): what the daemon's --sim reads of it.
# slant::sim — scene, flight and sensor model (no I/O beyond the scenario file).
add_library(slant_scenario scenario.cpp)
add_library(slant::scenario ALIAS slant_scenario)
target_include_directories(slant_scenario PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(slant_scenario PUBLIC slant::core PRIVATE tomlplusplus::tomlplusplus)
slant_warnings(slant_scenario)

add_library(slant_sim random.cpp world.cpp trajectory.cpp simulator.cpp)
add_library(slant::sim ALIAS slant_sim)
target_link_libraries(slant_sim PUBLIC slant::scenario slant::core Eigen3::Eigen)
slant_warnings(slant_sim)
