add_executable(slant-replay main.cpp)
target_link_libraries(slant-replay PRIVATE slant::onboard slant::slog slant_cli)
slant_warnings(slant-replay)
install(TARGETS slant-replay RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
