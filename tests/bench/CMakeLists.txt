# Benchmarks print figures; CI builds them but does not run them.
#   ./build/release/tests/bench/bench_<name>
# lamina_add_bench(NAME SOURCES ... DEPS ...)
function(lamina_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(bench_${name} ${ARG_SOURCES})
  target_link_libraries(bench_${name} PRIVATE ${ARG_DEPS} benchmark::benchmark benchmark::benchmark_main lamina::warnings)
endfunction()

lamina_add_bench(geometry SOURCES geometry_bench.cpp DEPS lamina_reconstruct)
lamina_add_bench(reconstruct SOURCES reconstruct_bench.cpp DEPS lamina_reconstruct)
lamina_add_bench(dev_meshes SOURCES dev_meshes_bench.cpp DEPS lamina_reconstruct)
target_compile_definitions(bench_dev_meshes PRIVATE LAMINA_CGAL_MESHES="${LAMINA_CGAL_MESHES}")
lamina_add_bench(reconstruct_file SOURCES reconstruct_file_bench.cpp DEPS lamina_reconstruct)
target_compile_definitions(bench_reconstruct_file PRIVATE LAMINA_CGAL_MESHES="${LAMINA_CGAL_MESHES}")
lamina_add_bench(modbus SOURCES modbus_bench.cpp DEPS lamina_drivers lamina_sim)
lamina_add_bench(sim SOURCES sim_bench.cpp DEPS lamina_sim)
target_compile_definitions(bench_sim PRIVATE LAMINA_CGAL_MESHES="${LAMINA_CGAL_MESHES}")
lamina_add_bench(grbl SOURCES grbl_bench.cpp DEPS lamina_drivers lamina_sim)
lamina_add_bench(protocol SOURCES protocol_bench.cpp ../protocol/fake_scan_service.cpp DEPS lamina_protocol)
lamina_add_bench(daemon SOURCES daemon_bench.cpp DEPS lamina_daemon)
lamina_add_bench(scan_pipeline SOURCES scan_pipeline_bench.cpp DEPS lamina_daemon)
# The real laminad as a child process, with clients attached over loopback.
lamina_add_bench(daemon_load SOURCES daemon_load_bench.cpp DEPS lamina_protocol)
target_compile_definitions(bench_daemon_load PRIVATE LAMINA_LAMINAD="$<TARGET_FILE:laminad>"
  LAMINA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_include_directories(bench_daemon_load PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(bench_daemon_load laminad)
