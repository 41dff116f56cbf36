# slant_cli — command-line parsing with the exit codes of cli.md, for every program
# (header only, CLI11). Programs only: not installed.
add_library(slant_cli INTERFACE)
target_include_directories(slant_cli INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(slant_cli INTERFACE CLI11::CLI11)
