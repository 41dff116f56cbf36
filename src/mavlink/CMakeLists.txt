# slant::mavlink — generated MAVLink headers + navigation link codec.
