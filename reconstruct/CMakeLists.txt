# lamina_reconstruct: contours, forests, likeness, transitions, tiling,
# capping, the skin mesh, mesh and contour file I/O (DESIGN.md section 1).
# CGAL only PRIVATE: public headers expose plain value types.
lamina_add_library(lamina_reconstruct
  SOURCES
    geometry.cpp
    mesh_check.cpp
    mesh_io.cpp
    contour_file.cpp
    slice.cpp
  DEPS
    spdlog::spdlog
  PRIVATE_DEPS
    lamina::cgal
)

lamina_add_executable(lamina-reconstruct
  SOURCES main.cpp
  DEPS lamina_reconstruct
)
