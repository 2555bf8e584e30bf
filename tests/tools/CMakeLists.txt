# Peers and checkers the scenarios run beside the real binaries.

# lamina-meshcheck measures a scanned mesh against the part lamina-sim probed
# (tests/scenarios/e2e_*.sh). It is built whole at -O2 and without
# sanitizers, its geometry (mesh checks, Hausdorff distance, the part built as
# lamina-sim builds it) compiled again here: the checker is a measuring
# instrument, not code under test (these sources run under ASan+UBSan in
# tests/reconstruct and tests/sim). Instrumented at -O1, one check of a
# sphere scan against sphere:40's 327,680 triangles took 60 s of CPU; with
# the geometry uninstrumented but the ASan runtime still linked, 17 s;
# uninstrumented throughout, 5 s. That is what lets the end-to-end set fit
# CI's budget. Later options win: these undo the build-wide -O1 and
# -fsanitize=... for these two targets only.
set(lamina_uninstrumented -O2 -fno-sanitize=all)
add_library(lamina_meshcheck_geometry STATIC
  ${PROJECT_SOURCE_DIR}/reconstruct/mesh_check.cpp
  ${PROJECT_SOURCE_DIR}/reconstruct/mesh_io.cpp
  ${PROJECT_SOURCE_DIR}/sim/option_values.cpp
  ${PROJECT_SOURCE_DIR}/sim/part.cpp
  ${PROJECT_SOURCE_DIR}/sim/part_spec.cpp
  ${PROJECT_SOURCE_DIR}/sim/primitives.cpp
  ${PROJECT_SOURCE_DIR}/sim/probe_physics.cpp
)
target_include_directories(lamina_meshcheck_geometry PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lamina_meshcheck_geometry PUBLIC spdlog::spdlog PRIVATE lamina::cgal lamina::warnings)
target_compile_options(lamina_meshcheck_geometry PRIVATE ${lamina_uninstrumented})

lamina_add_executable(lamina-meshcheck
  SOURCES meshcheck_main.cpp
  DEPS lamina_meshcheck_geometry nlohmann_json::nlohmann_json Boost::program_options
)
target_compile_options(lamina-meshcheck PRIVATE ${lamina_uninstrumented})
target_link_options(lamina-meshcheck PRIVATE -fno-sanitize=all)
