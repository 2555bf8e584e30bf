# Fuzz targets: each <name>_fuzz.cpp defines LLVMFuzzerTestOneInput.
#  - With -DLAMINA_FUZZ=ON (clang) they link libFuzzer: ./fuzz_<name> corpus/<name>
#  - Otherwise they link replay_main.cpp, and CTest replays the corpus under
#    the sanitizers, so every crash the fuzzer ever found stays fixed.

# lamina_add_fuzzer(NAME DEPS ...)
function(lamina_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  set(target fuzz_${name})
  if(LAMINA_FUZZ)
    add_executable(${target} ${name}_fuzz.cpp)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${target} ${name}_fuzz.cpp replay_main.cpp)
  endif()
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} lamina::warnings)
  if(LAMINA_TESTS AND NOT LAMINA_FUZZ)
    add_test(NAME fuzz.${name}.replay COMMAND ${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(fuzz.${name}.replay PROPERTIES LABELS fuzz TIMEOUT 300)
  endif()
endfunction()

lamina_add_fuzzer(part_spec DEPS lamina_sim)
lamina_add_fuzzer(contour_file DEPS lamina_reconstruct)
lamina_add_fuzzer(grbl_parser DEPS lamina_drivers)
lamina_add_fuzzer(arm_parser DEPS lamina_drivers)
lamina_add_fuzzer(ippdme_parser DEPS lamina_drivers)
lamina_add_fuzzer(http_request DEPS lamina_protocol)
lamina_add_fuzzer(http_session DEPS lamina_protocol)
lamina_add_fuzzer(config DEPS lamina_daemon)
lamina_add_fuzzer(journal DEPS lamina_daemon)
