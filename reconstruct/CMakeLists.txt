# lamina_reconstruct: contours, forests, likeness, transitions, tiling,
# capping, the skin mesh, mesh and contour file I/O (docs/ARCHITECTURE.md; the method: DESIGN.md section 1).
# CGAL only PRIVATE: public headers expose plain value types.
lamina_add_library(lamina_reconstruct
  SOURCES
    geometry.cpp
    mesh_check.cpp
    mesh_io.cpp
    contour_file.cpp
    slice.cpp
    segment_index.cpp
    contour.cpp
    forest.cpp
    level.cpp
    likeness.cpp
    correspondence.cpp
    transition.cpp
    tile_tube.cpp
    tube_fold.cpp
    cap.cpp
    branch.cpp
    skin.cpp
    report_json.cpp
    inspection.cpp
    nominal.cpp
    best_fit.cpp
    coverage.cpp
    inspect.cpp
    inspection_output.cpp
    inspector.cpp
  DEPS
    spdlog::spdlog
    nlohmann_json::nlohmann_json
  PRIVATE_DEPS
    lamina::cgal
)
# Eigen for the best fit's solve, in that file only: the other files' compile
# lines (and their ccache entries) stay as they were.
get_target_property(_lamina_eigen_include Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
set_source_files_properties(best_fit.cpp PROPERTIES COMPILE_OPTIONS "-isystem;${_lamina_eigen_include}")

lamina_add_executable(lamina-reconstruct
  SOURCES main.cpp
  DEPS lamina_reconstruct nlohmann_json::nlohmann_json Boost::program_options
)

lamina_add_executable(lamina-inspect
  SOURCES inspect_main.cpp
  DEPS lamina_reconstruct nlohmann_json::nlohmann_json
)

# CGAL's arrangement iterators (used by the 2D booleans in likeness.cpp)
# downcast list nodes in a way UBSan's vptr check rejects: a CGAL false
# positive, not ours. Everything else stays fully checked.
if(LAMINA_SANITIZE MATCHES "undefined")
  set_source_files_properties(likeness.cpp PROPERTIES COMPILE_OPTIONS -fno-sanitize=vptr)
endif()

# The tube tiling's triangle areas are square roots of sums of squares,
# never negative. Without errno and without CGAL's -frounding-math (this
# file uses no CGAL and runs in the default rounding mode) the compiler
# vectorises them; the values are the same, correctly rounded either way.
set_source_files_properties(tile_tube.cpp PROPERTIES COMPILE_OPTIONS "-fno-math-errno;-fno-rounding-math")
