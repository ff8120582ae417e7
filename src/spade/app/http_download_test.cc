#include "spade/app/http_download.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "spade/testing/testing.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

// A tiny HTTP/1.1 file server on 127.0.0.1 (ephemeral port) serving one byte string at /file, with faults to
// exercise the client: cut the first `cut_first` connections after `cut_after` body bytes, ignore Range
// headers, or redirect /old to /file. Records every request's Range header ("" when absent).
class TestServer {
 public:
  std::string body;
  int cut_first = 0;
  size_t cut_after = 0;
  bool ignore_range = false;

  TestServer() {
    fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    EXPECT_EQ(::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
    EXPECT_EQ(::listen(fd_, 8), 0);
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
  }
  ~TestServer() {
    stop_ = true;
    ::shutdown(fd_, SHUT_RDWR);
    ::close(fd_);
    if (thread_.joinable()) thread_.join();
  }
  void Start() {
    thread_ = std::thread([this] { Loop(); });
  }
  std::string Url(const std::string& path = "/file") const {
    return "http://127.0.0.1:" + std::to_string(port_) + path;
  }
  std::vector<std::string> ranges() {
    std::lock_guard<std::mutex> lock(mutex_);
    return ranges_;
  }

 private:
  void Loop() {
    for (int connection = 0; !stop_; ++connection) {
      const int c = ::accept(fd_, nullptr, nullptr);
      if (c < 0) return;
      std::string request;
      char buf[4096];
      while (request.find("\r\n\r\n") == std::string::npos) {
        const ssize_t n = ::recv(c, buf, sizeof buf, 0);
        if (n <= 0) break;
        request.append(buf, static_cast<size_t>(n));
      }
      std::string range, path;
      for (const std::string& raw : Split(request, '\n')) {
        const std::string line = Trim(raw);
        if (StartsWith(line, "GET ")) path = SplitWhitespace(line).at(1);
        if (StartsWith(ToLower(line), "range:")) range = Trim(line.substr(6));
      }
      std::string head, payload;
      if (path == "/old") {
        head = "HTTP/1.1 302 Found\r\nLocation: /file\r\nContent-Length: 0\r\n\r\n";
      } else if (path != "/file") {
        head = "HTTP/1.1 404 Not Found\r\nContent-Length: 0\r\n\r\n";
      } else {
        {
          std::lock_guard<std::mutex> lock(mutex_);
          ranges_.push_back(range);
        }
        size_t start = 0;
        if (!range.empty() && !ignore_range) start = std::stoul(range.substr(6));  // "bytes=N-"
        if (start >= body.size() && !range.empty() && !ignore_range) {
          head = "HTTP/1.1 416 Range Not Satisfiable\r\nContent-Range: bytes */" + std::to_string(body.size()) +
                 "\r\nContent-Length: 0\r\n\r\n";
        } else if (start > 0) {
          head = "HTTP/1.1 206 Partial Content\r\nContent-Range: bytes " + std::to_string(start) + "-" +
                 std::to_string(body.size() - 1) + "/" + std::to_string(body.size()) +
                 "\r\nContent-Length: " + std::to_string(body.size() - start) + "\r\n\r\n";
          payload = body.substr(start);
        } else {
          head = "HTTP/1.1 200 OK\r\nContent-Length: " + std::to_string(body.size()) + "\r\n\r\n";
          payload = body;
        }
        if (connection < cut_first) payload = payload.substr(0, std::min(payload.size(), cut_after));
      }
      const std::string all = head + payload;
      size_t sent = 0;
      while (sent < all.size()) {
        const ssize_t n = ::send(c, all.data() + sent, all.size() - sent, MSG_NOSIGNAL);
        if (n <= 0) break;
        sent += static_cast<size_t>(n);
      }
      ::close(c);
    }
  }

  int fd_ = -1;
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::mutex mutex_;
  std::vector<std::string> ranges_;
};

std::string Payload(size_t n) {
  std::string s(n, '\0');
  std::uint64_t x = 0x9E3779B97F4A7C15ull;
  for (size_t i = 0; i < n; ++i) {
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    s[i] = static_cast<char>(x & 0xff);
  }
  return s;
}

DownloadOptions FastOptions() {
  DownloadOptions o;
  o.retry_delay_s = 0;
  o.timeout_s = 5;
  return o;
}

TEST(HttpDownload, ResumesAfterACutWithARangeRequest) {
  TestServer server;
  server.body = Payload(300000);
  server.cut_first = 1;
  server.cut_after = 123457;
  server.Start();
  const std::string dest = testing::TempDir() + "/model.bin";
  const DownloadReport r = DownloadFile(server.Url(), dest, FastOptions());
  EXPECT_EQ(ReadFileToString(dest), server.body);
  EXPECT_FALSE(FileExists(dest + ".part"));
  EXPECT_EQ(r.bytes, 300000);
  EXPECT_EQ(r.attempts, 2);
  EXPECT_EQ(server.ranges(), (std::vector<std::string>{"", "bytes=123457-"}));
}

TEST(HttpDownload, CutWithoutRetriesKeepsThePartFileAndANewCallResumes) {
  TestServer server;
  server.body = Payload(200000);
  server.cut_first = 1;
  server.cut_after = 50000;
  server.Start();
  const std::string dest = testing::TempDir() + "/resume.bin";
  DownloadOptions o = FastOptions();
  o.max_attempts = 1;
  try {
    DownloadFile(server.Url(), dest, o);
    FAIL() << "expected the cut to fail the only attempt";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("again to resume"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(FileExists(dest));
  EXPECT_EQ(ReadFileToString(dest + ".part"), server.body.substr(0, 50000));
  const DownloadReport r = DownloadFile(server.Url(), dest, o);
  EXPECT_EQ(r.resumed_from, 50000);
  EXPECT_EQ(ReadFileToString(dest), server.body);
  EXPECT_EQ(server.ranges().back(), "bytes=50000-");
}

TEST(HttpDownload, ServerIgnoringRangesRestartsFromTheFirstByte) {
  TestServer server;
  server.body = Payload(70000);
  server.ignore_range = true;
  server.Start();
  const std::string dest = testing::TempDir() + "/norange.bin";
  WriteBytesAtomically(dest + ".part", std::string(1000, 'x'));  // a stale part the server cannot resume
  DownloadFile(server.Url(), dest, FastOptions());
  EXPECT_EQ(ReadFileToString(dest), server.body);
  EXPECT_EQ(server.ranges(), (std::vector<std::string>{"bytes=1000-"}));
}

TEST(HttpDownload, CompletePartFileIsRecognisedBy416) {
  TestServer server;
  server.body = Payload(5000);
  server.Start();
  const std::string dest = testing::TempDir() + "/done.bin";
  WriteBytesAtomically(dest + ".part", server.body);
  DownloadFile(server.Url(), dest, FastOptions());
  EXPECT_EQ(ReadFileToString(dest), server.body);
}

TEST(HttpDownload, FollowsRedirectsAndChecksSizeAndVerifier) {
  TestServer server;
  server.body = Payload(4096);
  server.Start();
  const std::string dir = testing::TempDir();
  const DownloadReport r = DownloadFile(server.Url("/old"), dir + "/a.bin", FastOptions());
  EXPECT_EQ(r.final_url, server.Url("/file"));
  EXPECT_EQ(ReadFileToString(dir + "/a.bin"), server.body);

  DownloadOptions wrong = FastOptions();
  wrong.expected_bytes = 4097;
  EXPECT_THROW(DownloadFile(server.Url(), dir + "/b.bin", wrong), Error);
  EXPECT_FALSE(FileExists(dir + "/b.bin"));
  EXPECT_FALSE(FileExists(dir + "/b.bin.part"));

  bool called = false;
  try {
    DownloadFile(server.Url(), dir + "/c.bin", FastOptions(), [&called](const std::string& part) {
      called = true;
      EXPECT_TRUE(EndsWith(part, "c.bin.part"));
      throw Error("not a checkpoint");
    });
    FAIL() << "expected the verifier's error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not a checkpoint"), std::string::npos);
  }
  EXPECT_TRUE(called);
  EXPECT_FALSE(FileExists(dir + "/c.bin"));
  EXPECT_FALSE(FileExists(dir + "/c.bin.part"));
}

TEST(HttpDownload, ErrorsNameTheProblem) {
  TestServer server;
  server.body = "x";
  server.Start();
  try {
    DownloadFile(server.Url("/missing"), testing::TempDir() + "/m.bin", FastOptions());
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("404"), std::string::npos) << e.what();
  }
  try {
    HttpUrl::Parse("https://huggingface.co/x.pth");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("curl -L -C -"), std::string::npos) << e.what();
  }
  EXPECT_THROW(HttpUrl::Parse("ftp://host/x"), Error);
  EXPECT_THROW(HttpUrl::Parse("http://:80/x"), Error);
  const HttpUrl u = HttpUrl::Parse("http://example.org:8080/a/b?c=1");
  EXPECT_EQ(u.host, "example.org");
  EXPECT_EQ(u.port, 8080);
  EXPECT_EQ(u.target, "/a/b?c=1");
  EXPECT_EQ(HttpUrl::Parse("http://h").target, "/");
  // A closed port: refused on every attempt.
  DownloadOptions o = FastOptions();
  o.max_attempts = 2;
  int closed_port = 0;
  {
    TestServer gone;
    closed_port = std::stoi(gone.Url().substr(17, gone.Url().find('/', 17) - 17));
  }
  EXPECT_THROW(DownloadFile("http://127.0.0.1:" + std::to_string(closed_port) + "/f", testing::TempDir() + "/z", o),
               Error);
}

}  // namespace
}  // namespace spade
