lamina_add_test_binary(reconstruct
  SOURCES
    geometry_test.cpp
    mesh_check_test.cpp
    mesh_check_oracle_test.cpp
    mesh_io_test.cpp
    contour_file_test.cpp
    slice_test.cpp
    dev_meshes_test.cpp
    shapes_test.cpp
    contour_test.cpp
    forest_test.cpp
    likeness_test.cpp
    correspondence_test.cpp
    transition_test.cpp
    tile_tube_test.cpp
    tube_fold_test.cpp
    cap_test.cpp
    branch_test.cpp
    skin_test.cpp
    degenerate_test.cpp
    report_json_test.cpp
    nominal_test.cpp
    inspect_test.cpp
    inspection_output_test.cpp
    inspector_test.cpp
  # lamina::cgal for mesh_check_oracle_test.cpp: CGAL's exact predicates
  # are the oracle of the floating-point filters in mesh_check.cpp.
  DEPS lamina_reconstruct nlohmann_json::nlohmann_json lamina::cgal
  # The geometry is synchronous code: no handler outlives the frame that
  # made it. CGAL's exact number types keep big stack frames, and ASan's
  # fake stacks for detect_stack_use_after_return made these cases 4.5 times
  # slower (femur at 30 levels: 3.9 s -> 17.5 s). The asynchronous code
  # (drivers, sim, protocol, daemon) keeps the check.
  ASAN_APPEND detect_stack_use_after_return=0
)

# The inspection against the simulated machine's touches: its own binary, so
# that lamina_sim's flags stay out of the geometry tests' compile lines.
lamina_add_test_binary(inspect
  SOURCES inspect_sim_test.cpp
  DEPS lamina_reconstruct lamina_sim
  ASAN_APPEND detect_stack_use_after_return=0  # synchronous, as above
)

