# slant::mavlink — MAVLink codec on top of the C headers mavgen generates at
# build time from slant.xml (cmake/MavlinkGenerate.cmake): Sender (encoders),
# NavDecoder (navigation input), BootClockMapper, UdpSocket.
add_library(slant_mavlink sender.cpp nav_decoder.cpp clock_mapper.cpp udp.cpp autopilot.cpp)
add_library(slant::mavlink ALIAS slant_mavlink)
target_include_directories(slant_mavlink PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
# PUBLIC: users get the generated headers too (as SYSTEM includes) and the
# generation runs before anything that includes them is compiled.
target_link_libraries(slant_mavlink PUBLIC slant_core slant_mavlink_headers)
slant_warnings(slant_mavlink)
