# Tools: slant-mount, slant-sim, slant-emulator, slant-calibrate.
