lamina_add_test_binary(daemon
  SOURCES
    cli_test.cpp
    config_test.cpp
    crc32_test.cpp
    journal_test.cpp
    level_assembly_test.cpp
    logging_test.cpp
    plane_frame_test.cpp
    planner_test.cpp
    scan_record_test.cpp
    scan_session_test.cpp
    scan_settings_test.cpp
    stylus_compensation_test.cpp
    stylus_motion_test.cpp
  DEPS lamina_daemon
)
