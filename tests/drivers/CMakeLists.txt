lamina_add_test_binary(drivers
  SOURCES
    envelope_test.cpp
  DEPS lamina_drivers
)
