#include "spade/util/error_message.h"

#include <cstdio>
#include <new>
#include <string_view>

#include "spade/util/string_util.h"

namespace spade {
namespace {

constexpr std::string_view kLibTorchBacktrace = "Exception raised from ";
constexpr std::string_view kLibTorchFrame = "frame #";
constexpr std::string_view kLibTorchOom = "you tried to allocate ";
constexpr std::string_view kEnforcePrefix = "[enforce fail at ";
// A message quoting its input (a path of megabytes, a file without line breaks) stays readable: the start and
// the end (the problem) are kept.
constexpr size_t kMaxErrorMessageChars = 2000;

std::string WhatOf(const std::exception& e) {
  const char* what = e.what();
  return what != nullptr && *what != '\0' ? std::string(what) : std::string("unknown error");
}

// Cuts LibTorch's backtrace ("\nException raised from f at file:line (most recent call first):\nframe #0 ...").
std::string WithoutBacktrace(std::string text) {
  for (const std::string_view marker : {kLibTorchBacktrace, kLibTorchFrame}) {
    const size_t at = text.find(marker);
    if (at != std::string::npos && (at == 0 || text[at - 1] == '\n')) text.resize(at);
  }
  return text;
}

// Newlines and tabs become "; ", runs of blanks one space, no leading/trailing blanks.
std::string FoldToOneLine(const std::string& text) {
  std::string out;
  bool pending_break = false;
  for (char c : text) {
    if (c == '\n' || c == '\r') {
      pending_break = !out.empty();
      continue;
    }
    if (c == '\t') c = ' ';
    if (pending_break) {
      while (!out.empty() && out.back() == ' ') out.pop_back();
      if (!out.empty() && out.back() != ';' && out.back() != ':' && out.back() != '.') out += ";";
      out += ' ';
      pending_break = false;
    }
    if (c == ' ' && (out.empty() || out.back() == ' ')) continue;
    out += c;
  }
  while (!out.empty() && (out.back() == ' ' || out.back() == ';')) out.pop_back();
  return out;
}

// "OpenCV(4.6.0) /path/resize.cpp:4052: error: (-215:Assertion failed) !ssize.empty() in function 'resize'".
std::string ShortenOpenCv(const std::string& text) {
  if (text.rfind("OpenCV(", 0) != 0) return text;
  const size_t error = text.find(": error: ");
  if (error == std::string::npos) return text;
  return "OpenCV: " + text.substr(error + 9);
}

// Whether `inner` (the text between brackets) is a source location "path/file.cc:598".
bool IsSourceLocation(std::string_view inner) {
  const size_t colon = inner.rfind(':');
  if (colon == std::string_view::npos || colon + 1 == inner.size() || inner.find(' ') != std::string_view::npos)
    return false;
  for (size_t i = colon + 1; i < inner.size(); ++i) {
    if (inner[i] < '0' || inner[i] > '9') return false;
  }
  const std::string_view file = inner.substr(0, colon);
  for (const std::string_view ext : {".cc", ".cpp", ".cxx", ".c", ".h", ".hpp", ".cu"}) {
    if (file.size() > ext.size() && file.substr(file.size() - ext.size()) == ext) return true;
  }
  return false;
}

// Drops bracketed source locations of the libraries' own code, as Gloo writes them ("[./gloo/transport/tcp/
// pair.cc:598] Connection closed by peer" → "Connection closed by peer").
std::string WithoutSourceLocations(std::string text) {
  for (size_t open = text.find('['); open != std::string::npos; open = text.find('[', open)) {
    const size_t close = text.find(']', open);
    if (close == std::string::npos) break;
    if (IsSourceLocation(std::string_view(text).substr(open + 1, close - open - 1))) {
      text.erase(open, close - open + 1 + (close + 1 < text.size() && text[close + 1] == ' ' ? 1 : 0));
    } else {
      open = close;
    }
  }
  return text;
}

std::string HumanBytes(double bytes) {
  const char* units[] = {"bytes", "KiB", "MiB", "GiB", "TiB"};
  int u = 0;
  while (bytes >= 1024.0 && u < 4) {
    bytes /= 1024.0;
    ++u;
  }
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, u == 0 ? "%.0f %s" : "%.1f %s", bytes, units[u]);
  return buffer;
}

// The byte count of LibTorch's "you tried to allocate N bytes", or -1.
long long AllocationBytes(const std::string& text) {
  const size_t at = text.find(kLibTorchOom);
  if (at == std::string::npos) return -1;
  long long n = 0;
  size_t i = at + kLibTorchOom.size();
  if (i >= text.size() || text[i] < '0' || text[i] > '9') return -1;
  for (; i < text.size() && text[i] >= '0' && text[i] <= '9'; ++i) n = n * 10 + (text[i] - '0');
  return n;
}

bool MentionsOutOfMemory(const std::string& text) {
  // OpenCV's cv::Error::StsNoMem reads "Insufficient memory" in 4.6 ("Insufficient Memory" in older releases).
  const std::string lower = ToLower(text);
  return lower.find("not enough memory") != std::string::npos ||
         lower.find("insufficient memory") != std::string::npos ||
         lower.find("cuda out of memory") != std::string::npos || text.find(kLibTorchOom) != std::string::npos;
}

}  // namespace

bool IsOutOfMemory(const std::exception& e) {
  if (dynamic_cast<const std::bad_alloc*>(&e) != nullptr) return true;
  return MentionsOutOfMemory(WithoutBacktrace(WhatOf(e)));
}

std::string OneLineErrorMessage(const std::exception& e, const std::string& what) {
  if (dynamic_cast<const std::bad_alloc*>(&e) != nullptr) {
    return "not enough memory for " + what + " (an allocation failed: " + WhatOf(e) + ")";
  }
  std::string text = WithoutBacktrace(WhatOf(e));
  if (MentionsOutOfMemory(text)) {
    const long long bytes = AllocationBytes(text);
    if (bytes >= 0) {
      return "not enough memory for " + what + " (" + std::to_string(bytes) + " bytes = " +
             HumanBytes(static_cast<double>(bytes)) + " requested)";
    }
    return "not enough memory for " + what + " (" + FoldToOneLine(ShortenOpenCv(text)) + ")";
  }
  if (text.rfind(kEnforcePrefix, 0) == 0) {  // "[enforce fail at file.cpp:75] message"
    const size_t close = text.find("] ");
    if (close != std::string::npos) text = text.substr(close + 2);
  }
  return AbbreviateMiddle(FoldToOneLine(WithoutSourceLocations(ShortenOpenCv(text))), kMaxErrorMessageChars);
}

std::string FullErrorMessage(const std::exception& e) { return WhatOf(e); }

}  // namespace spade
