#include "sim/option_values.hpp"

#include <functional>

#include <gtest/gtest.h>

namespace lamina::sim {
namespace {

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const OptionError& e) {
    return e.what();
  }
  return "no error";
}

TEST(OptionValues, ReadsWholeFiniteNumbers) {
  EXPECT_EQ(option_number("--scale", "2.5"), 2.5);
  EXPECT_EQ(option_number("--scale", "-1e3"), -1000);
  EXPECT_EQ(error_of([] { option_number("--scale", "2.5mm"); }), "--scale: '2.5mm' is not a number");
  EXPECT_EQ(error_of([] { option_number("--scale", ""); }), "--scale: '' is not a number");
  EXPECT_EQ(error_of([] { option_number("--noise", "inf"); }), "--noise: 'inf' is not a number");
  EXPECT_EQ(error_of([] { option_number("--noise", "nan"); }), "--noise: 'nan' is not a number");
  EXPECT_EQ(error_of([] { option_number("--noise", "1e999"); }), "--noise: '1e999' is not a number");
}

TEST(OptionValues, ReadsAListOfExactlyCountNumbers) {
  EXPECT_EQ(option_numbers("--place", "150,150,0", ',', 3), (std::vector<double>{150, 150, 0}));
  EXPECT_EQ(option_numbers("--trace-levels", "1:40:2", ':', 3), (std::vector<double>{1, 40, 2}));
  EXPECT_EQ(error_of([] { option_numbers("--place", "150,150", ',', 3); }),
            "--place: expected 3 numbers separated by ',', got '150,150'");
  EXPECT_EQ(error_of([] { option_numbers("--place", "150,,0", ',', 3); }), "--place: '' is not a number");
  EXPECT_EQ(error_of([] { option_numbers("--place", "1,2,3,", ',', 3); }), "--place: '' is not a number");
}

}  // namespace
}  // namespace lamina::sim
