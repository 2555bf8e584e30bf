lamina_add_test_binary(protocol
  SOURCES
    role_test.cpp
  DEPS lamina_protocol
)
