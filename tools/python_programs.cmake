# The Python programs (the pinned venv of tools/requirements.txt, SLANT_PYTHON) get a
# launcher in bin/ beside the C++ programs, so that they are run like them.
function(slant_python_program prog script)
  set(PROG ${prog})
  set(SCRIPT ${script})
  configure_file(${CMAKE_CURRENT_LIST_DIR}/python_launcher.sh.in ${CMAKE_CURRENT_BINARY_DIR}/launchers/${prog} @ONLY)
  file(COPY ${CMAKE_CURRENT_BINARY_DIR}/launchers/${prog} DESTINATION ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}
       FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
endfunction()

slant_python_program(slant-export tools/export/slant_export.py)
slant_python_program(slant-import tools/import/slant_import.py)
