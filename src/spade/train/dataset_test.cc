#include "spade/train/dataset.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <thread>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "spade/io/depth_io.h"
#include "spade/io/image_io.h"
#include "spade/io/npy.h"
#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade {
namespace {

namespace fs = std::filesystem;

// One TartanAir frame with `points` features, the first `far` of which are at 60 m (beyond the 50 m cut).
void WriteTartanFrame(const fs::path& traj, const std::string& id, int points, int far, bool with_depth = true) {
  fs::create_directories(traj / "image_left");
  fs::create_directories(traj / "depth_left");
  ImageU8 img({48, 64}, 3, 100);
  WriteRgbImage((traj / "image_left" / (id + "_left.png")).string(), img);
  if (with_depth) {
    std::vector<float> d(48 * 64, 4.0f);
    WriteNpy((traj / "depth_left" / (id + "_left_depth.npy")).string(), MakeNpyFloat32({48, 64}, d));
  }
  std::ofstream f(traj / "image_left" / (id + "_left_features_filtered.txt"));
  f << "row column depth\n";
  for (int i = 0; i < points; ++i) f << (i % 480) << " " << (i * 3 % 640) << " " << (i < far ? 60.0 : 1.0 + i * 0.01) << "\n";
}

TEST(TartanAir, ScansTheLayoutFiltersFramesAndAugmentsPoints) {
  const fs::path root = testing::TempDir();
  WriteTartanFrame(root / "abandonedfactory" / "Easy" / "P001", "000001", 250, 10);
  WriteTartanFrame(root / "abandonedfactory" / "Easy" / "P001", "000000", 170, 0);
  WriteTartanFrame(root / "abandonedfactory" / "Hard" / "P002", "000000", 160, 20);  // 140 left: skipped
  WriteTartanFrame(root / "ocean" / "Easy" / "P000", "000005", 200, 0, /*with_depth=*/false);  // incomplete
  const TartanAirDataset ds(root.string());
  ASSERT_EQ(ds.Size(), 2u);
  EXPECT_EQ(ds.frames()[0].id, "abandonedfactory/Easy/P001/000000");  // sorted
  EXPECT_EQ(ds.frames()[1].id, "abandonedfactory/Easy/P001/000001");
  EXPECT_EQ(ds.skipped_few_points(), 1);
  EXPECT_EQ(ds.skipped_incomplete(), 1);

  TrainRng rng(7);
  const TrainSample a = ds.Get(1, rng);
  EXPECT_EQ(a.image.size, (ImageSize{48, 64}));
  EXPECT_EQ(a.depth.size, (ImageSize{48, 64}));
  EXPECT_EQ(a.sparse.frame, (ImageSize{480, 640}));
  // 250 points, 10 beyond 50 m → 240 → 200 random → 90 % = 180.
  EXPECT_EQ(a.sparse.size(), 180u);
  for (const SparsePoint& p : a.sparse.points) EXPECT_LE(p.depth_m, 50.0f);
  // 170 points → 90 % = 153.
  EXPECT_EQ(ds.Get(0, rng).sparse.size(), 153u);
  // Same rng seed, same subset; another seed, another subset.
  TrainRng r1(3), r2(3), r3(4);
  const TrainSample b1 = ds.Get(1, r1), b2 = ds.Get(1, r2), b3 = ds.Get(1, r3);
  bool same = true, differ = false;
  for (size_t i = 0; i < b1.sparse.size(); ++i) {
    same &= b1.sparse.points[i].depth_m == b2.sparse.points[i].depth_m;
    differ |= b1.sparse.points[i].depth_m != b3.sparse.points[i].depth_m;
  }
  EXPECT_TRUE(same);
  EXPECT_TRUE(differ);
}

TEST(TartanAir, MissingOrEmptyRootThrowsNamingIt) {
  const std::string root = testing::TempDir();
  try {
    TartanAirDataset ds(root);
    FAIL() << "expected a throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(root), std::string::npos);
  }
  EXPECT_THROW(TartanAirDataset(root + "/nope"), Error);
}

TEST(AugmentSparse, DropsFarPointsCapsAndKeepsAFraction) {
  SparsePoints pts;
  pts.frame = {10, 10};
  for (int i = 0; i < 300; ++i) pts.points.push_back({1.0f, 1.0f, i < 50 ? 70.0f : 2.0f});
  TrainRng rng(1);
  EXPECT_EQ(AugmentSparse(pts, {}, rng).size(), 180u);
  SparseAugmentOptions all;
  all.max_points = 0;
  all.keep_fraction = 1.0;
  EXPECT_EQ(AugmentSparse(pts, all, rng).size(), 250u);
}

SyntheticSceneOptions TinyScenes() {
  SyntheticSceneOptions o;
  o.size = {42, 56};
  o.points_min = 20;
  o.points_max = 30;
  o.point_min_distance_px = 1;
  o.seed = 9;
  return o;
}

LoaderOptions TinyLoader(int workers) {
  LoaderOptions l;
  l.batch_size = 2;
  l.num_workers = workers;
  l.prefetch_batches = 2;
  l.seed = 5;
  l.preprocess.fixed_size = {28, 42};
  return l;
}

TEST(BatchLoader, BatchesHaveTheRightShapesAndDoNotDependOnTheWorkerCount) {
  const SyntheticDataset ds(TinyScenes(), 7);
  std::vector<TrainBatch> one, three;
  {
    BatchLoader loader(ds, TinyLoader(1), 2);
    EXPECT_EQ(loader.NumBatches(), 3);
    TrainBatch b;
    while (loader.Next(&b)) one.push_back(b);
  }
  {
    BatchLoader loader(ds, TinyLoader(3), 2);
    TrainBatch b;
    while (loader.Next(&b)) three.push_back(b);
  }
  ASSERT_EQ(one.size(), 3u);
  ASSERT_EQ(three.size(), 3u);
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(one[k].image.sizes(), (std::vector<int64_t>{2, 3, 28, 42}));
    EXPECT_EQ(one[k].sparse_m.sizes(), (std::vector<int64_t>{2, 1, 28, 42}));
    EXPECT_EQ(one[k].gt_inverse.sizes(), (std::vector<int64_t>{2, 1, 42, 56}));
    EXPECT_EQ(one[k].batch_index, static_cast<int64_t>(k));
    EXPECT_EQ(one[k].ids, three[k].ids);
    EXPECT_TRUE(torch::equal(one[k].image, three[k].image));
    EXPECT_TRUE(torch::equal(one[k].sparse_m, three[k].sparse_m));
    EXPECT_GT((one[k].sparse_m > 0).sum().item<int64_t>(), 10);
    // Valid ground truth is 0.1 < d < 20 m, inverse in (1/20, 10); invalid is 0.
    const at::Tensor v = one[k].gt_valid;
    EXPECT_GT(v.sum().item<int64_t>(), 0);
    EXPECT_GT(one[k].gt_inverse.masked_select(v).min().item<double>(), 1.0 / 20);
    EXPECT_EQ(one[k].gt_inverse.masked_select(~v).abs().sum().item<double>(), 0.0);
  }
  // Starting mid-epoch gives the same later batches; another epoch gives another order.
  BatchLoader mid(ds, TinyLoader(2), 2, 1);
  TrainBatch b;
  ASSERT_TRUE(mid.Next(&b));
  EXPECT_EQ(b.ids, one[1].ids);
  EXPECT_TRUE(torch::equal(b.sparse_m, one[1].sparse_m));
  EXPECT_NE(EpochOrder(7, 5, 2, true), EpochOrder(7, 5, 3, true));
  EXPECT_EQ(EpochOrder(4, 5, 2, false), (std::vector<size_t>{0, 1, 2, 3}));
}

// Data-parallel sharding: two ranks' chunks of a step are the halves of one loader's global batch, with the
// same samples and the same augmentation; a rank can also take two micro-batch chunks.
TEST(BatchLoader, ShardsOfAStepMakeUpTheGlobalBatch) {
  const SyntheticDataset ds(TinyScenes(), 9);
  LoaderOptions global = TinyLoader(1);
  global.batch_size = 4;  // 2 steps per epoch (9 / 4)
  std::vector<TrainBatch> whole;
  {
    BatchLoader loader(ds, global, 1);
    TrainBatch b;
    while (loader.Next(&b)) whole.push_back(b);
  }
  ASSERT_EQ(whole.size(), 2u);
  for (int rank = 0; rank < 2; ++rank) {
    LoaderOptions shard = TinyLoader(2);  // batch 2
    shard.chunks_per_step = 2;
    shard.first_chunk = rank;
    BatchLoader loader(ds, shard, 1);
    EXPECT_EQ(loader.NumBatches(), 2);
    TrainBatch b;
    for (int step = 0; step < 2; ++step) {
      ASSERT_TRUE(loader.Next(&b));
      EXPECT_EQ(b.batch_index, step);
      EXPECT_EQ(b.chunk, rank);
      const std::vector<std::string> half(whole[step].ids.begin() + 2 * rank, whole[step].ids.begin() + 2 * rank + 2);
      EXPECT_EQ(b.ids, half);
      EXPECT_TRUE(torch::equal(b.sparse_m, whole[step].sparse_m.narrow(0, 2 * rank, 2))) << "rank " << rank;
    }
    EXPECT_FALSE(loader.Next(&b));
  }
  LoaderOptions micro = TinyLoader(1);
  micro.chunks_per_step = micro.chunks_taken = 2;
  BatchLoader loader(ds, micro, 1, /*first_batch=*/1);  // resumes at step 1: its two chunks
  TrainBatch b;
  for (int chunk = 0; chunk < 2; ++chunk) {
    ASSERT_TRUE(loader.Next(&b));
    EXPECT_EQ(b.batch_index, 1);
    EXPECT_EQ(b.chunk, chunk);
    EXPECT_TRUE(torch::equal(b.image, whole[1].image.narrow(0, 2 * chunk, 2)));
  }
  EXPECT_FALSE(loader.Next(&b));
  LoaderOptions bad = TinyLoader(1);
  bad.chunks_per_step = 2;
  bad.first_chunk = 1;
  bad.chunks_taken = 2;
  EXPECT_THROW(bad.Check(), Error);
}

class ThrowingDataset : public Dataset {
 public:
  size_t Size() const override { return 4; }
  TrainSample Get(size_t index, TrainRng&) const override {
    // Sample 0 is slow, so the other worker fails on sample 2 first: the error must still wait for its turn
    // (it was thrown at batch 0 on a loaded machine).
    if (index == 0) std::this_thread::sleep_for(std::chrono::milliseconds(200));
    if (index == 2) SPADE_THROW("broken sample file /data/x.png");
    TrainSample s;
    s.image = ImageU8({8, 8}, 3, 0);
    s.depth = DepthMap({8, 8});
    s.sparse.frame = {8, 8};
    return s;
  }
  std::string Describe() const override { return "throwing"; }
};

TEST(BatchLoader, AWorkerErrorReachesTheCaller) {
  ThrowingDataset ds;
  LoaderOptions o = TinyLoader(2);
  o.shuffle = false;
  o.batch_size = 1;
  o.preprocess.fixed_size = {8, 8};
  BatchLoader loader(ds, o, 0);
  TrainBatch b;
  EXPECT_TRUE(loader.Next(&b));
  EXPECT_TRUE(loader.Next(&b));
  try {
    loader.Next(&b);
    FAIL() << "expected a throw";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/data/x.png"), std::string::npos);
  }
}

TEST(BatchLoader, NumWorkersIsBounded) {
  const SyntheticDataset ds(TinyScenes(), 7);
  testing::ExpectErrorContaining([&] { BatchLoader loader(ds, TinyLoader(kMaxNumWorkers + 1), 0); },
                                 {"LoaderOptions.num_workers must be in 1..256"});
}

#if defined(__SANITIZE_ADDRESS__)
#define SPADE_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SPADE_TEST_ASAN 1
#endif
#endif

// A thread the system refuses (here: an address-space limit too small for the threads' stacks) made the loader
// destroy joinable std::threads: std::terminate ("terminate called without an active exception", SIGABRT) where
// `spade train` should print an error. Run in a child process (a death test), which exits 0 on the right error.
TEST(BatchLoader, AFailedThreadStartIsAnErrorNotATerminate) {
#ifdef SPADE_TEST_ASAN
  GTEST_SKIP() << "an address-space limit does not work with AddressSanitizer's shadow memory";
#else
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  const SyntheticDataset ds(TinyScenes(), 7);  // 3 batches of 2
  auto start_under_a_limit = [&] {
    unsigned long long pages = 0;
    FILE* statm = std::fopen("/proc/self/statm", "r");
    if (statm == nullptr || std::fscanf(statm, "%llu", &pages) != 1) std::_Exit(5);
    std::fclose(statm);
    // 64 MiB more address space than now: room for a few thread stacks (8 MiB each by default), not 256.
    const rlim_t limit = pages * static_cast<unsigned long long>(::sysconf(_SC_PAGESIZE)) + (64ull << 20);
    const rlimit r{limit, limit};
    if (::setrlimit(RLIMIT_AS, &r) != 0) std::_Exit(6);
    try {
      // From the end of the epoch: the workers that do start find no batch to build and wait to be joined.
      BatchLoader loader(ds, TinyLoader(kMaxNumWorkers), 0, /*first_batch=*/3);
      std::fputs("all threads started: the limit did not bite\n", stderr);
      std::_Exit(3);
    } catch (const Error& e) {
      std::fprintf(stderr, "%s\n", e.what());
      std::_Exit(0);
    }
  };
  EXPECT_EXIT(start_under_a_limit(), ::testing::ExitedWithCode(0),
              "could not start 256 data-loader threads \\([0-9]+ started; lower num_workers\\): ");
#endif
}

// A frame list for training: mistakes that concern every frame fail when the data set is made, not as a
// silent wrong training (misplaced points, an empty loss) or a failure hours in.
TEST(FrameList, MistakesThatConcernEveryFrameFailAtTheStart) {
  SPADE_REQUIRE_SHARED();
  const std::string flsea = testing::FlseaDir();
  const std::string dir = testing::TempDir();
  std::ifstream in(flsea + "/list.txt");
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line) && lines.size() < 5;) lines.push_back(line);
  ASSERT_EQ(lines.size(), 5u);
  const auto write_list = [&](const std::string& name, const std::vector<std::string>& l) {
    std::string text;
    for (const std::string& x : l) text += x + "\n";
    std::ofstream(dir + "/" + name) << text;
    return dir + "/" + name;
  };
  FrameListOptions o;
  o.root = flsea;
  EXPECT_EQ(FrameListDataset(write_list("good.txt", lines), o).Size(), 5u);
  // FLSea's 240x320 point files read as in the images' 608x968 frame: every point in the top-left corner.
  FrameListOptions image_frame = o;
  image_frame.points_frame = {608, 968};
  testing::ExpectErrorContaining([&] { FrameListDataset(write_list("frame.txt", lines), image_frame); },
                                 {"the first 4 frames' points do not fit points_frame 608x968",
                                  "set train_data.points_frame"});
  // One missing file: refused before training, naming its line.
  std::vector<std::string> missing = lines;
  missing[3] = "rgb/nope.tiff" + missing[3].substr(missing[3].find(' '));
  testing::ExpectErrorContaining([&] { FrameListDataset(write_list("missing.txt", missing), o); },
                                 {"1 of 5 frames name files that do not exist", "line 4"});
  // Ground truth in millimetres, and transposed ground truth.
  const std::string first_rgb = flsea + "/" + lines[0].substr(0, lines[0].find(' '));
  const std::string sparse = flsea + "/" + lines[0].substr(lines[0].rfind(' ') + 1);
  const ImageU8 rgb = ReadRgbImage(first_rgb);
  DepthMap mm(rgb.size);
  std::fill(mm.depth_m.begin(), mm.depth_m.end(), 3000.0f);
  std::fill(mm.valid.begin(), mm.valid.end(), 1);
  WriteDepth(dir + "/mm.npy", mm);
  testing::ExpectErrorContaining([&] {
    FrameListDataset(write_list("mm.txt", {first_rgb + " " + dir + "/mm.npy " + sparse}), o);
  }, {"none of the first 1 frames has ground-truth depth in (0.1, 20) m (first: line 1: ", "mm.npy: median 3000 m",
       "Millimetres?"});
  // One such frame among good ones trains (its loss is zero): not refused.
  std::vector<std::string> one_far = lines;
  one_far[0] = first_rgb + " " + dir + "/mm.npy " + sparse;
  EXPECT_EQ(FrameListDataset(write_list("one_far.txt", one_far), o).Size(), 5u);
  DepthMap transposed(ImageSize{rgb.size.width, rgb.size.height});
  std::fill(transposed.depth_m.begin(), transposed.depth_m.end(), 3.0f);
  std::fill(transposed.valid.begin(), transposed.valid.end(), 1);
  WriteDepth(dir + "/t.npy", transposed);
  testing::ExpectErrorContaining([&] {
    FrameListDataset(write_list("t.txt", {first_rgb + " " + dir + "/t.npy " + sparse}), o);
  }, {"t.npy", "transposed ground truth?"});
}

}  // namespace
}  // namespace spade
