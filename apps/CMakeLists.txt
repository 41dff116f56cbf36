# Onboard programs: slant-replay, slantd, slant-scan.

# Shared by every program: command-line parsing with the exit codes of cli.md.
add_library(slant_cli INTERFACE)
target_include_directories(slant_cli INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/common)
target_link_libraries(slant_cli INTERFACE CLI11::CLI11)

add_subdirectory(onboard)
add_subdirectory(replay)
add_subdirectory(slant-scan)
add_subdirectory(slantd)
