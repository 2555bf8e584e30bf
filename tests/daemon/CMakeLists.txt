lamina_add_test_binary(daemon
  SOURCES
    cli_test.cpp
    logging_test.cpp
  DEPS lamina_daemon
)
