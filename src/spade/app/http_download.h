// Resumable, verified file downloads over HTTPS / HTTP through libcurl, for `spade models download`; and SHA-256.
//
// A download writes <dest>.part and renames it to <dest> only when it is complete and verified, so <dest> is
// either absent or whole. Transport (libcurl): TLS against the system CA store (plus DownloadOptions::ca_bundle),
// redirects followed (http/https only, at most max_redirects), the usual proxy variables (http_proxy, https_proxy,
// all_proxy, no_proxy), a connect timeout and a low-speed timeout. Resume: when <dest>.part holds N bytes the
// request carries "Range: bytes=N-"; the answer decides:
//   206 Partial Content, Content-Range "bytes N-M/T"  → append (another start: the part file is started again);
//   200 OK                                             → the server ignores ranges: truncate and start again;
//   416 Range Not Satisfiable, "bytes */T" with T == N → the part file is already complete.
// A transfer that ends before the announced length is a cut: the next attempt resumes from what arrived, up to
// max_attempts; after the last one the part file stays for a later run of the same command.
// Confirmation pages: a 200 text/html answer (a file is never HTML here) is read into memory, not into the part
// file; when it is a Google-Drive-style "can't scan this file for viruses" page, its form (action + hidden inputs,
// which carry the confirm token) or its confirm= link gives the URL to fetch next (max_confirm_pages).
// Without libcurl in the build (SPADE_HAVE_CURL unset) DownloadFile throws saying so; Sha256* always work.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <string>

namespace spade {

// SHA-256 (FIPS 180-4), incremental. Own implementation (no OpenSSL dependency); checked against the FIPS
// test vectors in http_download_test.cc.
class Sha256 {
 public:
  Sha256();
  void Update(const void* data, std::size_t size);
  // The digest as 64 lower-case hex digits. Ends the computation (call once).
  std::string HexDigest();

 private:
  void Block(const unsigned char* p);
  std::uint32_t h_[8];
  unsigned char buffer_[64];
  std::size_t buffered_ = 0;
  std::uint64_t length_ = 0;  // bytes hashed
};
std::string Sha256Hex(const std::string& bytes);
// SHA-256 of a file's contents; throws naming the file when it cannot be read.
std::string Sha256File(const std::string& path);

// Whether this build can download (libcurl found at configure time).
bool DownloadSupported();

struct DownloadOptions {
  int max_attempts = 3;                // transfers tried in total, each resuming where the last one stopped
  double connect_timeout_s = 30.0;     // TCP + TLS connect timeout, seconds
  double low_speed_time_s = 60.0;      // abort (then resume) after this long below low_speed_bytes_per_s, seconds
  long low_speed_bytes_per_s = 1000;   // see low_speed_time_s
  double retry_delay_s = 1.0;          // pause before attempt k+1 is k·retry_delay_s, seconds
  int max_redirects = 10;              // Location hops followed per transfer
  int max_confirm_pages = 2;           // HTML confirmation pages followed (Google Drive)
  std::string ca_bundle;               // PEM file of extra trusted certificates ("" = system store only)
  std::int64_t expected_bytes = 0;     // > 0: the complete file must have exactly this size, bytes
  std::string user_agent = "spade-models/0.1";
  // Called as file data arrives: (bytes in the part file, total bytes or -1 when unknown).
  std::function<void(std::int64_t done, std::int64_t total)> on_progress;
  // When set and true, the transfer stops (an "interrupted" error; the part file stays for a resume).
  const std::atomic<bool>* cancel = nullptr;
  // Throws naming the bad field (ca_bundle: a file that does not exist).
  void Check() const;
};

struct DownloadReport {
  std::string path;               // the completed file (dest)
  std::int64_t bytes = 0;         // its size
  std::int64_t resumed_from = 0;  // bytes already in <dest>.part when the call started (0 = fresh)
  int attempts = 0;               // transfers made (confirmation pages and redirects not counted)
  int confirm_pages = 0;          // HTML confirmation pages followed
  std::string final_url;          // the URL the file came from, after redirects
};

// Downloads url to dest as described above. verify (may be empty) is called with the complete part file's path
// before the rename; when it throws, the part file is deleted and the error is rethrown saying so, so that no
// file that failed verification is left (neither under dest nor as a part file to resume).
// Throws spade::Error naming the URL and the cause: name resolution, connection, TLS (untrusted certificate:
// with the --cacert hint), HTTP status, a cut after the last attempt, a write error (disk full), interruption,
// size mismatch. The part file stays where a later run can resume it (cuts, interruption, timeouts).
DownloadReport DownloadFile(const std::string& url, const std::string& dest, const DownloadOptions& options = {},
                            const std::function<void(const std::string& part_path)>& verify = {});

// The URL a Drive-style confirmation page leads to, or "" when `html` is not one: the form with id
// "download-form" (or any form with a hidden "confirm" input): its action plus its inputs as the query; else an
// href carrying "confirm=" (HTML entities decoded; relative links resolved against page_url).
std::string FindConfirmUrl(const std::string& html, const std::string& page_url);

// "1.5 MiB", "812 B", "2.00 GiB".
std::string FormatBytes(std::int64_t bytes);

// Byte progress for downloads: on a terminal one redrawn line "label [#####     ] 45.2 MiB / 99.1 MiB  12.3 MiB/s
// ETA 4 s"; otherwise a plain line at most every plain_interval_s seconds and one at Finish.
class ByteProgress {
 public:
  // start_bytes: bytes already there (a resume): said once, excluded from the rate.
  explicit ByteProgress(std::string label, std::int64_t start_bytes = 0, std::FILE* stream = stderr);
  // done: bytes so far; total: bytes in all, -1 = unknown.
  void Update(std::int64_t done, std::int64_t total);
  void Finish();
  std::string Render() const;  // the line that would be drawn now
  double plain_interval_s = 5.0;

 private:
  std::string label_;
  std::FILE* stream_;
  bool terminal_;
  bool started_ = false, finished_ = false;
  std::int64_t first_ = 0, done_ = 0, total_ = -1;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace spade
