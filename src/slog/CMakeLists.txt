# slant::slog — recording format (specs/slog.md): Writer and damage-tolerant Reader.
add_library(slant_slog format.cpp writer.cpp reader.cpp)
add_library(slant::slog ALIAS slant_slog)
target_include_directories(slant_slog PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(slant_slog PRIVATE ZLIB::ZLIB)
slant_warnings(slant_slog)
