// Resumable file downloads over plain HTTP/1.1 (POSIX sockets, no TLS), for `spade models download`.
//
// A download writes <dest>.part and renames it to <dest> only when it is complete and verified, so <dest> is
// either absent or whole. Resume: when <dest>.part exists with N bytes, the request carries "Range: bytes=N-";
// the server's answer decides:
//   206 Partial Content, Content-Range "bytes N-M/T"  → append (the start must be N, else start again);
//   200 OK                                             → the server ignores ranges: truncate and start again;
//   416 Range Not Satisfiable, "bytes */T" with T == N → the part file is already complete;
//   301/302/303/307/308                                → follow Location (http:// only) up to max_redirects.
// A connection that ends before the announced length (Content-Length, or T of Content-Range) is a cut: the next
// attempt resumes from what arrived, up to max_attempts connections. "Transfer-Encoding: chunked" is refused.
// https:// is not supported (this build links no TLS library): the error names the curl command that does the
// same resumable download (curl -L -C - -o <dest>.part URL), after which `spade models verify` checks the file.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

namespace spade {

struct HttpUrl {
  std::string host;        // name or address
  int port = 80;
  std::string target = "/";  // path and query, starting with '/'
  // Parses "http://host[:port][/path]". Throws naming the URL for another scheme (https: with the curl hint),
  // an empty host or a bad port.
  static HttpUrl Parse(const std::string& url);
  std::string ToString() const;  // "http://host:port/target"
};

struct DownloadOptions {
  int max_attempts = 5;          // connections tried in total (each resumes where the last one stopped)
  double timeout_s = 30.0;       // connect / send / receive timeout per socket operation, seconds
  double retry_delay_s = 1.0;    // pause before attempt k+1 is k·retry_delay_s, seconds
  int max_redirects = 5;         // Location hops followed per attempt
  std::int64_t expected_bytes = 0;  // > 0: the complete file must have exactly this size, bytes
  std::string user_agent = "spade-models/0.1";  // User-Agent header
  // Called as data arrives: (bytes in the part file, total bytes or -1 when unknown).
  std::function<void(std::int64_t done, std::int64_t total)> on_progress;
  // Throws naming the bad field.
  void Check() const;
};

struct DownloadReport {
  std::string path;                // the completed file (dest)
  std::int64_t bytes = 0;          // its size
  std::int64_t resumed_from = 0;   // bytes already in <dest>.part when the call started (0 = fresh)
  int attempts = 0;                // connections that transferred a response (redirects not counted)
  std::string final_url;           // after redirects
};

// Downloads url to dest as described above. verify (may be empty) is called with the complete part file's path
// before the rename; when it throws, the part file is deleted and the error is rethrown with a note saying so.
// Throws spade::Error naming the URL and the problem (refused connection, HTTP status, cut after the last
// attempt, size mismatch) and leaving <dest>.part for a later resume when the transfer was cut.
DownloadReport DownloadFile(const std::string& url, const std::string& dest, const DownloadOptions& options = {},
                            const std::function<void(const std::string& part_path)>& verify = {});

}  // namespace spade
