# slantd — the 40 Hz onboard daemon. slant_daemon holds everything but main()
# so the tests can drive its parts directly.
add_library(slant_daemon STATIC
  autopilot_link.cpp
  daemon.cpp
  outputs.cpp
  recorder.cpp
  realtime.cpp
  scanner_link.cpp
  schedule.cpp
  sim_emulator.cpp)
target_include_directories(slant_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(slant_daemon PUBLIC slant::onboard slant::slog slant::mavlink slant::hokuyo
                                          Threads::Threads)
slant_warnings(slant_daemon)

add_executable(slantd main.cpp)
# --sim reads the scenario's mount and sensor (slant::scenario, not the world
# model) and starts slant-emulator, a program of its own installed beside slantd.
target_link_libraries(slantd PRIVATE slant_daemon slant::scenario slant_cli)
slant_warnings(slantd)

# make install: the daemon, its default configuration and a systemd unit. The
# unit names the paths of the prefix installed to (also `cmake --install --prefix`),
# so it is written at install time.
install(TARGETS slantd RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT Daemon)
install(FILES slantd.toml DESTINATION ${CMAKE_INSTALL_SYSCONFDIR}/slant COMPONENT Daemon)
install(CODE "
  set(_prefix \"\${CMAKE_INSTALL_PREFIX}\")
  set(CMAKE_INSTALL_FULL_BINDIR \"\${_prefix}/${CMAKE_INSTALL_BINDIR}\")
  if(_prefix STREQUAL \"/usr\")
    set(CMAKE_INSTALL_FULL_SYSCONFDIR \"/etc\")
  else()
    set(CMAKE_INSTALL_FULL_SYSCONFDIR \"\${_prefix}/${CMAKE_INSTALL_SYSCONFDIR}\")
  endif()
  set(_unit \"\$ENV{DESTDIR}\${_prefix}/lib/systemd/system/slantd.service\")
  message(STATUS \"Installing: \${_unit}\")
  configure_file(\"${CMAKE_CURRENT_SOURCE_DIR}/slantd.service.in\" \"\${_unit}\" @ONLY)
  list(APPEND CMAKE_INSTALL_MANIFEST_FILES \"\${_unit}\")
" COMPONENT Daemon)
