#pragma once
// The reconstruction layer's error table (CONVENTIONS.md "Errors"): every
// rejection of bad input names what is wrong and where (level z, file line,
// contour index), and says what to do. Errors are values, never exceptions
// past this layer: the daemon checks them at its own layer.

#include <cstddef>
#include <optional>
#include <string>
#include <utility>
#include <variant>

#include "reconstruct/geometry.hpp"

namespace lamina::reconstruct {

enum class ErrorCode {
  kNonFinite,          ///< a coordinate (or z) is NaN or infinite
  kTooFewPoints,       ///< fewer than 3 distinct, non-collinear points after cleaning
  kSelfIntersection,   ///< a contour crosses or touches itself
  kContoursCross,      ///< two contours of one level cross or touch
  kDuplicateLevel,     ///< a level with this z is already in the skin
  kNotBetweenLevels,   ///< insert_level outside the skin's z range
  kTooFewLevels,       ///< finish / reconstruct need at least two levels
  kGeometryFailure,    ///< an exact-geometry precondition failed inside CGAL (skin unchanged)
};

/// Short name of a code ("self-intersection").
const char* to_string(ErrorCode code) noexcept;

inline constexpr std::size_t k_no_index = static_cast<std::size_t>(-1);

struct Error {
  ErrorCode code = ErrorCode::kNonFinite;
  double z = 0;                            ///< level concerned
  std::size_t level_line = 0;              ///< its "level" line in the file, 0 when unknown
  std::size_t contour = k_no_index;        ///< index of the contour in its level, as given
  std::size_t contour_line = 0;            ///< its "contour" line in the file, 0 when unknown
  std::size_t other_contour = k_no_index;  ///< second contour (kContoursCross)
  std::optional<Point2> where;             ///< location of the fault, mm
  std::string message;                     ///< one line: what, where, what to do
};

/// Either a value or an Error.
template <class T>
class Result {
 public:
  Result(T value) : state_(std::move(value)) {}          // NOLINT: implicit on purpose
  Result(Error error) : state_(std::move(error)) {}      // NOLINT
  bool ok() const noexcept { return state_.index() == 0; }
  explicit operator bool() const noexcept { return ok(); }
  T& value() & { return std::get<0>(state_); }
  const T& value() const& { return std::get<0>(state_); }
  T&& value() && { return std::get<0>(std::move(state_)); }
  const Error& error() const { return std::get<1>(state_); }

 private:
  std::variant<T, Error> state_;
};

/// Success, or the Error that left the object unchanged.
struct [[nodiscard]] Status {
  std::optional<Error> error;
  bool ok() const noexcept { return !error; }
  explicit operator bool() const noexcept { return ok(); }
};

}  // namespace lamina::reconstruct
