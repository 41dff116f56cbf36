# slant::emulator — a simulated UTM-30LX on a pty or TCP (engine, for tests too);
# slant-emulator — the program (cli.md).
add_library(slant_emulator
  src/sensor_model.cpp
  src/faults.cpp
  src/emulator.cpp
  src/pose_from.cpp)
add_library(slant::emulator ALIAS slant_emulator)
target_include_directories(slant_emulator PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(slant_emulator PUBLIC slant::hokuyo slant::sim PRIVATE slant::mavlink)
slant_warnings(slant_emulator)

add_executable(slant-emulator src/main.cpp)
target_link_libraries(slant-emulator PRIVATE slant::emulator slant_cli)
slant_warnings(slant-emulator)
install(TARGETS slant-emulator RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
