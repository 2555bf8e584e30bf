lamina_add_test_binary(sim
  SOURCES
    part_spec_test.cpp
  DEPS lamina_sim
)
