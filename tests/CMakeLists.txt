# Tests mirror the source tree: tests/<folder>/ builds one GoogleTest binary,
# lamina_<folder>_tests, whose cases CTest lists one by one.
include(GoogleTest)

# lamina_add_test_binary(FOLDER SOURCES... DEPS ... [ASAN_APPEND OPTIONS])
# ASAN_APPEND: ASan options appended to the caller's ASAN_OPTIONS for these
# cases only (later options win).
function(lamina_add_test_binary folder)
  cmake_parse_arguments(ARG "" "ASAN_APPEND" "SOURCES;DEPS" ${ARGN})
  set(extra)
  if(ARG_ASAN_APPEND)
    set(extra ENVIRONMENT_MODIFICATION "ASAN_OPTIONS=string_append::${ARG_ASAN_APPEND}")
  endif()
  set(target lamina_${folder}_tests)
  add_executable(${target} ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gmock GTest::gtest_main lamina::warnings)
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${target} PRIVATE
    LAMINA_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    LAMINA_BINARY_DIR="${PROJECT_BINARY_DIR}"
    LAMINA_CGAL_MESHES="${LAMINA_CGAL_MESHES}")
  gtest_discover_tests(${target}
    TEST_PREFIX "${folder}."
    DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS "${folder}" TIMEOUT 300 ${extra})
endfunction()

# lamina_add_scenario(NAME SCRIPT [LABELS ...] [ARGS ...] [SKIP_RETURN_CODE N]):
# a shell scenario that runs the real binaries the way a user would; it gets
# the build dir as $1, then ARGS. Exit N (a known gap, measured and printed)
# is reported by CTest as skipped, never as passed.
function(lamina_add_scenario name script)
  cmake_parse_arguments(ARG "" "SKIP_RETURN_CODE;TIMEOUT" "LABELS;ARGS" ${ARGN})
  if(NOT DEFINED ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  add_test(NAME scenario.${name} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/${script} ${PROJECT_BINARY_DIR} ${ARG_ARGS})
  set_tests_properties(scenario.${name} PROPERTIES LABELS "scenario;${ARG_LABELS}" TIMEOUT ${ARG_TIMEOUT}
    ENVIRONMENT "LAMINA_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  if(DEFINED ARG_SKIP_RETURN_CODE)
    set_tests_properties(scenario.${name} PROPERTIES SKIP_RETURN_CODE ${ARG_SKIP_RETURN_CODE})
  endif()
endfunction()

if(LAMINA_TESTS)
  add_subdirectory(reconstruct)
  add_subdirectory(drivers)
  add_subdirectory(sim)
  add_subdirectory(protocol)
  add_subdirectory(daemon)
  lamina_add_scenario(command_lines scenarios/command_lines.sh)
  lamina_add_scenario(reconstruct_cli scenarios/reconstruct_cli.sh LABELS reconstruct)
  lamina_add_scenario(inspect_cli scenarios/inspect_cli.sh LABELS reconstruct inspect)
  lamina_add_scenario(grbl_socat scenarios/grbl_socat.sh LABELS grbl)
  lamina_add_scenario(modbus_mbpoll scenarios/modbus_mbpoll.sh LABELS modbus)
  lamina_add_scenario(protocol_curl scenarios/protocol_curl.sh LABELS protocol)
  lamina_add_scenario(daemon_http scenarios/daemon_http.sh LABELS protocol)
  # One test per case, so that a loaded machine runs them side by side and
  # each keeps its own timeout (all seven took over 600 s at load 8).
  foreach(case IN ITEMS request_kill lockout racing_starts start_after_done restart fault_abort messages)
    lamina_add_scenario(hostile_daemon_${case} scenarios/hostile_daemon.sh LABELS protocol daemon ARGS ${case})
  endforeach()
  lamina_add_scenario(contract_laminad scenarios/contract.sh LABELS protocol ARGS laminad)
  lamina_add_scenario(contract_fake scenarios/contract.sh LABELS protocol ARGS fake)
  lamina_add_scenario(kill_resume scenarios/kill_resume.sh LABELS daemon)
  lamina_add_scenario(demo_start scenarios/demo_start.sh LABELS daemon)
  lamina_add_test_binary(view SOURCES protocol/view/assets_test.cpp DEPS lamina_view)
  lamina_add_scenario(live_view scenarios/live_view.sh LABELS view)
  # The page's PLY reader and mesh fetch under Node (no browser, no three.js).
  find_program(LAMINA_NODE node REQUIRED)
  add_test(NAME view.ply_reader COMMAND ${LAMINA_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/protocol/view/ply_test.mjs)
  set_tests_properties(view.ply_reader PROPERTIES LABELS view TIMEOUT 60)
  add_test(NAME view.machine_time COMMAND ${LAMINA_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/protocol/view/format_test.mjs)
  set_tests_properties(view.machine_time PROPERTIES LABELS view TIMEOUT 60)
  add_test(NAME view.schema COMMAND ${LAMINA_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/protocol/view/schema_test.mjs)
  set_tests_properties(view.schema PROPERTIES LABELS view TIMEOUT 60)
  add_test(NAME view.controls COMMAND ${LAMINA_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/protocol/view/controls_test.mjs)
  set_tests_properties(view.controls PROPERTIES LABELS view TIMEOUT 60)
  add_subdirectory(tools)
  lamina_add_scenario(e2e_meshcheck scenarios/e2e_meshcheck.sh LABELS e2e)
  # End to end: laminad --once against lamina-sim as separate processes, one
  # case per path and part so that ctest -j runs them side by side and a
  # known gap of one part skips that case only. Adding a path: e2e_lib.sh
  # (e2e_path) and a line here. Every path scans every part but for Modbus
  # RTU, which skips knot1: at the pty's serial pace it took 227 s of wall
  # time in a release build on a loaded machine (it passed; TCP runs the
  # same driver and map).
  foreach(scan IN ITEMS sim:sphere sim:torus sim:handle sim:knot1 grbl:sphere grbl:torus grbl:handle grbl:knot1
                        modbus-tcp:sphere modbus-tcp:torus modbus-tcp:handle modbus-tcp:knot1
                        modbus-rtu:sphere modbus-rtu:torus modbus-rtu:handle
                        arm:sphere arm:torus arm:handle arm:knot1
                        ippdme:sphere ippdme:torus ippdme:handle ippdme:knot1)
    string(REPLACE ":" ";" parts ${scan})
    list(GET parts 0 path)
    list(GET parts 1 part)
    string(REPLACE "-" "_" name "e2e_${path}_${part}")
    lamina_add_scenario(${name} scenarios/e2e_scan.sh LABELS e2e ARGS ${path} ${part} SKIP_RETURN_CODE 77)
  endforeach()
  lamina_add_scenario(e2e_faults scenarios/e2e_faults.sh LABELS e2e)
  lamina_add_scenario(e2e_ippdme_faults scenarios/e2e_ippdme_faults.sh LABELS e2e)
  # Acquisition (issue 16): every development mesh at 100 mm, centred, near
  # a corner and turned 37 degrees near an edge of a 240 x 240 mm search
  # region, through the in-process machine (no waiting: machine time is the
  # machine's own clock); two separate bodies; one part through each table
  # driver against lamina-sim. `ctest -L acquisition` runs them all,
  # `-L acquisition_drivers` the driver paths alone.
  foreach(part IN ITEMS sphere966 handle rotor_small knot1 femur elephant couplingdown)
    foreach(placement IN ITEMS centred corner rotated)
      lamina_add_scenario(acq_sim_${part}_${placement} scenarios/e2e_acquisition.sh LABELS acquisition
        ARGS sim ${part} ${placement} SKIP_RETURN_CODE 77 TIMEOUT 900)
    endforeach()
  endforeach()
  lamina_add_scenario(acq_sim_two_bodies scenarios/e2e_acquisition.sh LABELS acquisition
    ARGS sim two-bodies centred SKIP_RETURN_CODE 77 TIMEOUT 900)
  foreach(scan IN ITEMS grbl:handle:corner modbus-tcp:knot1:rotated modbus-rtu:femur:centred)
    string(REPLACE ":" ";" fields ${scan})
    list(GET fields 0 path)
    list(GET fields 1 part)
    list(GET fields 2 placement)
    string(REPLACE "-" "_" name "acq_${path}_${part}_${placement}")
    lamina_add_scenario(${name} scenarios/e2e_acquisition.sh LABELS "acquisition;acquisition_drivers"
      ARGS ${path} ${part} ${placement} SKIP_RETURN_CODE 77 TIMEOUT 900)
  endforeach()
endif()
if(LAMINA_BENCH)
  add_subdirectory(bench)
endif()
add_subdirectory(fuzz)
