# lamina_protocol: HTTP/WebSocket server and client, JSON messages, auth, and
# the ScanService interface the daemon implements.
lamina_add_library(lamina_protocol
  SOURCES
    role.cpp
  DEPS
    lamina::boost
    nlohmann_json::nlohmann_json
    spdlog::spdlog
)

lamina_add_executable(laminactl
  SOURCES laminactl_main.cpp
  DEPS lamina_protocol
)
