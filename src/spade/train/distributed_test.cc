// Data-parallel training on loopback: two processes (copies of this test binary started in worker mode) train a
// tiny configuration with Gloo; the result must equal one process with the same global batch.
#include "spade/train/distributed.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <thread>

#include "spade/checkpoint/torch_checkpoint.h"
#include "spade/testing/testing.h"
#include "spade/train/communicator.h"
#include "spade/train/test_config.h"
#include "spade/train/trainer.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"

namespace spade {
namespace {

using Clock = std::chrono::steady_clock;

// 3 steps of a global batch of 2 on 4 scenes at 42x56: the smallest run that still averages two ranks' gradients
// through two optimiser steps. A narrower refinement net than test_config.h's default. Drop path off: its masks
// come from per-rank generators (see trainer.h).
TrainOptions Tiny(const std::string& out, int batch, int micro_batches) {
  return testing::TinyTrainOptions(out, [&](TrainOptions* o) {
    o->epochs = 10;
    o->max_steps = 3;
    o->batch_size = batch;
    o->micro_batches = micro_batches;
    o->refinement.dims = {8, 8, 16, 16};
    o->refinement.drop_path_max = 0;
    o->train_data.count = 4;
  });
}

int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  SPADE_CHECK(bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0, "bind");
  socklen_t n = sizeof a;
  getsockname(fd, reinterpret_cast<sockaddr*>(&a), &n);
  close(fd);
  return ntohs(a.sin_port);
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Starts this binary as worker `rank` (mode: train, die, hang), output in dir/log<rank>.txt.
pid_t StartWorker(const std::string& mode, int rank, int port, const std::string& dir) {
  std::vector<std::string> env;
  for (char** e = environ; *e; ++e) env.emplace_back(*e);
  env.push_back("SPADE_DIST_WORKER=" + mode);
  env.push_back("SPADE_DIST_OUT=" + dir);
  env.push_back("WORLD_SIZE=2");
  env.push_back("RANK=" + std::to_string(rank));
  env.push_back("MASTER_ADDR=127.0.0.1");
  env.push_back("MASTER_PORT=" + std::to_string(port));
  env.push_back("SPADE_DIST_TIMEOUT=5");
  std::vector<char*> envp;
  for (auto& s : env) envp.push_back(s.data());
  envp.push_back(nullptr);
  std::string self = "/proc/self/exe", filter = "--gtest_filter=DistributedWorker.DISABLED_Run",
              also_disabled = "--gtest_also_run_disabled_tests";
  char* argv[] = {self.data(), filter.data(), also_disabled.data(), nullptr};
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  const std::string log = dir + "/log" + std::to_string(rank) + ".txt";
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, "/proc/self/exe", &fa, nullptr, argv, envp.data());
  posix_spawn_file_actions_destroy(&fa);
  SPADE_CHECK(rc == 0, "posix_spawn failed: ", rc);
  return pid;
}

// Waits for pid until the deadline; returns the exit status (-1: killed at the deadline).
int WaitFor(pid_t pid, Clock::time_point deadline) {
  for (;;) {
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128;
    if (Clock::now() > deadline) {
      kill(pid, SIGKILL);
      waitpid(pid, &status, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

double MaxAbsDiff(const StateDict& a, torch::nn::Module& b, bool buffers) {
  double m = 0;
  for (auto& p : b.named_parameters())
    m = std::max(m, (a.At("scale_map_learner." + p.key()) - p.value()).abs().max().item<double>());
  if (buffers)
    for (auto& p : b.named_buffers())
      m = std::max(m, (a.At("scale_map_learner." + p.key()).to(torch::kDouble) - p.value().to(torch::kDouble))
                          .abs().max().item<double>());
  return m;
}

// Worker mode: not a test of its own but the entry point of the processes StartWorker starts (with
// --gtest_also_run_disabled_tests). DISABLED_ keeps it out of a normal run and out of the test count.
TEST(DistributedWorker, DISABLED_Run) {
  const char* mode_env = std::getenv("SPADE_DIST_WORKER");
  ASSERT_NE(mode_env, nullptr) << "runs only as a worker process started by the Distributed tests";
  const std::string mode = mode_env, dir = std::getenv("SPADE_DIST_OUT");
  const DistributedOptions d = DistributedOptionsFromEnvironment(CurrentEnvironment());
  TrainOptions o = Tiny(dir + "/run", 1, 1);
  std::shared_ptr<Communicator> comm = ConnectProcessGroup(d, GroupConfigJson(o));
  TrainCallbacks cb;
  cb.on_step = [&](const StepStats& s) {
    if (d.rank == 1 && s.step == 2 && mode == "die") _exit(3);
    if (d.rank == 1 && s.step == 2 && mode == "hang") std::this_thread::sleep_for(std::chrono::seconds(600));
  };
  if (mode == "train") {
    Trainer t(o, cb, comm);
    t.Run();
    t.SaveWeights(dir + "/rank" + std::to_string(d.rank) + ".pt");
    return;
  }
  o.max_steps = 6;
  try {
    Trainer t(o, cb, comm);
    t.Run();
    FAIL() << "rank " << d.rank << " trained to the end although rank 1 " << mode << "s";
  } catch (const Error& e) {
    WriteBytesAtomically(dir + "/error" + std::to_string(d.rank) + ".txt", e.what());
  }
}

#ifdef SPADE_HAVE_C10D_GLOO

TEST(Distributed, TwoProcessesEqualOneProcessWithTheSameGlobalBatch) {
  const std::string dir = testing::TempDir();
  const int port = FreePort();
  const auto deadline = Clock::now() + std::chrono::seconds(120);
  const auto start = Clock::now();
  const pid_t r0 = StartWorker("train", 0, port, dir), r1 = StartWorker("train", 1, port, dir);
  const int s0 = WaitFor(r0, deadline), s1 = WaitFor(r1, deadline);
  const double two_s = std::chrono::duration<double>(Clock::now() - start).count();
  ASSERT_EQ(s0, 0) << ReadText(dir + "/log0.txt");
  ASSERT_EQ(s1, 0) << ReadText(dir + "/log1.txt");
  RecordProperty("two_process_seconds", std::to_string(two_s));

  // One process, the same global batch of 2 as two micro-batches of 1 (= the two ranks' chunks).
  Trainer one(Tiny(dir + "/one", 1, 2));
  one.Run();
  const StateDict w0 = ReadTorchCheckpoint(dir + "/rank0.pt"), w1 = ReadTorchCheckpoint(dir + "/rank1.pt");
  const double diff = MaxAbsDiff(w0, one.refinement(), false);
  RecordProperty("max_abs_diff_vs_one_process", std::to_string(diff));
  EXPECT_LT(diff, 1e-5);
  // The replicas agree, BatchNorm running statistics included (averaged every step), and rank 0's checkpoint
  // holds them.
  const StateDict ck = ReadTorchCheckpoint(dir + "/run/checkpoint_last.pt");
  EXPECT_EQ(ck.At("trainer.step").item<int64_t>(), 3);
  EXPECT_EQ(ck.At("trainer.world_size").item<int64_t>(), 2);
  EXPECT_TRUE(ck.Contains("trainer.torch_rng_state.1"));
  int compared = 0;
  for (const auto& [key, value] : w0.items) {
    EXPECT_TRUE(value.equal(w1.At(key))) << key;
    EXPECT_TRUE(value.equal(ck.At(key))) << key;
    ++compared;
  }
  EXPECT_GT(compared, 50);
  // Only rank 0 wrote the run's files; the log has one line per step.
  EXPECT_TRUE(FileExists(dir + "/run/weights_final.pt"));
  EXPECT_NE(ReadText(dir + "/log0.txt").find("[  PASSED  ]"), std::string::npos);
  // Control: half the data (rank 0's chunks alone) gives other weights.
  Trainer half(Tiny(dir + "/half", 1, 1));
  half.Run();
  EXPECT_GT(MaxAbsDiff(w0, half.refinement(), false), 1e-5);
}

void ExpectRankZeroFailsInTime(const std::string& mode) {
  const std::string dir = testing::TempDir();
  const int port = FreePort();
  const auto deadline = Clock::now() + std::chrono::seconds(120);
  const pid_t r0 = StartWorker(mode, 0, port, dir), r1 = StartWorker(mode, 1, port, dir);
  // Rank 1 dies (or stops answering) after its second step; rank 0 must fail within its 5 s timeout.
  const auto t0 = Clock::now();
  const int s0 = WaitFor(r0, deadline);
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  kill(r1, SIGKILL);
  WaitFor(r1, Clock::now() + std::chrono::seconds(10));
  ASSERT_EQ(s0, 0) << ReadText(dir + "/log0.txt");
  const std::string error = ReadText(dir + "/error0.txt");
  ::testing::Test::RecordProperty("rank0_error", error);
  EXPECT_NE(error.find("rank 0 of 2"), std::string::npos) << error;
  EXPECT_NE(error.find("failed"), std::string::npos) << error;
  EXPECT_LT(seconds, 60) << "rank 0 took " << seconds << " s to give up";
}

TEST(Distributed, ARankThatDiesStopsTheOthersWithAnError) { ExpectRankZeroFailsInTime("die"); }

TEST(Distributed, ARankThatHangsStopsTheOthersAfterTheTimeout) { ExpectRankZeroFailsInTime("hang"); }

TEST(Distributed, AnUnreachableStoreFailsNamingTheAddress) {
  DistributedOptions d;
  d.world_size = 2;
  d.rank = 1;
  d.master_port = FreePort();  // nobody listens there
  d.timeout_s = 3;
  const auto t0 = Clock::now();
  std::string message;
  try {
    ConnectProcessGroup(d, "config");
  } catch (const Error& e) {
    message = e.what();
  }
  const double seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  RecordProperty("message", message);
  RecordProperty("seconds", std::to_string(seconds));
  EXPECT_NE(message.find("rank 1: cannot reach the rendezvous store at 127.0.0.1:" + std::to_string(d.master_port)),
            std::string::npos)
      << message;
  // It kept trying for the timeout (rank 0 may start later than the others), and gave up soon after.
  EXPECT_GE(seconds, 1.0);
  EXPECT_LT(seconds, 20);
}

TEST(Distributed, RanksWithDifferentConfigurationsRefuseToStart) {
  DistributedOptions d;
  d.world_size = 2;
  d.master_port = FreePort();
  d.timeout_s = 20;
  std::string e0, e1;
  auto run = [&](int rank, const std::string& config, std::string* error) {
    DistributedOptions o = d;
    o.rank = rank;
    try {
      ConnectProcessGroup(o, config);
    } catch (const Error& e) {
      *error = e.what();
    }
  };
  std::thread t0(run, 0, "batch_size: 2", &e0), t1(run, 1, "batch_size: 3", &e1);
  t0.join();
  t1.join();
  EXPECT_NE(e0.find("configuration mismatch: rank(s) 1"), std::string::npos) << e0;
  EXPECT_NE(e1.find("configuration mismatch"), std::string::npos) << e1;
}

#endif  // SPADE_HAVE_C10D_GLOO

TEST(Distributed, OptionsComeFromTheEnvironmentAndFlagsParse) {
  DistributedOptions d = DistributedOptionsFromEnvironment(
      {{"WORLD_SIZE", "4"}, {"RANK", "3"}, {"MASTER_ADDR", "10.0.0.2"}, {"MASTER_PORT", "1234"}});
  EXPECT_EQ(d.world_size, 4);
  EXPECT_EQ(d.rank, 3);
  EXPECT_EQ(d.master_addr, "10.0.0.2");
  EXPECT_EQ(d.master_port, 1234);
  d = DistributedOptionsFromEnvironment({{"SLURM_NTASKS", "8"}, {"SLURM_PROCID", "5"}});
  EXPECT_EQ(d.world_size, 8);
  EXPECT_EQ(d.rank, 5);
  ParseMasterAddress("[::1]:29501", &d);
  EXPECT_EQ(d.master_addr, "::1");
  EXPECT_EQ(d.master_port, 29501);
  testing::ExpectErrorContaining([&] { ParseMasterAddress("nohost", &d); }, {"ADDR:PORT"});
  testing::ExpectErrorContaining([&] { DistributedOptionsFromEnvironment({{"RANK", "one"}}); }, {"RANK", "one"});
  d.rank = 8;
  testing::ExpectErrorContaining([&] { d.Check(); }, {"rank"});
  EXPECT_NE(ConfigFingerprint("a"), ConfigFingerprint("b"));
  EXPECT_EQ(ConfigFingerprint("a").size(), 16u);
}

// A two-rank group simulated in one process: the "other rank" holds 3x this rank's values.
class FakeComm : public Communicator {
 public:
  int rank() const override { return 0; }
  int world_size() const override { return 2; }
  void AllReduceSum(std::vector<at::Tensor>& t) override {
    ++calls;
    for (auto& x : t) x.mul_(x.is_floating_point() ? 4 : 1);  // flags: the other rank has the same ones
  }
  void Broadcast(std::vector<at::Tensor>& t, int) override {
    ++calls;
    for (auto& x : t) x.fill_(7);
  }
  void Barrier() override {}
  std::string Describe() const override { return "fake"; }
  int calls = 0;
};

TEST(Communicator, GradientsAreAveragedInBuckets) {
  std::vector<at::Tensor> params;
  for (int i = 0; i < 5; ++i) params.push_back(torch::zeros({100}, torch::requires_grad()));
  for (int i = 0; i < 4; ++i) params[i].mutable_grad() = torch::full({100}, double(i + 1));
  FakeComm comm;
  AllReduceGradients(comm, params, /*bucket_bytes=*/800);  // two 400-byte gradients per bucket
  EXPECT_EQ(comm.calls, 3);                                // the flags, then two buckets
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(params[i].grad().equal(torch::full({100}, 2.0 * (i + 1)))) << i;
  EXPECT_FALSE(params[4].grad().defined());  // no gradient on any rank: stays without one
  FakeComm one;
  AllReduceGradients(one, params);  // 25 MiB: one bucket
  EXPECT_EQ(one.calls, 2);
  std::vector<at::Tensor> mixed{torch::ones({3}), torch::ones({2}, torch::kLong)};
  BroadcastTensors(comm, mixed);  // one bucket per dtype
  EXPECT_EQ(mixed[0].sum().item<double>(), 21);
  EXPECT_EQ(mixed[1].sum().item<int64_t>(), 14);
}

}  // namespace
}  // namespace spade
