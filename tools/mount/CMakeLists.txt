add_executable(slant-mount main.cpp)
target_link_libraries(slant-mount PRIVATE slant::core slant_cli)
slant_warnings(slant-mount)
install(TARGETS slant-mount RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
