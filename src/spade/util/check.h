// Error type and check macros used across the library.
//
//   SPADE_CHECK(n >= 3, "need at least 3 sparse points, got ", n);
//
// throws spade::Error whose message is the concatenation of the arguments (streamed with operator<<).
// The library reports problems by throwing; the command layer catches and prints them.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace spade {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

template <typename... Args>
std::string StrCat(Args&&... args) {
  std::ostringstream out;
  (out << ... << std::forward<Args>(args));
  return out.str();
}

[[noreturn]] void ThrowError(const std::string& message);

}  // namespace spade

#define SPADE_CHECK(cond, ...)                               \
  do {                                                       \
    if (!(cond)) ::spade::ThrowError(::spade::StrCat(__VA_ARGS__)); \
  } while (0)

#define SPADE_THROW(...) ::spade::ThrowError(::spade::StrCat(__VA_ARGS__))
