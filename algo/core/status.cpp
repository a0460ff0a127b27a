#include "algo/core/status.h"

#include <cstdlib>

namespace seamhead {

const char* CodeName(Code code) {
  switch (code) {
    case Code::kOk:
      return "ok";
    case Code::kInvalidArgument:
      return "invalid argument";
    case Code::kNotFound:
      return "not found";
    case Code::kOutOfRange:
      return "out of range";
    case Code::kFailedPrecondition:
      return "failed precondition";
    case Code::kUnavailable:
      return "unavailable";
    case Code::kDeadlineExceeded:
      return "deadline exceeded";
    case Code::kResourceExhausted:
      return "resource exhausted";
    case Code::kDataLoss:
      return "data loss";
    case Code::kInternal:
      return "internal";
    case Code::kCancelled:
      return "cancelled";
  }
  return "unknown";
}

Status Status::Error(Code code, const char* fmt, ...) {
  Status s;
  s.code_ = code;
  va_list args;
  va_start(args, fmt);
  std::vsnprintf(s.message_, kMaxMessage, fmt, args);
  va_end(args);
  return s;
}

Status Status::WithContext(const char* fmt, ...) const {
  if (ok()) return *this;
  Status s;
  s.code_ = code_;
  va_list args;
  va_start(args, fmt);
  int n = std::vsnprintf(s.message_, kMaxMessage, fmt, args);
  va_end(args);
  if (n < 0) n = 0;
  if (n < kMaxMessage - 1) std::snprintf(s.message_ + n, kMaxMessage - n, "%s", message_);
  return s;
}

namespace internal {
void ValueOfError(const Status& status) {
  std::fprintf(stderr, "seamhead: fatal: value of an error Result (%s): %s\n", CodeName(status.code()),
               status.message());
  std::abort();
}
}  // namespace internal

}  // namespace seamhead
