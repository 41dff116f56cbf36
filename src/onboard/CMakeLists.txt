# slant::onboard — the processing chain behind the links (SCIP bytes and MAVLink
# in, the pipeline's results out), shared by the daemon, the replay and the
# calibration.
add_library(slant_onboard onboard_chain.cpp)
add_library(slant::onboard ALIAS slant_onboard)
target_include_directories(slant_onboard PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(slant_onboard PUBLIC slant::core slant::config slant::hokuyo slant::mavlink)
slant_warnings(slant_onboard)
