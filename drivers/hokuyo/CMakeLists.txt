# slant::hokuyo — SCIP 2.0 codec and driver.
add_library(slant_hokuyo
  src/reply.cpp
  src/parser.cpp
  src/scan_decode.cpp
  src/encoder.cpp
  src/sensor_info.cpp
  src/clock.cpp
  src/transport.cpp
  src/driver.cpp)
add_library(slant::hokuyo ALIAS slant_hokuyo)
target_include_directories(slant_hokuyo PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(slant_hokuyo PUBLIC slant::core)
slant_warnings(slant_hokuyo)
