// The only file that includes c10d (SPADE_HAVE_C10D_GLOO and USE_C10D_GLOO come from train/CMakeLists.txt when
// the Gloo headers are installed).
#include "spade/train/distributed.h"

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "spade/util/check.h"
#include "spade/util/string_util.h"

#ifdef SPADE_HAVE_C10D_GLOO
#include <torch/csrc/distributed/c10d/PrefixStore.hpp>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#endif

extern char** environ;

namespace spade {

void DistributedOptions::Check() const {
  SPADE_CHECK(world_size >= 1, "DistributedOptions.world_size (WORLD_SIZE) must be >= 1, got ", world_size);
  SPADE_CHECK(rank >= 0 && rank < world_size, "DistributedOptions.rank (RANK) must be in [0, ", world_size,
              "), got ", rank);
  SPADE_CHECK(!master_addr.empty(), "DistributedOptions.master_addr (MASTER_ADDR) must not be empty");
  SPADE_CHECK(master_port >= 1 && master_port <= 65535, "DistributedOptions.master_port (MASTER_PORT) must be in ",
              "1 .. 65535, got ", master_port);
  SPADE_CHECK(timeout_s > 0, "DistributedOptions.timeout_s must be > 0, got ", timeout_s);
  SPADE_CHECK(backend == "auto" || backend == "gloo" || backend == "nccl",
              "DistributedOptions.backend must be auto, gloo or nccl, got '", backend, "'");
}

std::map<std::string, std::string> CurrentEnvironment() {
  std::map<std::string, std::string> env;
  for (char** e = environ; e && *e; ++e) {
    const char* eq = std::strchr(*e, '=');
    if (eq) env[std::string(static_cast<const char*>(*e), eq)] = eq + 1;
  }
  return env;
}

namespace {

bool Lookup(const std::map<std::string, std::string>& env, const char* name, std::string* value) {
  auto it = env.find(name);
  if (it == env.end() || it->second.empty()) return false;
  *value = it->second;
  return true;
}

template <typename T>
void ReadNumber(const std::map<std::string, std::string>& env, const char* name, T* out) {
  std::string v;
  if (!Lookup(env, name, &v)) return;
  char* end = nullptr;
  errno = 0;
  const double d = std::strtod(v.c_str(), &end);
  SPADE_CHECK(end && *end == '\0' && errno == 0, "environment variable ", name, "='", v, "' is not a number");
  *out = static_cast<T>(d);
}

}  // namespace

DistributedOptions DistributedOptionsFromEnvironment(const std::map<std::string, std::string>& env) {
  DistributedOptions o;
  // Slurm's srun sets SLURM_NTASKS / SLURM_PROCID; torchrun-style variables win when both are present.
  ReadNumber(env, "SLURM_NTASKS", &o.world_size);
  ReadNumber(env, "SLURM_PROCID", &o.rank);
  ReadNumber(env, "WORLD_SIZE", &o.world_size);
  ReadNumber(env, "RANK", &o.rank);
  Lookup(env, "MASTER_ADDR", &o.master_addr);
  ReadNumber(env, "MASTER_PORT", &o.master_port);
  ReadNumber(env, "SPADE_DIST_TIMEOUT", &o.timeout_s);
  Lookup(env, "GLOO_SOCKET_IFNAME", &o.interface);
  return o;
}

void ParseMasterAddress(const std::string& text, DistributedOptions* options) {
  const size_t colon = text.rfind(':');
  SPADE_CHECK(colon != std::string::npos && colon > 0 && colon + 1 < text.size(), "--master '", text,
              "' must be ADDR:PORT, e.g. 127.0.0.1:29500");
  std::string addr = text.substr(0, colon);
  if (addr.size() >= 2 && addr.front() == '[' && addr.back() == ']') addr = addr.substr(1, addr.size() - 2);
  char* end = nullptr;
  const long port = std::strtol(text.c_str() + colon + 1, &end, 10);
  SPADE_CHECK(end && *end == '\0' && port >= 1 && port <= 65535, "--master '", text, "': the port must be 1 .. 65535");
  options->master_addr = addr;
  options->master_port = static_cast<int>(port);
}

std::string ConfigFingerprint(const std::string& text) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : text) h = (h ^ c) * 0x100000001b3ull;
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

#ifdef SPADE_HAVE_C10D_GLOO

bool DistributedBackendAvailable(const std::string& backend) { return backend == "gloo" || backend == "auto"; }

namespace {

// c10d's messages carry a C++ backtrace after the first line.
std::string FirstLine(const std::string& s) { return s.substr(0, s.find('\n')); }

class GlooCommunicator : public Communicator {
 public:
  GlooCommunicator(const DistributedOptions& o, c10::intrusive_ptr<c10d::Store> store,
                   c10::intrusive_ptr<c10d::ProcessGroupGloo> pg)
      : options_(o), store_(std::move(store)), pg_(std::move(pg)) {}
  int rank() const override { return options_.rank; }
  int world_size() const override { return options_.world_size; }
  void AllReduceSum(std::vector<at::Tensor>& tensors) override {
    Guard("all-reduce", [&] {
      c10d::AllreduceOptions o;
      o.reduceOp = c10d::ReduceOp::SUM;
      pg_->allreduce(tensors, o)->wait();
    });
  }
  void Broadcast(std::vector<at::Tensor>& tensors, int root) override {
    Guard("broadcast", [&] {
      c10d::BroadcastOptions o;
      o.rootRank = root;
      pg_->broadcast(tensors, o)->wait();
    });
  }
  void Barrier() override {
    Guard("barrier", [&] { pg_->barrier()->wait(); });
  }
  std::string Describe() const override {
    return StrCat("rank ", options_.rank, " of ", options_.world_size, " (gloo, store ", options_.master_addr, ":",
                  options_.master_port, ", timeout ", options_.timeout_s, " s)");
  }

 private:
  template <typename F>
  void Guard(const char* op, F&& f) {
    try {
      f();
    } catch (const std::exception& e) {
      SPADE_THROW("rank ", options_.rank, " of ", options_.world_size, ": ", op, " failed; another rank died, ",
                  "or did not reach it within the ", options_.timeout_s, " s timeout: ", FirstLine(e.what()));
    }
  }
  DistributedOptions options_;
  c10::intrusive_ptr<c10d::Store> store_;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg_;
};

bool IsLoopback(const std::string& addr) {
  return addr == "localhost" || addr == "::1" || addr.rfind("127.", 0) == 0;
}

}  // namespace

std::shared_ptr<Communicator> ConnectProcessGroup(const DistributedOptions& o, const std::string& config_text) {
  o.Check();
  SPADE_CHECK(o.backend != "nccl", "backend nccl: this LibTorch build has no NCCL and the trainer runs on the CPU; ",
              "use --backend gloo");
  const auto timeout = std::chrono::milliseconds(static_cast<std::int64_t>(o.timeout_s * 1000));
  const std::string where = StrCat(o.master_addr, ":", o.master_port);
  c10::intrusive_ptr<c10d::Store> tcp;
  try {
    c10d::TCPStoreOptions so;
    so.port = static_cast<std::uint16_t>(o.master_port);
    so.isServer = o.rank == 0;
    so.numWorkers = static_cast<std::size_t>(o.world_size);
    so.waitWorkers = true;
    so.timeout = timeout;
    tcp = c10::make_intrusive<c10d::TCPStore>(o.master_addr, so);
  } catch (const std::exception& e) {
    if (o.rank == 0)
      SPADE_THROW("rank 0: the rendezvous store at ", where, " failed (cannot listen there, or not all ",
                  o.world_size, " ranks connected within ", o.timeout_s, " s): ", FirstLine(e.what()));
    SPADE_THROW("rank ", o.rank, ": cannot reach the rendezvous store at ", where, " within ", o.timeout_s,
                " s (is rank 0 running there, and are MASTER_ADDR / MASTER_PORT right?): ", FirstLine(e.what()));
  }
  auto store = c10::make_intrusive<c10d::PrefixStore>("spade", tcp);
  // The same configuration everywhere (world size included).
  const std::string mine = ConfigFingerprint(StrCat("world_size=", o.world_size, "\n", config_text));
  std::vector<std::string> prints;
  try {
    store->set(StrCat("config/", o.rank), std::vector<std::uint8_t>(mine.begin(), mine.end()));
    for (int r = 0; r < o.world_size; ++r) {
      const std::vector<std::uint8_t> v = store->get(StrCat("config/", r));
      prints.emplace_back(v.begin(), v.end());
    }
  } catch (const std::exception& e) {
    SPADE_THROW("rank ", o.rank, ": the configuration exchange through ", where, " failed within ", o.timeout_s,
                " s (a rank died?): ", FirstLine(e.what()));
  }
  std::string differ;
  for (int r = 1; r < o.world_size; ++r)
    if (prints[static_cast<size_t>(r)] != prints[0]) differ += StrCat(differ.empty() ? "" : ", ", r);
  SPADE_CHECK(differ.empty(), "rank ", o.rank, ": configuration mismatch: rank(s) ", differ,
              " train with another configuration or world size than rank 0 (fingerprints ", mine, " here, ",
              prints[0], " on rank 0); every rank needs the same config (out_dir, num_workers, prefetch_batches ",
              "and num_threads may differ)");
  try {
    auto gloo = c10d::ProcessGroupGloo::Options::create();
    gloo->timeout = timeout;
    if (!o.interface.empty())
      gloo->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(o.interface));
    else if (IsLoopback(o.master_addr))
      gloo->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    else
      gloo->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    auto pg = c10::make_intrusive<c10d::ProcessGroupGloo>(c10::make_intrusive<c10d::PrefixStore>("gloo", tcp),
                                                          o.rank, o.world_size, gloo);
    return std::make_shared<GlooCommunicator>(o, tcp, pg);
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    SPADE_THROW("rank ", o.rank, ": cannot set up the Gloo process group (store ", where, ", timeout ", o.timeout_s,
                " s; on several machines set GLOO_SOCKET_IFNAME): ", FirstLine(e.what()));
  }
}

#else  // no Gloo headers at build time

bool DistributedBackendAvailable(const std::string&) { return false; }

std::shared_ptr<Communicator> ConnectProcessGroup(const DistributedOptions& o, const std::string&) {
  o.Check();
  SPADE_THROW("this build has no c10d process groups (the Gloo headers, Debian package libgloo-dev, were missing ",
              "when it was configured): cannot train with world size ", o.world_size);
}

#endif

}  // namespace spade
