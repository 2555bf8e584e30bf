# The fake ScanService with knobs, shared by the tests, the scenario's fake
# server and the protocol benchmark.
add_library(lamina_protocol_fake STATIC fake_scan_service.cpp)
target_link_libraries(lamina_protocol_fake PUBLIC lamina_protocol PRIVATE lamina::warnings)
target_include_directories(lamina_protocol_fake PUBLIC ${PROJECT_SOURCE_DIR})

lamina_add_executable(protocol-fake-server
  SOURCES fake_server_main.cpp
  DEPS lamina_protocol_fake lamina_daemon Boost::program_options
)

lamina_add_test_binary(protocol
  SOURCES
    role_test.cpp
    sha256_test.cpp
    tokens_test.cpp
    event_hub_test.cpp
    events_test.cpp
    plan_validation_test.cpp
    router_test.cpp
    server_test.cpp
    client_test.cpp
  DEPS lamina_protocol_fake
)
