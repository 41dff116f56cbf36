# libFuzzer targets (clang only; the `fuzz` preset builds the whole project with
# ASan + UBSan and fuzzer coverage, so the libraries under test are instrumented).
#   fuzz_<name> fuzz/corpus/<name>/ -max_total_time=60
# `make fuzz` builds them in build-fuzz/ and gives each a short smoke run (fuzz/smoke.sh).
set(SLANT_FUZZ_TARGETS scip_parser scip_driver nav_decoder nav_signed slog_reader scenario config)
set(_fuzz_libs_scip_parser slant::hokuyo)
set(_fuzz_libs_scip_driver slant::hokuyo)
set(_fuzz_libs_nav_decoder slant::mavlink)
set(_fuzz_libs_nav_signed slant::mavlink)
set(_fuzz_libs_slog_reader slant::slog)
set(_fuzz_libs_scenario slant::scenario)
set(_fuzz_libs_config slant::config)
foreach(name ${SLANT_FUZZ_TARGETS})
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE ${_fuzz_libs_${name}})
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  slant_warnings(fuzz_${name})
endforeach()

# Writes the seed corpora from the project's own encoders (run by hand; checked in).
add_executable(fuzz-make-seeds make_seeds.cpp)
target_link_libraries(fuzz-make-seeds PRIVATE slant::hokuyo slant::mavlink slant::slog slant::config)
slant_warnings(fuzz-make-seeds)

# clang 14 warns where gcc 12 does not. In this clang-only build those few stay
# warnings instead of errors in the libraries under test, so fuzzing does not
# wait for them; the gcc builds keep -Werror for everything.
set(SLANT_FUZZ_CLANG_ONLY_WARNINGS unused-private-field)
foreach(lib slant_core slant_hokuyo slant_slog slant_mavlink slant_config slant_scenario slant_sim)
  if(TARGET ${lib})
    foreach(w ${SLANT_FUZZ_CLANG_ONLY_WARNINGS})
      target_compile_options(${lib} PRIVATE -Wno-error=${w})
    endforeach()
  endif()
endforeach()

# Everything `make fuzz` needs, without the programs and tests of the project.
add_custom_target(fuzz_all)
foreach(name ${SLANT_FUZZ_TARGETS})
  add_dependencies(fuzz_all fuzz_${name})
endforeach()
