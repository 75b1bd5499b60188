// Status and StatusOr<T>: the error values every library function returns.
//
// A Status is a code plus a one-line message that names the file, key or field at fault
// ("cache/data.mdb: key 'layout/…/000012': checksum mismatch"). Library code never exits or
// throws on bad input; it returns a Status and lets cmd/ decide. Thread-safety: value types,
// safe to copy and move between threads.
#pragma once

#include <cassert>
#include <optional>
#include <string>
#include <string_view>
#include <utility>

namespace hs {

enum class StatusCode {
  kOk = 0,
  kInvalidArgument = 1,     // bad input: a config value, a flag, a malformed file
  kNotFound = 2,            // a key, file or variable that is not there
  kCorruption = 3,          // stored bytes that fail their checksum, schema or length
  kIOError = 4,             // the operating system refused a read or write
  kFailedPrecondition = 5,  // the world is not in the state the call needs (store full, locked)
  kInternal = 6,            // a bug or an unexpected library error
  // The step needs what only a later step provides: in a shard (--shard I/N), a step that
  // learns from every frame waits for the merge. Not a failure of the shard's own work.
  kUnavailable = 7,
};

std::string_view StatusCodeName(StatusCode code);

class [[nodiscard]] Status {
 public:
  Status() = default;
  Status(StatusCode code, std::string message) : code_(code), message_(std::move(message)) {}

  static Status OK() { return Status(); }
  static Status InvalidArgument(std::string m) { return {StatusCode::kInvalidArgument, std::move(m)}; }
  static Status NotFound(std::string m) { return {StatusCode::kNotFound, std::move(m)}; }
  static Status Corruption(std::string m) { return {StatusCode::kCorruption, std::move(m)}; }
  static Status IOError(std::string m) { return {StatusCode::kIOError, std::move(m)}; }
  static Status FailedPrecondition(std::string m) {
    return {StatusCode::kFailedPrecondition, std::move(m)};
  }
  static Status Internal(std::string m) { return {StatusCode::kInternal, std::move(m)}; }
  static Status Unavailable(std::string m) { return {StatusCode::kUnavailable, std::move(m)}; }

  bool ok() const { return code_ == StatusCode::kOk; }
  StatusCode code() const { return code_; }
  const std::string& message() const { return message_; }

  bool IsNotFound() const { return code_ == StatusCode::kNotFound; }
  bool IsCorruption() const { return code_ == StatusCode::kCorruption; }
  bool IsInvalidArgument() const { return code_ == StatusCode::kInvalidArgument; }
  bool IsUnavailable() const { return code_ == StatusCode::kUnavailable; }

  // "Corruption: cache: key 'x': checksum mismatch", or "OK".
  std::string ToString() const;

  // The same status with "context: " put before its message (no-op on OK).
  Status WithContext(std::string_view context) const;

 private:
  StatusCode code_ = StatusCode::kOk;
  std::string message_;
};

// Holds either a value or a non-OK Status.
template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(Status status) : status_(std::move(status)) {  // NOLINT: implicit by design
    assert(!status_.ok() && "StatusOr constructed from an OK status without a value");
    if (status_.ok()) status_ = Status::Internal("StatusOr constructed from OK without a value");
  }
  StatusOr(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }

  T& value() & {
    assert(ok());
    return *value_;
  }
  const T& value() const& {
    assert(ok());
    return *value_;
  }
  T&& value() && {
    assert(ok());
    return std::move(*value_);
  }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

 private:
  Status status_;
  std::optional<T> value_;
};

}  // namespace hs

#define HS_CONCAT_INNER_(a, b) a##b
#define HS_CONCAT_(a, b) HS_CONCAT_INNER_(a, b)

// Returns from the current function when `expr` yields a non-OK Status.
#define HS_RETURN_IF_ERROR(expr)              \
  do {                                        \
    ::hs::Status hs_status_ = (expr);         \
    if (!hs_status_.ok()) return hs_status_;  \
  } while (0)

// `HS_ASSIGN_OR_RETURN(auto x, F());` declares x from a StatusOr or returns its error.
#define HS_ASSIGN_OR_RETURN(lhs, expr) \
  HS_ASSIGN_OR_RETURN_IMPL_(HS_CONCAT_(hs_statusor_, __LINE__), lhs, expr)
#define HS_ASSIGN_OR_RETURN_IMPL_(tmp, lhs, expr) \
  auto tmp = (expr);                              \
  if (!tmp.ok()) return tmp.status();             \
  lhs = std::move(tmp).value()
