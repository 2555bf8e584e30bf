#pragma once
// Result<T>: a value or an error, for the acquisition path, where nothing throws
// past its layer (CONVENTIONS.md, "Errors").

#include <string>
#include <system_error>
#include <utility>
#include <variant>

namespace lamina::drivers {

/// An error: a code from the drivers' error table plus a human sentence that
/// says what happened and, where possible, what to do.
struct Error {
  std::error_code code;   ///< machine-readable (compare against DeviceError)
  std::string message;    ///< what happened, for logs and the operator
};

template <class T>
class [[nodiscard]] Result {
public:
  Result(T value) : storage_(std::move(value)) {}          // NOLINT: implicit on purpose
  Result(Error error) : storage_(std::move(error)) {}      // NOLINT
  bool ok() const noexcept { return storage_.index() == 0; }
  explicit operator bool() const noexcept { return ok(); }
  const T& value() const& { return std::get<0>(storage_); }
  T& value() & { return std::get<0>(storage_); }
  T&& value() && { return std::get<0>(std::move(storage_)); }
  const Error& error() const& { return std::get<1>(storage_); }
  const T& operator*() const& { return value(); }
  const T* operator->() const { return &value(); }
  T* operator->() { return &value(); }
  T& operator*() & { return value(); }

private:
  std::variant<T, Error> storage_;
};

/// Result of an operation that yields nothing but success or an error.
template <>
class [[nodiscard]] Result<void> {
public:
  Result() = default;
  Result(Error error) : error_(std::move(error)), failed_(true) {}  // NOLINT
  bool ok() const noexcept { return !failed_; }
  explicit operator bool() const noexcept { return ok(); }
  const Error& error() const& { return error_; }

private:
  Error error_{};
  bool failed_ = false;
};

}  // namespace lamina::drivers
