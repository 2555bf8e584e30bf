lamina_add_test_binary(sim
  SOURCES
    arm_emulator_test.cpp
    contour_trace_test.cpp
    fault_spec_test.cpp
    grbl_emulator_test.cpp
    ippdme_emulator_test.cpp
    machine_test.cpp
    modbus_emulator_test.cpp
    option_values_test.cpp
    part_spec_test.cpp
    part_test.cpp
    primitives_test.cpp
    probe_physics_test.cpp
    pty_test.cpp
    section_test.cpp
    sim_device_test.cpp
  DEPS lamina_sim
)

# The Modbus emulator as a process, for tests/scenarios/modbus_mbpoll.sh.
lamina_add_executable(lamina-modbus-emulator SOURCES modbus_emulator_main.cpp DEPS lamina_sim)
