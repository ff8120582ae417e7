#include "spade/app/http_download.h"

#include <netdb.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/types.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

namespace fs = std::filesystem;

// A transfer problem worth another attempt (refused or cut connection, timeout), as opposed to a final answer.
struct TransientError : Error {
  using Error::Error;
};

class Socket {
 public:
  Socket(const HttpUrl& url, double timeout_s) {
    addrinfo hints{};
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    addrinfo* found = nullptr;
    const int rc = getaddrinfo(url.host.c_str(), std::to_string(url.port).c_str(), &hints, &found);
    if (rc != 0) throw TransientError(StrCat("cannot resolve host ", url.host, ": ", gai_strerror(rc)));
    std::string last_error = "no address";
    for (addrinfo* a = found; a; a = a->ai_next) {
      fd_ = ::socket(a->ai_family, a->ai_socktype, a->ai_protocol);
      if (fd_ < 0) continue;
      timeval tv{};
      tv.tv_sec = static_cast<time_t>(timeout_s);
      tv.tv_usec = static_cast<suseconds_t>((timeout_s - static_cast<double>(tv.tv_sec)) * 1e6);
      setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
      setsockopt(fd_, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
      if (::connect(fd_, a->ai_addr, a->ai_addrlen) == 0) break;
      last_error = std::strerror(errno);
      ::close(fd_);
      fd_ = -1;
    }
    freeaddrinfo(found);
    if (fd_ < 0) throw TransientError(StrCat("cannot connect to ", url.host, ":", url.port, ": ", last_error));
  }
  ~Socket() {
    if (fd_ >= 0) ::close(fd_);
  }
  Socket(const Socket&) = delete;
  Socket& operator=(const Socket&) = delete;

  void SendAll(const std::string& data) {
    size_t sent = 0;
    while (sent < data.size()) {
      const ssize_t n = ::send(fd_, data.data() + sent, data.size() - sent, MSG_NOSIGNAL);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) throw TransientError(StrCat("send failed: ", std::strerror(errno)));
      sent += static_cast<size_t>(n);
    }
  }
  // Bytes received (0 = the peer closed the connection). Timeouts and resets are transient errors.
  size_t Receive(char* buffer, size_t capacity) {
    for (;;) {
      const ssize_t n = ::recv(fd_, buffer, capacity, 0);
      if (n >= 0) return static_cast<size_t>(n);
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) throw TransientError("receive timed out");
      throw TransientError(StrCat("receive failed: ", std::strerror(errno)));
    }
  }

 private:
  int fd_ = -1;
};

struct Response {
  int status = 0;
  std::string reason;
  std::map<std::string, std::string> headers;  // lower-case names
  std::string body_start;                      // body bytes received with the headers
  std::string Header(const std::string& name) const {
    const auto it = headers.find(name);
    return it == headers.end() ? "" : it->second;
  }
};

Response ReadResponseHead(Socket& socket, const std::string& url) {
  std::string data;
  char buffer[8192];
  size_t end = std::string::npos;
  while ((end = data.find("\r\n\r\n")) == std::string::npos) {
    SPADE_CHECK(data.size() < (1 << 20), url, ": response headers longer than 1 MiB");
    const size_t n = socket.Receive(buffer, sizeof buffer);
    if (n == 0) throw TransientError("connection closed before the response headers");
    data.append(buffer, n);
  }
  Response r;
  r.body_start = data.substr(end + 4);
  const std::vector<std::string> lines = Split(data.substr(0, end), '\n');
  const std::vector<std::string> status = SplitWhitespace(Trim(lines.at(0)));
  SPADE_CHECK(status.size() >= 2 && StartsWith(status[0], "HTTP/1."), url, ": not an HTTP/1.x response: '",
              Trim(lines[0]), "'");
  r.status = static_cast<int>(ParseInt(status[1], url + " status code"));
  for (size_t i = 2; i < status.size(); ++i) r.reason += (i > 2 ? " " : "") + status[i];
  for (size_t i = 1; i < lines.size(); ++i) {
    const std::string line = Trim(lines[i]);
    const size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    r.headers[ToLower(Trim(line.substr(0, colon)))] = Trim(line.substr(colon + 1));
  }
  return r;
}

// "bytes A-B/T" → A and T (T = -1 for '*'); "bytes */T" → A = -1.
void ParseContentRange(const std::string& value, const std::string& url, std::int64_t* first, std::int64_t* total) {
  const std::string v = Trim(value);
  SPADE_CHECK(StartsWith(v, "bytes "), url, ": unsupported Content-Range '", value, "'");
  const std::string spec = Trim(v.substr(6));
  const size_t slash = spec.find('/');
  SPADE_CHECK(slash != std::string::npos, url, ": malformed Content-Range '", value, "'");
  const std::string range = spec.substr(0, slash), t = spec.substr(slash + 1);
  *total = t == "*" ? -1 : ParseInt(t, url + " Content-Range total");
  if (range == "*") {
    *first = -1;
  } else {
    const size_t dash = range.find('-');
    SPADE_CHECK(dash != std::string::npos, url, ": malformed Content-Range '", value, "'");
    *first = ParseInt(range.substr(0, dash), url + " Content-Range start");
  }
}

std::int64_t FileSizeOr0(const std::string& path) {
  std::error_code ec;
  const auto n = fs::file_size(path, ec);
  return ec ? 0 : static_cast<std::int64_t>(n);
}

std::string ResolveLocation(const HttpUrl& base, const std::string& location) {
  if (StartsWith(ToLower(location), "http://") || StartsWith(ToLower(location), "https://")) return location;
  HttpUrl u = base;
  if (StartsWith(location, "/")) {
    u.target = location;
  } else {
    const size_t slash = base.target.rfind('/');
    u.target = base.target.substr(0, slash + 1) + location;
  }
  return u.ToString();
}

enum class AttemptResult { kComplete, kCut };

}  // namespace

HttpUrl HttpUrl::Parse(const std::string& url) {
  const std::string lower = ToLower(url);
  if (StartsWith(lower, "https://"))
    SPADE_THROW(url, ": https is not supported by this build's downloader (plain HTTP only, no TLS library); "
                     "download it with curl instead: curl -L -C - -o <models>/<file>.part '",
                url, "' && mv <models>/<file>.part <models>/<file>, then check it with `spade models verify <file>`");
  SPADE_CHECK(StartsWith(lower, "http://"), url, ": not an http:// URL");
  const std::string rest = url.substr(7);
  const size_t slash = rest.find('/');
  const std::string authority = rest.substr(0, slash);
  HttpUrl u;
  u.target = slash == std::string::npos ? "/" : rest.substr(slash);
  const size_t colon = authority.rfind(':');
  if (colon != std::string::npos && authority.find(']') == std::string::npos) {
    u.host = authority.substr(0, colon);
    const long long port = ParseInt(authority.substr(colon + 1), url + " port");
    SPADE_CHECK(port > 0 && port < 65536, url, ": port ", port, " out of range");
    u.port = static_cast<int>(port);
  } else {
    u.host = authority;
  }
  SPADE_CHECK(!u.host.empty(), url, ": no host");
  return u;
}

std::string HttpUrl::ToString() const { return StrCat("http://", host, ":", port, target); }

void DownloadOptions::Check() const {
  SPADE_CHECK(max_attempts >= 1, "DownloadOptions.max_attempts must be >= 1, got ", max_attempts);
  SPADE_CHECK(timeout_s > 0, "DownloadOptions.timeout_s must be > 0, got ", timeout_s);
  SPADE_CHECK(retry_delay_s >= 0, "DownloadOptions.retry_delay_s must be >= 0, got ", retry_delay_s);
  SPADE_CHECK(max_redirects >= 0, "DownloadOptions.max_redirects must be >= 0, got ", max_redirects);
  SPADE_CHECK(expected_bytes >= 0, "DownloadOptions.expected_bytes must be >= 0, got ", expected_bytes);
}

DownloadReport DownloadFile(const std::string& url, const std::string& dest, const DownloadOptions& options,
                            const std::function<void(const std::string& part_path)>& verify) {
  options.Check();
  HttpUrl::Parse(url);  // reject bad URLs before touching files
  SPADE_CHECK(!dest.empty(), "DownloadFile: empty destination");
  const fs::path parent = fs::path(dest).parent_path();
  if (!parent.empty()) CreateDirectories(parent.string());
  const std::string part = dest + ".part";
  DownloadReport report;
  report.path = dest;
  report.resumed_from = FileSizeOr0(part);
  std::string last_error;
  bool complete = false;
  for (int attempt = 1; attempt <= options.max_attempts && !complete; ++attempt) {
    if (attempt > 1 && options.retry_delay_s > 0)
      std::this_thread::sleep_for(std::chrono::duration<double>(options.retry_delay_s * (attempt - 1)));
    std::string current = url;
    try {
      for (int hop = 0;; ++hop) {
        const HttpUrl u = HttpUrl::Parse(current);
        const std::int64_t have = FileSizeOr0(part);
        Socket socket(u, options.timeout_s);
        std::string request = StrCat("GET ", u.target, " HTTP/1.1\r\nHost: ", u.host,
                                     u.port == 80 ? "" : ":" + std::to_string(u.port), "\r\nUser-Agent: ",
                                     options.user_agent, "\r\nAccept: */*\r\nConnection: close\r\n");
        if (have > 0) request += StrCat("Range: bytes=", have, "-\r\n");
        socket.SendAll(request + "\r\n");
        Response r = ReadResponseHead(socket, current);
        if (r.status == 301 || r.status == 302 || r.status == 303 || r.status == 307 || r.status == 308) {
          const std::string location = r.Header("location");
          SPADE_CHECK(!location.empty(), current, ": HTTP ", r.status, " without a Location header");
          SPADE_CHECK(hop < options.max_redirects, url, ": more than ", options.max_redirects, " redirects");
          current = ResolveLocation(u, location);
          continue;
        }
        ++report.attempts;
        report.final_url = current;
        std::int64_t offset = have, total = -1;
        if (r.status == 416) {
          std::int64_t first = 0;
          if (!r.Header("content-range").empty()) ParseContentRange(r.Header("content-range"), current, &first, &total);
          if (total >= 0 && total == have) {
            complete = true;
            break;
          }
          fs::remove(part);  // the part file is longer than the remote file, or the server lost track: restart
          throw TransientError(StrCat("HTTP 416 for a ", have, "-byte part file; starting again"));
        }
        if (r.status == 200) {
          offset = 0;  // full body: a server that ignores Range starts from the first byte
          if (!r.Header("content-length").empty()) total = ParseInt(r.Header("content-length"), current + " length");
        } else if (r.status == 206) {
          std::int64_t first = 0;
          ParseContentRange(r.Header("content-range"), current, &first, &total);
          if (first != have) {
            fs::remove(part);
            throw TransientError(StrCat("server resumed at byte ", first, " instead of ", have, "; starting again"));
          }
        } else {
          SPADE_THROW(current, ": HTTP ", r.status, " ", r.reason,
                      r.status == 404 ? " (wrong URL? check it in a browser)" : "");
        }
        SPADE_CHECK(ToLower(r.Header("transfer-encoding")).find("chunked") == std::string::npos, current,
                    ": the server sent a chunked response, which this downloader does not support");
        std::ofstream out(part, offset == 0 ? std::ios::binary | std::ios::trunc
                                            : std::ios::binary | std::ios::app);
        SPADE_CHECK(out.good(), part, ": cannot write (", std::strerror(errno), ")");
        std::int64_t done = offset;
        const auto write = [&](const char* data, size_t n) {
          out.write(data, static_cast<std::streamsize>(n));
          SPADE_CHECK(out.good(), part, ": write failed (disk full?)");
          done += static_cast<std::int64_t>(n);
          if (options.on_progress) options.on_progress(done, total);
        };
        if (!r.body_start.empty()) write(r.body_start.data(), r.body_start.size());
        char buffer[1 << 16];
        AttemptResult result = AttemptResult::kCut;
        for (;;) {
          if (total >= 0 && done >= total) {
            result = AttemptResult::kComplete;
            break;
          }
          size_t n = 0;
          try {
            n = socket.Receive(buffer, sizeof buffer);
          } catch (const TransientError&) {
            out.flush();
            throw;
          }
          if (n == 0) {
            result = total < 0 ? AttemptResult::kComplete : AttemptResult::kCut;
            break;
          }
          write(buffer, n);
        }
        out.close();
        SPADE_CHECK(total < 0 || done <= total, current, ": received ", done, " bytes, more than the announced ",
                    total);
        if (result == AttemptResult::kCut)
          throw TransientError(StrCat("connection closed after ", done, " of ", total, " bytes"));
        complete = true;
        break;
      }
    } catch (const TransientError& e) {
      last_error = e.what();
    }
  }
  if (!complete)
    SPADE_THROW(url, ": download incomplete after ", options.max_attempts, " attempts (", last_error, "); ",
                FileSizeOr0(part), " bytes kept in ", part, ": run the same command again to resume");
  report.bytes = FileSizeOr0(part);
  if (options.expected_bytes > 0 && report.bytes != options.expected_bytes) {
    fs::remove(part);
    SPADE_THROW(url, ": downloaded ", report.bytes, " bytes, expected ", options.expected_bytes,
                "; the part file was deleted (wrong URL or a changed file?)");
  }
  if (verify) {
    try {
      verify(part);
    } catch (const std::exception& e) {
      std::error_code ec;
      fs::remove(part, ec);
      SPADE_THROW(e.what(), " (the downloaded file failed the check and was deleted: ", part, ")");
    }
  }
  std::error_code ec;
  fs::rename(part, dest, ec);
  SPADE_CHECK(!ec, "cannot rename ", part, " to ", dest, ": ", ec.message());
  return report;
}

}  // namespace spade
