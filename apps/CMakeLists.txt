# Onboard programs: slant-replay, slantd, slant-scan.

add_subdirectory(replay)
add_subdirectory(slant-scan)
add_subdirectory(slantd)
