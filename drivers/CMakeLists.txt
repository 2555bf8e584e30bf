# lamina_drivers: the Device interface and the GRBL, Modbus and arm drivers.
lamina_add_library(lamina_drivers
  SOURCES
    arm_parser.cpp
    device.cpp
    envelope.cpp
    errors.cpp
    grbl_parser.cpp
    modbus_device.cpp
    modbus_map.cpp
  DEPS
    lamina::boost
    PkgConfig::MODBUS
    spdlog::spdlog
)
