# lamina_protocol: HTTP/WebSocket server and client, JSON messages, auth, and
# the ScanService interface the daemon implements. Beast is included only by
# server.cpp, session_manager.cpp, request_parser.cpp, http_session.cpp,
# websocket_session.cpp and client.cpp.
lamina_add_library(lamina_protocol
  SOURCES
    role.cpp
    plan.cpp
    status.cpp
    events.cpp
    level.cpp
    scan_service.cpp
    event_hub.cpp
    sha256.cpp
    tokens.cpp
    plan_validation.cpp
    router.cpp
    server.cpp
    session_manager.cpp
    request_parser.cpp
    http_session.cpp
    websocket_session.cpp
    client.cpp
  DEPS
    lamina::boost
    nlohmann_json::nlohmann_json
    spdlog::spdlog
  PRIVATE_DEPS
    lamina_view
    OpenSSL::Crypto
)

lamina_add_executable(laminactl
  SOURCES laminactl_main.cpp
  DEPS lamina_protocol Boost::program_options
)
