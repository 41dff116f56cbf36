# Each tests/test_<area>.cpp is one binary; every Catch2 test case is its own ctest entry.
add_library(slant_test_main OBJECT test_main.cpp)
target_link_libraries(slant_test_main PUBLIC Catch2::Catch2)

# slant_test(<name> LIBS <libs...>) builds tests/<name>.cpp
function(slant_test name)
  cmake_parse_arguments(T "" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp $<TARGET_OBJECTS:slant_test_main>)
  target_link_libraries(${name} PRIVATE Catch2::Catch2 ${T_LIBS})
  target_compile_definitions(${name} PRIVATE
    SLANT_SOURCE_DIR="${PROJECT_SOURCE_DIR}" SLANT_BINARY_DIR="${PROJECT_BINARY_DIR}")
  slant_warnings(${name})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  # --warn NoTests: a registered name that matches no test case (a ';' in it
  # splits the name) fails instead of passing with nothing run.
  catch_discover_tests(${name} TEST_PREFIX "${name}:" EXTRA_ARGS --warn NoTests)
endfunction()

# --- core (tests added as they are written)
slant_test(test_geometry LIBS slant::core)
slant_test(test_height LIBS slant::core)
slant_test(test_ground LIBS slant::core)
slant_test(test_boxes LIBS slant::core)
slant_test(test_gate LIBS slant::core)
slant_test(test_pipeline LIBS slant::core)
slant_test(test_terrain LIBS slant::core)
slant_test(test_gate_tracker LIBS slant::core)
slant_test(test_config LIBS slant::config)
add_test(NAME slant-mount:kappa_for_3.1m COMMAND slant-mount --max-height 3.1 --max-range 30)
set_tests_properties(slant-mount:kappa_for_3.1m PROPERTIES PASS_REGULAR_EXPRESSION "kappa_deg = 5\\.93\n")
add_test(NAME slant-mount:height_for_kappa_12 COMMAND slant-mount --kappa 12 --max-range 30)
set_tests_properties(slant-mount:height_for_kappa_12 PROPERTIES PASS_REGULAR_EXPRESSION "max_height_m = 6\\.24\n")
add_test(NAME slant-mount:bad_usage_exits_2 COMMAND sh -c "$<TARGET_FILE:slant-mount> --kappa 12 --max-height 3; test $? -eq 2")
# slant-replay end to end over a simulated recording, and bad input (tests/test_replay.py).
foreach(case csv_columns_rows_and_heights final_json ply_vertex_count_matches candidates_and_summary
        damaged_recording_goes_on_and_says_where truncated_recording_keeps_every_intact_record
        recording_that_starts_mid_scan bad_configuration_and_usage)
  add_test(NAME replay:${case} COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_replay.py Replay.test_${case})
  set_tests_properties(replay:${case} PROPERTIES ENVIRONMENT "SLANT_BINARY_DIR=${PROJECT_BINARY_DIR}" TIMEOUT 120)
endforeach()
# The layers: no program folder includes another's files (tests/test_layers.py).
add_test(NAME layers:include_lines COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_layers.py)

# The height on seeded flights: always there, within its sigma (tests/test_height_flights.py).
foreach(case hover_a_minute_where_the_ground_below_was_never_seen takeoff_a_height_on_the_ground_before_take_off
        heavy_noise_sigma_follows_the_noise rough_ground_sigma_holds_the_bumps
        step_the_height_follows_a_platform_and_a_step)
  add_test(NAME height_flights:${case} COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_height_flights.py
           HeightFlights.test_${case})
  set_tests_properties(height_flights:${case} PROPERTIES ENVIRONMENT "SLANT_BINARY_DIR=${PROJECT_BINARY_DIR}" TIMEOUT 300)
endforeach()
# The gate tracker on flights with traps (tests/test_gate_flights.py).
foreach(case rough_ground_makes_no_gate fence_posts_are_dropped_and_the_gate_is_found_in_time
        waypoint_stands_passage_height_above_the_ground_under_heavy_noise)
  add_test(NAME gate_flights:${case} COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_gate_flights.py
           GateFlights.test_${case})
  set_tests_properties(gate_flights:${case} PROPERTIES ENVIRONMENT "SLANT_BINARY_DIR=${PROJECT_BINARY_DIR}" TIMEOUT 300)
endforeach()
# --- end core

# --- scip (drivers/hokuyo)
slant_test(test_scip LIBS slant::hokuyo)
slant_test(test_driver_clock LIBS slant::hokuyo)
slant_test(test_emulator LIBS slant::emulator)
slant_test(test_driver LIBS slant::emulator Threads::Threads)
# Independent client: hokuyolx (PyPI, tools/requirements.txt) against the TCP emulator.
add_test(NAME test_emulator:hokuyolx_client_reads_right_values
  COMMAND ${SLANT_PYTHON} ${PROJECT_SOURCE_DIR}/tools/emulator/hokuyolx_check.py
          $<TARGET_FILE:slant-emulator> ${PROJECT_SOURCE_DIR}/scenarios/imav2010.toml)
# slant-scan against slant-emulator: 20 scans, front ranges as sent.
add_test(NAME slant-scan:pty_20_scans_match_emulator
  COMMAND sh ${PROJECT_SOURCE_DIR}/tools/emulator/check_slant_scan.sh $<TARGET_FILE:slant-emulator>
          $<TARGET_FILE:slant-scan> ${PROJECT_SOURCE_DIR}/scenarios/imav2010.toml pty)
add_test(NAME slant-scan:tcp_20_scans_match_emulator
  COMMAND sh ${PROJECT_SOURCE_DIR}/tools/emulator/check_slant_scan.sh $<TARGET_FILE:slant-emulator>
          $<TARGET_FILE:slant-scan> ${PROJECT_SOURCE_DIR}/scenarios/imav2010.toml tcp --intensity)
# The realistic effects (spurious returns, codes, USB jitter, ME intensities of the return model) through the emulator.
add_test(NAME slant-scan:tcp_20_scans_match_emulator_real_sensor
  COMMAND sh ${PROJECT_SOURCE_DIR}/tools/emulator/check_slant_scan.sh $<TARGET_FILE:slant-emulator>
          $<TARGET_FILE:slant-scan> ${PROJECT_SOURCE_DIR}/scenarios/imav2010-clutter-real.toml tcp --intensity)
add_test(NAME slant-scan:bad_usage_exits_2
  COMMAND sh -c "$<TARGET_FILE:slant-scan> --scans 3; test $? -eq 2")
add_test(NAME slant-scan:missing_device_exits_1
  COMMAND sh -c "msg=$($<TARGET_FILE:slant-scan> --serial /nonexistent/tty 2>&1); rc=$?; echo \"$msg\"; test $rc -eq 1 && echo \"$msg\" | grep -q 'slant-scan: serial /nonexistent/tty: cannot open'")
add_test(NAME slant-emulator:bad_faults_exits_2
  COMMAND sh -c "$<TARGET_FILE:slant-emulator> x.toml --pty /tmp/x --faults explode@1 2>&1; test $? -eq 2")
# --- end scip

# --- slog + mavlink
slant_test(test_slog LIBS slant::slog)
slant_test(test_mavlink LIBS slant::mavlink)
slant_test(test_autopilot LIBS slant::mavlink)
# Interoperability with pymavlink as the independent peer, over loopback UDP.
add_executable(test_mavlink_peer test_mavlink_peer.cpp)
target_link_libraries(test_mavlink_peer PRIVATE slant::mavlink)
slant_warnings(test_mavlink_peer)
set_target_properties(test_mavlink_peer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
add_dependencies(test_mavlink_peer slant_mavlink_python)
foreach(mode nav-in signed out)
  add_test(NAME mavlink_interop_${mode}
           COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/mavlink_interop.py ${mode}
                   $<TARGET_FILE:test_mavlink_peer> ${SLANT_MAVLINK_PYTHON_DIR})
endforeach()
add_test(NAME mavlink_dialect_ids_unused
         COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/mavlink_interop.py ids
                 ${PROJECT_SOURCE_DIR}/src/mavlink/slant.xml ${SLANT_MAVLINK_XML_DIR})
set_tests_properties(mavlink_interop_nav-in mavlink_interop_signed mavlink_interop_out
                     mavlink_dialect_ids_unused PROPERTIES TIMEOUT 120)
# --- end slog + mavlink

# --- sim
slant_test(test_sim LIBS slant::sim)
slant_test(test_scan_filter LIBS slant::core slant::sim)
if(TARGET slant-sim)
  slant_test(test_sim_cli LIBS slant::sim slant::slog slant::hokuyo slant::mavlink
    tomlplusplus::tomlplusplus)
  add_dependencies(test_sim_cli slant-sim)
endif()
# --- end sim

# --- embedded
# Zero heap allocations per scan / datagram once warm (global new and malloc counted).
slant_test(test_alloc LIBS slant::onboard slant::sim)
# --- end embedded

# --- eval
# The evaluation (tools/eval/run.py): its scoring and readers with known answers, and a
# quick run through the real slant-sim and slant-replay of this build.
foreach(group HeightStats HeightCoverage HeightClass HeightTargets Gate Pillars Readers Configs)
  add_test(NAME eval:metrics_${group}
           COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_eval_metrics.py ${group})
endforeach()
if(TARGET slant-sim AND TARGET slant-replay)
  add_test(NAME eval:quick_run COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_eval.py)
  set_tests_properties(eval:quick_run PROPERTIES
                       ENVIRONMENT "SLANT_BINARY_DIR=${PROJECT_BINARY_DIR}" TIMEOUT 120)
endif()
# --- end eval

# --- daemon (apps/slantd)
slant_test(test_slantd LIBS slant_daemon)
# End to end with pymavlink as the peer: slantd + slant-emulator on a real pty and
# real loopback sockets. RUN_SERIAL: they measure timing and should not load each other.
add_dependencies(test_slantd slantd slant-emulator slant-replay slant_mavlink_python)
# The loop in-process against the emulator (8 s of real time): built like slant_test,
# but run alone, as it counts the loop thread's allocations and its timing.
add_executable(test_slantd_loop test_slantd_loop.cpp $<TARGET_OBJECTS:slant_test_main>)
target_link_libraries(test_slantd_loop PRIVATE Catch2::Catch2 slant_daemon slant::emulator slant::sim)
target_compile_definitions(test_slantd_loop PRIVATE SLANT_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
slant_warnings(test_slantd_loop)
set_target_properties(test_slantd_loop PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
catch_discover_tests(test_slantd_loop TEST_PREFIX "test_slantd_loop:" EXTRA_ARGS --warn NoTests
                     PROPERTIES RUN_SERIAL TRUE TIMEOUT 60)
# What the daemon tests must know of the build they run on: under qemu-user
# (a cross build) CPU times are the emulation's and its translator faults pages
# in as it goes; under a sanitizer (asan/tsan presets) shadow memory is mapped
# lazily and mlockall is intercepted as a no-op.
set(SLANTD_TEST_ENVIRONMENT "")
if(CMAKE_CROSSCOMPILING)
  list(APPEND SLANTD_TEST_ENVIRONMENT "SLANTD_EMULATED=1")
endif()
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize=")
  list(APPEND SLANTD_TEST_ENVIRONMENT "SLANT_SANITIZED=1")
endif()
foreach(mode height-gate tilt nav-loss bad-input unplug slow-disk links deadlines noisy)
  add_test(NAME slantd_${mode}
           COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/slantd_peer.py ${mode}
                   $<TARGET_FILE_DIR:slantd> ${SLANT_MAVLINK_PYTHON_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/slantd-work)
  set_tests_properties(slantd_${mode} PROPERTIES TIMEOUT 120 RUN_SERIAL TRUE)
  if(SLANTD_TEST_ENVIRONMENT)
    set_tests_properties(slantd_${mode} PROPERTIES ENVIRONMENT "${SLANTD_TEST_ENVIRONMENT}")
  endif()
endforeach()
# The autopilot link both ways ([links] autopilot), pymavlink playing the autopilot on a
# pty pair (the TELEM UART) and on UDP: stream requests, TIMESYNC, faults, reboots; and
# slant-emulator --pose-from casting its scans from the pose pymavlink sends.
foreach(mode serial udp pose-from)
  add_test(NAME slantd_autopilot_${mode}
           COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/slantd_autopilot.py ${mode}
                   $<TARGET_FILE_DIR:slantd> ${SLANT_MAVLINK_PYTHON_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/slantd-work)
  set_tests_properties(slantd_autopilot_${mode} PROPERTIES TIMEOUT 120 RUN_SERIAL TRUE)
  if(SLANTD_TEST_ENVIRONMENT)
    set_tests_properties(slantd_autopilot_${mode} PROPERTIES ENVIRONMENT "${SLANTD_TEST_ENVIRONMENT}")
  endif()
endforeach()
# A recording cut short (truncated, torn page, unwritten sector; slantd killed
# with SIGKILL): every whole record comes back, at most fsync_interval_s is lost.
slant_test(test_power_cut LIBS slant::slog)
add_dependencies(test_power_cut slantd slant-emulator)
# Exit codes and one-line messages of cli.md.
# The fault matrix, short (tools/faults/run_matrix.py --quick): byte errors at
# 1e-3 and 1e-4, an unplug, a sensor reboot, each against the real emulator and
# daemon with generous bounds; no damaged scan accepted. `make faults` runs it all.
add_test(NAME faults:matrix_quick
         COMMAND ${SLANT_PYTHON} ${PROJECT_SOURCE_DIR}/tools/faults/run_matrix.py --quick --check
                 --bin $<TARGET_FILE_DIR:slantd>)
set_tests_properties(faults:matrix_quick PROPERTIES LABELS faults TIMEOUT 150 RUN_SERIAL TRUE)
if(SLANTD_TEST_ENVIRONMENT)
  set_tests_properties(faults:matrix_quick PROPERTIES ENVIRONMENT "${SLANTD_TEST_ENVIRONMENT}")
endif()

function(slantd_cli_test name expected_rc expected_text)
  add_test(NAME slantd_cli:${name}
           COMMAND sh -c "out=$($<TARGET_FILE:slantd> \"$@\" 2>&1); rc=$?; echo \"$out\"; \
                          [ $rc -eq ${expected_rc} ] && echo \"$out\" | grep -q -- '${expected_text}'"
                   slantd ${ARGN})
endfunction()
slantd_cli_test(bad_usage_exits_2 2 "not expected" --bogus)
slantd_cli_test(sim_faults_need_sim 2 "needs --sim" --sim-faults unplug@1)
slantd_cli_test(missing_config_names_the_file 1 "/nonexistent/x.toml" --config /nonexistent/x.toml)
slantd_cli_test(no_scanner_configured 1 "no scanner configured" --nav-udp 127.0.0.1:0)
slantd_cli_test(bad_output_address 1 "out_udp.*not a numeric IP:PORT"
                --sim ${PROJECT_SOURCE_DIR}/scenarios/imav2010.toml --out-udp nonsense)
slantd_cli_test(sim_uses_the_scenario_mount 0 "kappa_deg = 6$"
                --sim ${PROJECT_SOURCE_DIR}/scenarios/kappa6-2m.toml --print-config)
slantd_cli_test(sim_uses_the_scenario_mirror 0 "^mirror_steps = \\[0, 19\\]$"
                --sim ${PROJECT_SOURCE_DIR}/scenarios/mirror-hover.toml --print-config)
slantd_cli_test(print_config_round_trips 0 "^fifo_priority = 50$"
                --config ${PROJECT_SOURCE_DIR}/apps/slantd/slantd.toml --print-config)
# [realtime] asked for, the rights not there: one clear line each, and slantd runs on.
add_test(NAME slantd_cli:realtime_without_rights_says_so
         COMMAND sh -c "out=$(prlimit --rtprio=0 --memlock=65536 \
                          setpriv --bounding-set=-sys_nice,-ipc_lock $<TARGET_FILE:slantd> \
                          --sim ${PROJECT_SOURCE_DIR}/scenarios/imav2010.toml --duration 1 --quiet \
                          --config ${PROJECT_SOURCE_DIR}/apps/slantd/slantd.toml 2>&1); rc=$?; \
                          echo \"$out\"; [ $rc -eq 0 ] && \
                          echo \"$out\" | grep -q 'SCHED_FIFO priority 50 not set: Operation not permitted' && \
                          { [ -n \"$SLANT_SANITIZED\" ] || echo \"$out\" | grep -q 'mlockall failed'; } && \
                          echo \"$out\" | grep -q 'summary: '")
set_tests_properties(slantd_cli:realtime_without_rights_says_so PROPERTIES TIMEOUT 30)
if(SLANTD_TEST_ENVIRONMENT)
  set_tests_properties(slantd_cli:realtime_without_rights_says_so PROPERTIES
                       ENVIRONMENT "${SLANTD_TEST_ENVIRONMENT}")
endif()
# make install into a temporary prefix; a consumer project finds slant::core there.
add_test(NAME slantd_install_find_package
         COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/slantd_install.py
                 ${PROJECT_BINARY_DIR} ${CMAKE_COMMAND} ${CMAKE_CURRENT_BINARY_DIR}/slantd-work
                 "${CMAKE_TOOLCHAIN_FILE}")
set_tests_properties(slantd_install_find_package PROPERTIES TIMEOUT 300)
# A consumer of a sanitized library links the sanitizer's runtime too.
set_tests_properties(slantd_install_find_package PROPERTIES ENVIRONMENT
                     "SLANT_CONSUMER_CXX_FLAGS=${CMAKE_CXX_FLAGS};SLANT_CONSUMER_LINKER_FLAGS=${CMAKE_EXE_LINKER_FLAGS}")
# --- end daemon

# --- calibrate
# The mount estimator on synthetic flights (known answers), and slant-calibrate
# end to end on slant-sim recordings of the calib-* scenarios.
slant_test(test_calibrate LIBS slant::calibrate)
if(TARGET slant-sim)
  slant_test(test_calibrate_cli LIBS slant::config slant::slog)
  add_dependencies(test_calibrate_cli slant-sim slant-calibrate slant-replay)
endif()
# --- end calibrate

# --- export / import (tools/export, tools/import: Python, the pinned venv)
# slant-export: a simulated flight into MCAP, read back with the mcap reader against the CSV.
if(TARGET slant-sim AND TARGET slant-replay)
  foreach(case Export Render Cli)
    add_test(NAME export:${case} COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_export.py ${case})
    set_tests_properties(export:${case} PROPERTIES ENVIRONMENT "SLANT_BINARY_DIR=${PROJECT_BINARY_DIR}" TIMEOUT 300)
  endforeach()
  if(TARGET slantd)
    add_test(NAME export:DaemonRecording
             COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_export.py DaemonRecording)
    set_tests_properties(export:DaemonRecording PROPERTIES ENVIRONMENT "SLANT_BINARY_DIR=${PROJECT_BINARY_DIR}"
                         TIMEOUT 300)
  endif()
endif()
# slant-import: bags written with rosbags (ROS 1, ROS 2, MCAP; each attitude source),
# converted, replayed by slant-replay, heights against the known flight.
if(TARGET slant-replay AND TARGET slant-calibrate)
  foreach(case ros1_imu ros1_pose ros2_odom ros2_imu mcap_file_pose other_scanner_geometry_maps_onto_nearest_steps
          static_pose_for_a_bench errors_are_one_clear_line old_ros1_bag_with_stated_lengths_off
          old_ros1_bag_with_counts_off cut_old_bag_imports_its_complete_chunks broken_bags_fail_in_one_line
          calibrate_and_export_work_on_an_import usage)
    add_test(NAME import:${case} COMMAND ${SLANT_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_import.py Import.test_${case})
    set_tests_properties(import:${case} PROPERTIES ENVIRONMENT "SLANT_BINARY_DIR=${PROJECT_BINARY_DIR}" TIMEOUT 300)
  endforeach()
endif()
# --- end export / import
