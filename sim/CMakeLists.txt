# lamina_sim: part models, probe physics, fault injection, device emulators on
# a pty / TCP, and the in-process SimDevice. CGAL only PRIVATE.
lamina_add_library(lamina_sim
  SOURCES
    arm_emulator.cpp
    contour_trace.cpp
    emulator_link.cpp
    fault_spec.cpp
    grbl_emulator.cpp
    ippdme_emulator.cpp
    machine.cpp
    modbus_emulator.cpp
    option_values.cpp
    part.cpp
    part_spec.cpp
    primitives.cpp
    probe_physics.cpp
    pty.cpp
    section.cpp
    sim_device.cpp
  DEPS
    lamina_drivers
    spdlog::spdlog
  PRIVATE_DEPS
    lamina::cgal
)

lamina_add_executable(lamina-sim
  SOURCES main.cpp
  DEPS lamina_sim Boost::program_options
)
