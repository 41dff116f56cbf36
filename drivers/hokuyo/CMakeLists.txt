# slant::hokuyo — SCIP 2.0 codec and driver.
