# slant::calibrate — mount self-calibration over flat ground: ground
# candidates from a recording, the estimator, the report; slant-calibrate.
add_library(slant_calibrate
  src/mirror_estimator.cpp
  src/mount_estimator.cpp
  src/recording_rays.cpp
  src/report.cpp
  src/time_offset.cpp)
add_library(slant::calibrate ALIAS slant_calibrate)
target_include_directories(slant_calibrate PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(slant_calibrate PUBLIC slant::core slant::config slant::slog
  PRIVATE slant::onboard slant::hokuyo slant::mavlink)
slant_warnings(slant_calibrate)

add_executable(slant-calibrate main.cpp)
target_link_libraries(slant-calibrate PRIVATE slant::calibrate slant::slog slant_cli)
slant_warnings(slant-calibrate)
install(TARGETS slant-calibrate RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
