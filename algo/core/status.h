// Status and Result: errors as values, never exceptions, never heap.
// A Status carries a code and a one-line message in a fixed buffer so that
// reporting an error on the scan path allocates nothing.
#pragma once

#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <optional>
#include <utility>

namespace seamhead {

enum class Code {
  kOk = 0,
  kInvalidArgument,     // the caller gave something malformed (file, key, size)
  kNotFound,            // a file or key does not exist
  kOutOfRange,          // a value outside its documented range
  kFailedPrecondition,  // called in the wrong state (not configured, not started)
  kUnavailable,         // device not there / not answering
  kDeadlineExceeded,    // a frame or reply did not arrive in time
  kResourceExhausted,   // a fixed capacity is too small for the request
  kDataLoss,            // a frame or file arrived damaged
  kInternal,            // a bug: an invariant did not hold
  kCancelled,           // stopped on request (abort, shutdown)
};

const char* CodeName(Code code);

class [[nodiscard]] Status {
 public:
  static constexpr int kMaxMessage = 200;

  constexpr Status() = default;
  static Status Ok() { return Status(); }
  // printf-style message; truncated to kMaxMessage-1 characters.
  static Status Error(Code code, const char* fmt, ...) __attribute__((format(printf, 2, 3)));

  bool ok() const { return code_ == Code::kOk; }
  Code code() const { return code_; }
  const char* message() const { return message_; }

  // Prefixes context ("file.yaml: ") to the message, keeping the code.
  Status WithContext(const char* fmt, ...) const __attribute__((format(printf, 2, 3)));

 private:
  Code code_ = Code::kOk;
  char message_[kMaxMessage] = {};
};

namespace internal {
// Prints "seamhead: fatal: value of an error Result: <message>" and aborts.
[[noreturn]] void ValueOfError(const Status& status);
}  // namespace internal

template <typename T>
class [[nodiscard]] Result {
 public:
  Result(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design
  Result(Status status) : status_(status) {}     // NOLINT: implicit by design

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }
  // Reading the value of an error is a bug in the caller: it is checked and
  // ends the process with the error's message, never undefined behaviour.
  T& value() & { return Checked(); }
  const T& value() const& { return Checked(); }
  T&& value() && { return std::move(Checked()); }
  T* operator->() { return &Checked(); }
  const T* operator->() const { return &Checked(); }
  T& operator*() { return Checked(); }
  const T& operator*() const { return Checked(); }

 private:
  T& Checked() {
    if (!value_) internal::ValueOfError(status_);
    return *value_;
  }
  const T& Checked() const {
    if (!value_) internal::ValueOfError(status_);
    return *value_;
  }

  Status status_;
  std::optional<T> value_;
};

}  // namespace seamhead

#define SH_CONCAT_INNER(a, b) a##b
#define SH_CONCAT(a, b) SH_CONCAT_INNER(a, b)

// Returns the Status from the enclosing function if `expr` is not ok.
#define SH_TRY(expr)                         \
  do {                                       \
    ::seamhead::Status sh_status_ = (expr);  \
    if (!sh_status_.ok()) return sh_status_; \
  } while (0)

// Declares `lhs` from a Result expression, or returns its Status.
#define SH_ASSIGN_OR_RETURN(lhs, expr) SH_ASSIGN_OR_RETURN_IMPL(SH_CONCAT(sh_result_, __LINE__), lhs, expr)
#define SH_ASSIGN_OR_RETURN_IMPL(tmp, lhs, expr) \
  auto tmp = (expr);                             \
  if (!tmp.ok()) return tmp.status();            \
  lhs = std::move(tmp).value()
