// The benchmark's statistics, the OpenCV-free resize, and one small end-to-end run (random weights at a reduced
// network size so the test takes seconds) with a fake stereo function.
#include "spade/pipeline/benchmark.h"

#include <gtest/gtest.h>

#include <atomic>
#include <nlohmann/json.hpp>

#include "spade/util/check.h"

namespace spade {
namespace {

TEST(Benchmark, SummaryStatistics) {
  const StageStats s = SummariseSamples("x", "what", {5, 1, 4, 2, 3, 100});
  // Sorted 1 2 3 4 5 100: median (3 + 4)/2; p10 at position 0.5 → 1.5; p90 at 4.5 → 52.5; MAD of
  // |x − 3.5| = 2.5 1.5 0.5 0.5 1.5 96.5 → 1.5.
  EXPECT_DOUBLE_EQ(s.median_ms, 3.5);
  EXPECT_DOUBLE_EQ(s.p10_ms, 1.5);
  EXPECT_DOUBLE_EQ(s.p90_ms, 52.5);
  EXPECT_DOUBLE_EQ(s.mad_ms, 1.5);
  EXPECT_EQ(s.samples_ms.size(), 6u);
  EXPECT_EQ(s.samples_ms.front(), 5.0);  // samples kept in run order
}

TEST(Benchmark, ResizeImageAveragesAndKeepsConstants) {
  ImageU8 img(ImageSize{4, 6}, 3, 0);
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 6; ++c) img.at(r, c, 0) = static_cast<std::uint8_t>(c < 3 ? 0 : 200);
  const ImageU8 small = ResizeImage(img, {2, 2});
  ASSERT_EQ(small.size, (ImageSize{2, 2}));
  EXPECT_EQ(small.at(0, 0, 0), 0);
  EXPECT_EQ(small.at(1, 1, 0), 200);
  EXPECT_EQ(small.at(1, 1, 1), 0);
  const ImageU8 big = ResizeImage(ImageU8(ImageSize{3, 3}, 3, 77), {7, 9});
  ASSERT_EQ(big.size, (ImageSize{7, 9}));
  for (auto v : big.data) ASSERT_EQ(v, 77);
  EXPECT_THROW(ResizeImage(ImageU8(), {2, 2}), Error);
}

TEST(Benchmark, SmallRunReportsEveryStageAndBf16Agreement) {
  BenchmarkOptions o;
  o.estimator.random_weights = true;
  o.estimator.precision = Precision::kBFloat16;
  o.estimator.preprocess.fixed_size = {112, 140};
  o.estimator.num_threads = 2;
  o.runs = 2;
  o.warmup = 1;
  BenchmarkInput input = SyntheticBenchmarkInput({120, 160}, 50, 3);
  ASSERT_EQ(input.sparse.size(), 50u);
  input.right = input.left;
  std::atomic<int> stereo_calls{0};
  const StereoSparseFunction stereo = [&](const ImageU8& l, const ImageU8&) {
    ++stereo_calls;
    SparsePoints p;
    p.frame = l.size;
    for (int i = 0; i < 30; ++i) p.points.push_back({10.0f + 4 * i, 60.0f, 2.0f + 0.05f * i});
    return p;
  };
  const BenchmarkReport r = RunBenchmark(o, input, stereo);
  EXPECT_EQ(stereo_calls.load(), 3);  // warm-up + runs
  EXPECT_EQ(r.sparse_source, "stereo");
  EXPECT_EQ(r.sparse_points, 30);
  EXPECT_EQ(r.network_size, (ImageSize{112, 140}));
  std::vector<std::string> names;
  for (const auto& s : r.stages) {
    names.push_back(s.name);
    EXPECT_EQ(s.samples_ms.size(), 2u) << s.name;
    EXPECT_FALSE(s.includes.empty()) << s.name;
  }
  EXPECT_EQ(names, (std::vector<std::string>{"preprocess", "backbone", "alignment+filter", "refinement",
                                             "postprocess", "network total", "stereo sparse", "end-to-end"}));
  EXPECT_GT(r.stages[1].median_ms, 0.0);
  EXPECT_GT(r.stages[3].median_ms, 0.0);  // the refinement network ran
  EXPECT_GE(r.stages[5].median_ms, r.stages[1].median_ms + r.stages[3].median_ms);
  ASSERT_TRUE(r.agreement_computed);
  EXPECT_GE(r.agreement_median_rel, 0.0);
  EXPECT_LE(r.agreement_median_rel, r.agreement_p90_rel);
  EXPECT_LE(r.agreement_p90_rel, r.agreement_max_rel);
  EXPECT_GT(r.fp32_network_median_ms, 0.0);
  EXPECT_FALSE(r.notes.empty());  // says the weights are random

  const auto j = nlohmann::json::parse(BenchmarkJson(r));
  EXPECT_EQ(j["precision"], "bf16");
  EXPECT_EQ(j["stages"].size(), 8u);
  EXPECT_TRUE(j.contains("agreement_vs_fp32"));
  const std::string table = FormatBenchmarkTable(r);
  EXPECT_NE(table.find("refinement"), std::string::npos);
  EXPECT_NE(table.find("bf16 vs fp32"), std::string::npos);
}

TEST(Benchmark, RejectsBadOptions) {
  BenchmarkOptions o;
  o.estimator.random_weights = true;
  o.runs = 0;
  EXPECT_THROW(o.Check(), Error);
  o.runs = 1;
  o.batch = 0;
  EXPECT_THROW(o.Check(), Error);
  o.batch = 1;
  o.estimator.weights_path = "x.pt";  // files and random weights together
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace spade
