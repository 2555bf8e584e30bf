lamina_add_test_binary(drivers
  SOURCES
    arm_device_test.cpp
    arm_parser_test.cpp
    envelope_guard_test.cpp
    envelope_test.cpp
    grbl_device_test.cpp
    grbl_parser_test.cpp
    ippdme_device_test.cpp
    ippdme_parser_test.cpp
    modbus_device_test.cpp
  DEPS lamina_drivers lamina_sim  # modbus_device_test runs the emulator in-process
)
