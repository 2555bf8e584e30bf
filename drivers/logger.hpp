#pragma once
// Drivers log through the spdlog logger they are given; none (a test, a
// tool) means a logger that drops everything, never a null pointer.

#include <memory>

#include <spdlog/logger.h>
#include <spdlog/sinks/null_sink.h>

namespace lamina::drivers {

inline std::shared_ptr<spdlog::logger> logger_or_quiet(std::shared_ptr<spdlog::logger> log) {
  if (log) return log;
  return std::make_shared<spdlog::logger>("lamina-driver", std::make_shared<spdlog::sinks::null_sink_mt>());
}

}  // namespace lamina::drivers
