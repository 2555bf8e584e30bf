#pragma once
// Numbers on a command line, as lamina-sim and lamina-meshcheck read them:
// "--scale 2.5", "--place 150,150,0". Each error names the option and the
// text it was given.

#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

namespace lamina::sim {

struct OptionError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// The whole of `text` as a finite number, or OptionError.
double option_number(const std::string& option, const std::string& text);

/// `count` numbers separated by `separator` ("150,150,0"), or OptionError.
std::vector<double> option_numbers(const std::string& option, const std::string& text, char separator,
                                   std::size_t count);

}  // namespace lamina::sim
