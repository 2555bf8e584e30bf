# lamina_daemon: config, planner, scan session, journal, level assembly; the
# laminad binary is only main() wiring these parts.
lamina_add_library(lamina_daemon
  SOURCES
    cli.cpp
    config.cpp
    crc32.cpp
    device_factory.cpp
    finished_scan.cpp
    journal.cpp
    level_assembly.cpp
    logging.cpp
    scan_parts.cpp
    scan_record.cpp
    arm_trace.cpp
    scan_replay.cpp
    scan_run.cpp
    scan_session.cpp
    table_walk.cpp
    scan_settings.cpp
    search_map.cpp
    survey.cpp
    trace_stream.cpp
    service.cpp
    plane_frame.cpp
    contour_trace.cpp
    level_walk.cpp
    planner.cpp
    probing_stats.cpp
    stylus_compensation.cpp
    stylus_motion.cpp
  DEPS
    lamina_reconstruct
    lamina_drivers
    lamina_sim
    lamina_protocol
    tomlplusplus::tomlplusplus
    spdlog::spdlog
  PRIVATE_DEPS
    ZLIB::ZLIB
    Boost::program_options
)

lamina_add_executable(laminad
  SOURCES main.cpp
  DEPS lamina_daemon
)
