# MAVLink C headers generated at build time by pymavlink's mavgen from the
# project dialect (src/mavlink/slant.xml, which includes common.xml).
# The Python comes from the project virtual environment made by `make deps`;
# generation is always a host step, also in cross builds.
set(SLANT_PYTHON "${PROJECT_SOURCE_DIR}/.venv/bin/python" CACHE FILEPATH
    "Python interpreter that has pymavlink (made by make deps)")
if(NOT EXISTS "${SLANT_PYTHON}")
  message(FATAL_ERROR "slant: ${SLANT_PYTHON} not found; run `make deps` first "
                      "(it makes the virtual environment with pymavlink)")
endif()
execute_process(
  COMMAND "${SLANT_PYTHON}" -c "import pymavlink, os; print(os.path.join(os.path.dirname(pymavlink.__file__), 'dialects', 'v20'))"
  OUTPUT_VARIABLE SLANT_MAVLINK_XML_DIR OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE _slant_pymavlink_rc)
if(NOT _slant_pymavlink_rc EQUAL 0)
  message(FATAL_ERROR "slant: pymavlink is not importable by ${SLANT_PYTHON}; run `make deps`")
endif()

set(SLANT_MAVLINK_DIALECT "${PROJECT_SOURCE_DIR}/src/mavlink/slant.xml")
set(SLANT_MAVLINK_OUT "${PROJECT_BINARY_DIR}/mavlink")
set(_slant_mavlink_work "${PROJECT_BINARY_DIR}/mavlink-xml")
set(_slant_mavlink_stamp "${SLANT_MAVLINK_OUT}/slant/mavlink.h")

add_custom_command(
  OUTPUT "${_slant_mavlink_stamp}"
  COMMAND ${CMAKE_COMMAND} -E make_directory "${_slant_mavlink_work}"
  COMMAND ${CMAKE_COMMAND} -E copy "${SLANT_MAVLINK_XML_DIR}/common.xml"
          "${SLANT_MAVLINK_XML_DIR}/standard.xml" "${SLANT_MAVLINK_XML_DIR}/minimal.xml"
          "${SLANT_MAVLINK_DIALECT}" "${_slant_mavlink_work}/"
  COMMAND "${SLANT_PYTHON}" -m pymavlink.tools.mavgen --lang=C --wire-protocol=2.0
          -o "${SLANT_MAVLINK_OUT}" "${_slant_mavlink_work}/slant.xml"
  DEPENDS "${SLANT_MAVLINK_DIALECT}"
  COMMENT "Generating MAVLink C headers (pymavlink mavgen)"
  VERBATIM)
add_custom_target(slant_mavlink_generate DEPENDS "${_slant_mavlink_stamp}")

add_library(slant_mavlink_headers INTERFACE)
add_dependencies(slant_mavlink_headers slant_mavlink_generate)
# The generated headers are for the library's own sources and the tests; no
# public header includes them, so an installed slant::mavlink does not need them.
target_include_directories(slant_mavlink_headers SYSTEM INTERFACE "$<BUILD_INTERFACE:${SLANT_MAVLINK_OUT}>")

# The same dialect as a Python module for pymavlink (build/mavlink-py/slant_dialect.py),
# used by the interoperability tests as the independent peer. Built on demand.
set(SLANT_MAVLINK_PYTHON_DIR "${PROJECT_BINARY_DIR}/mavlink-py")
add_custom_command(
  OUTPUT "${SLANT_MAVLINK_PYTHON_DIR}/slant_dialect.py"
  COMMAND ${CMAKE_COMMAND} -E make_directory "${SLANT_MAVLINK_PYTHON_DIR}"
  COMMAND "${SLANT_PYTHON}" -m pymavlink.tools.mavgen --lang=Python3 --wire-protocol=2.0
          -o "${SLANT_MAVLINK_PYTHON_DIR}/slant_dialect.py" "${_slant_mavlink_work}/slant.xml"
  DEPENDS "${_slant_mavlink_stamp}"
  COMMENT "Generating the MAVLink dialect for pymavlink"
  VERBATIM)
add_custom_target(slant_mavlink_python DEPENDS "${SLANT_MAVLINK_PYTHON_DIR}/slant_dialect.py")
