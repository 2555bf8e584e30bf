#include "sim/option_values.hpp"

#include <cmath>

namespace lamina::sim {

double option_number(const std::string& option, const std::string& text) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (text.empty() || used != text.size() || !std::isfinite(v))
    throw OptionError(option + ": '" + text + "' is not a number");
  return v;
}

std::vector<double> option_numbers(const std::string& option, const std::string& text, char separator,
                                   std::size_t count) {
  std::vector<double> out;
  std::size_t start = 0;
  for (;;) {
    const auto at = text.find(separator, start);
    out.push_back(option_number(option, text.substr(start, at == std::string::npos ? std::string::npos : at - start)));
    if (at == std::string::npos) break;
    start = at + 1;
  }
  if (out.size() != count)
    throw OptionError(option + ": expected " + std::to_string(count) + " numbers separated by '" + separator +
                      "', got '" + text + "'");
  return out;
}

}  // namespace lamina::sim
