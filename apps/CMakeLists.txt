# Onboard programs: slant-replay, slantd, slant-scan.
