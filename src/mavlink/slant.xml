<?xml version="1.0"?>
<!-- The slant MAVLink dialect: common.xml plus the project's own output
     messages (obstacle boxes, the gate, health). The daemon publishes these
     on the output link beside the standard DISTANCE_SENSOR / OBSTACLE_DISTANCE.

     Message ids 41000, 41001, 41002: MAVLink-2-only ids that no dialect shipped
     with pymavlink 2.4.50 uses. Checked with
       grep -ho '<message id="[0-9]*"' pymavlink/dialects/v20/*.xml
     (nothing between 17158 and 42000), and re-checked by the ctest entry
     mavlink_dialect_ids_unused (tests/mavlink_dialect_ids.py). -->
<mavlink>
  <include>common.xml</include>
  <enums>
    <enum name="SLANT_GATE_STATE">
      <description>How far a gate track has got.</description>
      <entry value="0" name="SLANT_GATE_STATE_NONE">
        <description>No gate candidate (the other fields are not valid).</description>
      </entry>
      <entry value="1" name="SLANT_GATE_STATE_TENTATIVE">
        <description>A pillar pair 6 m +- 10 % apart, not yet seen long enough to trust.</description>
      </entry>
      <entry value="2" name="SLANT_GATE_STATE_CONFIRMED">
        <description>Seen consistently over several cycles with enough hits.</description>
      </entry>
      <entry value="3" name="SLANT_GATE_STATE_PASSED">
        <description>The aircraft has flown through the gate plane between the pillars.</description>
      </entry>
    </enum>
    <enum name="SLANT_BOX_FLAGS" bitmask="true">
      <description>Properties of an obstacle box.</description>
      <entry value="1" name="SLANT_BOX_FLAGS_NEW">
        <description>First report of this box id.</description>
      </entry>
      <entry value="2" name="SLANT_BOX_FLAGS_GATE_PILLAR">
        <description>The box is a pillar of the current gate.</description>
      </entry>
      <entry value="4" name="SLANT_BOX_FLAGS_AT_RANGE_LIMIT">
        <description>The box touches the edge of what the scanner sees; its extent is a lower bound.</description>
      </entry>
      <entry value="8" name="SLANT_BOX_FLAGS_REMOVED">
        <description>Last report: the box was merged into another or forgotten.</description>
      </entry>
    </enum>
    <enum name="SLANT_SCANNER_STATE">
      <description>State of the laser scanner link.</description>
      <entry value="0" name="SLANT_SCANNER_STATE_UNKNOWN">
        <description>Not known yet.</description>
      </entry>
      <entry value="1" name="SLANT_SCANNER_STATE_CONNECTING">
        <description>Opening the device or connection.</description>
      </entry>
      <entry value="2" name="SLANT_SCANNER_STATE_STARTING">
        <description>Connected, running the start-up commands.</description>
      </entry>
      <entry value="3" name="SLANT_SCANNER_STATE_STREAMING">
        <description>Scans arriving at the expected rate.</description>
      </entry>
      <entry value="4" name="SLANT_SCANNER_STATE_STALLED">
        <description>Connected, but no scan for longer than twice the scan period.</description>
      </entry>
      <entry value="5" name="SLANT_SCANNER_STATE_FAILED">
        <description>The scanner reports an error or the link is lost; reconnecting.</description>
      </entry>
    </enum>
    <enum name="SLANT_HEALTH_FLAGS" bitmask="true">
      <description>Validity of the outputs.</description>
      <entry value="1" name="SLANT_HEALTH_FLAGS_HEIGHT_VALID">
        <description>The height above ground is measured now.</description>
      </entry>
      <entry value="2" name="SLANT_HEALTH_FLAGS_NAV_OK">
        <description>Attitude and position are fresh.</description>
      </entry>
      <entry value="4" name="SLANT_HEALTH_FLAGS_SCANNER_OK">
        <description>The scanner is streaming.</description>
      </entry>
      <entry value="8" name="SLANT_HEALTH_FLAGS_RECORDING">
        <description>The links are being recorded.</description>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="41000" name="SLANT_OBSTACLE_BOX">
      <description>One obstacle as an axis-aligned box in the local NED frame (MAV_FRAME_LOCAL_NED of the navigation solution). Sent for every box each output cycle.</description>
      <field type="uint64_t" name="time_usec" units="us">Host monotonic time of the last scan that changed the box.</field>
      <field type="uint16_t" name="id">Box id, stable while the box lives.</field>
      <field type="uint16_t" name="count">Number of boxes in this output cycle.</field>
      <field type="float" name="min_n" units="m">Box minimum, north.</field>
      <field type="float" name="min_e" units="m">Box minimum, east.</field>
      <field type="float" name="min_d" units="m">Box minimum, down (the top of the box).</field>
      <field type="float" name="max_n" units="m">Box maximum, north.</field>
      <field type="float" name="max_e" units="m">Box maximum, east.</field>
      <field type="float" name="max_d" units="m">Box maximum, down (the bottom of the box).</field>
      <field type="float" name="centroid_n" units="m">Centroid of the box's laser hits, north.</field>
      <field type="float" name="centroid_e" units="m">Centroid of the box's laser hits, east.</field>
      <field type="float" name="centroid_d" units="m">Centroid of the box's laser hits, down.</field>
      <field type="uint32_t" name="hits">Number of laser hits in the box.</field>
      <field type="uint8_t" name="flags" enum="SLANT_BOX_FLAGS" display="bitmask">Box properties.</field>
    </message>
    <message id="41001" name="SLANT_GATE">
      <description>The tracked gate (two pillars) in the local NED frame, with a waypoint to fly through it.</description>
      <field type="uint64_t" name="time_usec" units="us">Host monotonic time of the scan that last updated the gate.</field>
      <field type="uint16_t" name="id">Gate track id.</field>
      <field type="uint8_t" name="state" enum="SLANT_GATE_STATE">Track state; NONE means no gate.</field>
      <field type="float" name="left_n" units="m">Left pillar (seen along the passage direction), north.</field>
      <field type="float" name="left_e" units="m">Left pillar, east.</field>
      <field type="float" name="left_d" units="m">Left pillar, down (the pillar's foot).</field>
      <field type="float" name="right_n" units="m">Right pillar, north.</field>
      <field type="float" name="right_e" units="m">Right pillar, east.</field>
      <field type="float" name="right_d" units="m">Right pillar, down (the pillar's foot).</field>
      <field type="float" name="center_n" units="m">Gate centre, north.</field>
      <field type="float" name="center_e" units="m">Gate centre, east.</field>
      <field type="float" name="center_d" units="m">Gate centre, down.</field>
      <field type="float" name="normal_n">Passage direction (horizontal unit vector through the gate), north.</field>
      <field type="float" name="normal_e">Passage direction, east.</field>
      <field type="float" name="width" units="m">Distance between the pillars.</field>
      <field type="uint32_t" name="hits">Laser hits of both pillar boxes.</field>
      <field type="float" name="confidence">Confidence 0..1.</field>
      <field type="float" name="waypoint_n" units="m">Fly-through waypoint, north.</field>
      <field type="float" name="waypoint_e" units="m">Fly-through waypoint, east.</field>
      <field type="float" name="waypoint_d" units="m">Fly-through waypoint, down.</field>
      <field type="float" name="approach_yaw" units="rad">Yaw to fly through (the passage direction, 0 = north, positive east).</field>
    </message>
    <message id="41002" name="SLANT_HEALTH">
      <description>Health of the slant daemon, about once a second.</description>
      <field type="uint64_t" name="time_usec" units="us">Host monotonic time.</field>
      <field type="uint32_t" name="cycle_time_last" units="us">Processing time of the last cycle.</field>
      <field type="uint32_t" name="cycle_time_worst" units="us">Worst cycle processing time since start.</field>
      <field type="uint32_t" name="deadline_misses">Cycles that overran their deadline since start.</field>
      <field type="uint32_t" name="scans_processed">Scans processed since start.</field>
      <field type="uint32_t" name="scans_dropped">Scans dropped since start (damaged, late, no navigation).</field>
      <field type="uint32_t" name="nav_age" units="ms">Age of the newest navigation sample; UINT32_MAX if none.</field>
      <field type="uint16_t" name="boxes">Obstacle boxes tracked.</field>
      <field type="uint8_t" name="scanner_state" enum="SLANT_SCANNER_STATE">Scanner link state.</field>
      <field type="uint8_t" name="flags" enum="SLANT_HEALTH_FLAGS" display="bitmask">Validity flags.</field>
      <field type="float" name="height" units="m">Height above ground; NaN when not valid.</field>
    </message>
  </messages>
</mavlink>
