lamina_add_test_binary(reconstruct
  SOURCES
    geometry_test.cpp
    mesh_check_test.cpp
    mesh_io_test.cpp
    contour_file_test.cpp
    slice_test.cpp
    shapes_test.cpp
  DEPS lamina_reconstruct
)
