// Levelled logging for the command-line programs (the library itself returns results instead of printing).
#pragma once

#include <string>

#include "spade/util/check.h"

namespace spade {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3 };

void SetLogLevel(LogLevel level);
LogLevel GetLogLevel();
// Parses "debug", "info", "warning", "error".
LogLevel ParseLogLevel(const std::string& name);
void LogMessage(LogLevel level, const std::string& message);

template <typename... Args>
void LogInfo(Args&&... args) {
  if (GetLogLevel() <= LogLevel::kInfo) LogMessage(LogLevel::kInfo, StrCat(std::forward<Args>(args)...));
}
template <typename... Args>
void LogWarning(Args&&... args) {
  if (GetLogLevel() <= LogLevel::kWarning) LogMessage(LogLevel::kWarning, StrCat(std::forward<Args>(args)...));
}
template <typename... Args>
void LogDebug(Args&&... args) {
  if (GetLogLevel() <= LogLevel::kDebug) LogMessage(LogLevel::kDebug, StrCat(std::forward<Args>(args)...));
}
template <typename... Args>
void LogError(Args&&... args) {
  LogMessage(LogLevel::kError, StrCat(std::forward<Args>(args)...));
}

}  // namespace spade
