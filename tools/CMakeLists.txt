# Tools: slant-mount, slant-sim, slant-emulator, slant-calibrate.
add_subdirectory(sim)
add_subdirectory(mount)
add_subdirectory(emulator)
add_subdirectory(calibrate)
# Python: slant-export (MCAP for Foxglove), slant-import (ROS bags, MCAP).
include(python_programs.cmake)
