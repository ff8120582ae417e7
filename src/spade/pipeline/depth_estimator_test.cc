// DepthEstimator on synthetic weights at a reduced network size (fast): a batch equals its frames run one by
// one; per-element alignment; option checks.
#include "spade/pipeline/depth_estimator.h"
#include "spade/config.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <thread>
#include <type_traits>
#include <vector>

#include "spade/nn/cuda_graph.h"
#include "spade/nn/device.h"
#include "spade/pipeline/benchmark.h"
#include "spade/testing/testing.h"
#include "spade/util/check.h"
#ifdef SPADE_HAVE_OPENCV
#include <algorithm>
#include <vector>

#include "spade/io/image_io.h"
#include "spade/io/sparse_io.h"
#endif

namespace spade {
namespace {

DepthEstimatorOptions SmallRandom() {
  DepthEstimatorOptions o;
  o.random_weights = true;
  o.preprocess.fixed_size = {112, 140};
  o.num_threads = 2;
  return o;
}

// One model for the whole binary: building it (random initialisation of 54 M parameters) dominates the run time.
DepthEstimator& SharedEstimator() {
  static DepthEstimator* estimator = [] {
    torch::manual_seed(0);
    return new DepthEstimator(SmallRandom());
  }();
  return *estimator;
}

double MaxRelativeDifference(const DepthMap& a, const DepthMap& b) {
  double worst = 0;
  for (size_t i = 0; i < a.depth_m.size(); ++i) {
    if (!a.valid[i] || !b.valid[i]) continue;
    worst = std::max(worst, std::abs(static_cast<double>(a.depth_m[i]) - b.depth_m[i]) / b.depth_m[i]);
  }
  return worst;
}

TEST(DepthEstimator, BatchEqualsFramesOneByOne) {
  DepthEstimator& estimator = SharedEstimator();
  EXPECT_TRUE(estimator.HasRefinement());
  EXPECT_NE(estimator.WeightsSummary().find("random weights"), std::string::npos);
  const BenchmarkInput a = SyntheticBenchmarkInput({120, 160}, 40, 1);
  BenchmarkInput b = SyntheticBenchmarkInput({90, 150}, 40, 2);  // another size: its own output resolution
  b.sparse.points.resize(1);                                       // one point: not an affine fit
  const auto batch = estimator.EstimateBatch({a.left, b.left}, {a.sparse, b.sparse});
  ASSERT_EQ(batch.size(), 2u);
  const DepthEstimate one_a = estimator.Estimate(a.left, a.sparse);
  const DepthEstimate one_b = estimator.Estimate(b.left, b.sparse);
  EXPECT_EQ(batch[0].depth.size, (ImageSize{120, 160}));
  EXPECT_EQ(batch[1].depth.size, (ImageSize{90, 150}));
  EXPECT_EQ(batch[0].network_inverse.size, (ImageSize{112, 140}));
  EXPECT_EQ(batch[0].depth.NumValid(), 120 * 160);
  // float32 batched vs single convolutions differ only by summation order (measured up to 6e-5 relative on
  // random weights, whose unnormalised activations amplify rounding): 5e-4.
  const double err_a = MaxRelativeDifference(batch[0].depth, one_a.depth);
  const double err_b = MaxRelativeDifference(batch[1].depth, one_b.depth);
  std::printf("batch vs single: max relative depth difference %.3g, %.3g\n", err_a, err_b);
  EXPECT_LT(err_a, 5e-4);
  EXPECT_LT(err_b, 5e-4);
  EXPECT_EQ(batch[0].alignment.mode, one_a.alignment.mode);
  EXPECT_EQ(batch[1].alignment.mode, one_b.alignment.mode);
  EXPECT_NE(batch[0].alignment.mode, batch[1].alignment.mode);  // fallback decided per element
  EXPECT_EQ(batch[0].sparse_pixels, one_a.sparse_pixels);
  EXPECT_GT(batch[0].timings.backbone_ms, 0.0);
  EXPECT_GT(batch[0].timings.refinement_ms, 0.0);
  EXPECT_EQ(batch[0].timings.total_ms, batch[1].timings.total_ms);  // the batch's timings
  EXPECT_GE(batch[0].timings.total_ms, batch[0].timings.backbone_ms + batch[0].timings.refinement_ms);
}

// The fast CPU path (bf16 networks, float32 alignment) against float32, both networks on the SPADE hashinit
// weights at the SPADE size 336x448, on two FLSea frames with their sparse CSVs. Target (issue 10): metric depth
// within 1 % median relative; measured 0.18-0.19 % median, 0.42-0.47 % p90. Tolerance: 1 % median, 2 % p90.
TEST(DepthEstimator, Bfloat16MetricDepthAgreesWithFloat32) {
  SPADE_REQUIRE_SHARED();
#ifndef SPADE_HAVE_OPENCV
  GTEST_SKIP() << "skipped: reading the FLSea TIFF frames needs OpenCV (SPADE_WITH_OPENCV=OFF)";
#else
  DepthEstimatorOptions o;
  o.hashinit_table = testing::FixturePath("spade_keys.tsv");
  o.num_threads = 2;
  DepthEstimator fp32(o);
  o.precision = Precision::kBFloat16;
  DepthEstimator bf16(o);
  for (const std::string id : {"16233044541765633", "16315112217091329"}) {
    const auto rgb = ReadRgbImage(testing::FlseaDir() + "/rgb/" + id + ".tiff");
    const auto sparse = ReadSparsePoints(testing::FlseaDir() + "/sparse_csv/" + id + "_features.csv", {240, 320});
    const DepthEstimate ref = fp32.Estimate(rgb, sparse);
    const DepthEstimate fast = bf16.Estimate(rgb, sparse);
    ASSERT_EQ(fast.depth.size, ref.depth.size);
    std::vector<double> rel;
    for (size_t i = 0; i < ref.depth.depth_m.size(); ++i) {
      if (!ref.depth.valid[i] || !fast.depth.valid[i]) continue;
      rel.push_back(std::abs(static_cast<double>(fast.depth.depth_m[i]) - ref.depth.depth_m[i]) / ref.depth.depth_m[i]);
    }
    ASSERT_GT(rel.size(), ref.depth.depth_m.size() / 2) << id;
    std::sort(rel.begin(), rel.end());
    const double median = rel[rel.size() / 2], p90 = rel[rel.size() * 9 / 10];
    std::printf("%s: bf16 vs fp32 metric depth median %.3f %%, p90 %.3f %%\n", id.c_str(), 100 * median, 100 * p90);
    EXPECT_LT(median, 0.01) << id;
    EXPECT_LT(p90, 0.02) << id;
  }
#endif
}

// Every stage 2 through the same estimator path: explicit choice, the output size, what the estimate reports.
TEST(DepthEstimator, Stage2ChoiceAndOutputSize) {
  const BenchmarkInput a = SyntheticBenchmarkInput({120, 160}, 40, 1);
  DepthEstimatorOptions o = SmallRandom();
  torch::manual_seed(0);
  o.stage2 = Stage2Method::kAlignmentOnly;
  DepthEstimator ga(o);
  EXPECT_EQ(ga.stage2(), Stage2Method::kAlignmentOnly);
  FrameOptions frame;
  frame.output_size = {60, 200};
  const DepthEstimate g = ga.Estimate(a.left, a.sparse, frame);
  EXPECT_EQ(g.stage2, Stage2Method::kAlignmentOnly);
  EXPECT_EQ(g.depth.size, (ImageSize{60, 200}));
  EXPECT_EQ(g.timings.refinement_ms, 0.0);
  // Alignment only: z^ = z~ = clamp(s·z + t, 1/12, 10) exactly, pixel by pixel, at the network size.
  ASSERT_EQ(g.relative.size, g.network_inverse.size);
  for (size_t i = 0; i < g.relative.values.size(); i += 97) {
    const double z = g.alignment.scale * g.relative.values[i] + g.alignment.shift;
    EXPECT_NEAR(g.network_inverse.values[i], std::clamp(z, 1.0 / 12, 10.0), 1e-5 * std::max(1.0, z)) << i;
  }
  const DepthEstimate full = SharedEstimator().Estimate(a.left, a.sparse);
  EXPECT_EQ(full.stage2, Stage2Method::kRefinement);
  EXPECT_EQ(full.depth.size, a.left.size);  // default: the image's size
  EXPECT_GT(full.timings.refinement_ms, 0.0);
  EXPECT_STREQ(Stage2Name(Stage2Method::kFilteredScaleMap), "ga-scalemap");
  EXPECT_STREQ(Stage2Description(Stage2Method::kRefinement), "refinement network");
}

// No usable point: the depth would have no metric scale (the reference's degenerate scale 1 gives 1/12 m⁻¹, a
// wall 12 m away, marked valid): an error naming why, before the networks run; a batch names its element.
TEST(DepthEstimator, NoUsablePointIsAnErrorNotAMap) {
  DepthEstimator& estimator = SharedEstimator();
  const BenchmarkInput a = SyntheticBenchmarkInput({120, 160}, 40, 1);
  SparsePoints none;
  none.frame = a.left.size;
  testing::ExpectErrorContaining([&] { estimator.Estimate(a.left, none); },
                                 {"metric depth needs at least one sparse point", "got 0 points"});
  SparsePoints millimetres = a.sparse;
  for (SparsePoint& p : millimetres.points) p.depth_m *= 1000;
  testing::ExpectErrorContaining([&] { estimator.Estimate(a.left, millimetres); },
                                 {"in (0.1, 12) m", "40 outside the depth range"});
  SparsePoints outside = a.sparse;
  for (SparsePoint& p : outside.points) p.u += 1000;
  testing::ExpectErrorContaining([&] { estimator.EstimateBatch({a.left, a.left}, {a.sparse, outside}); },
                                 {"(batch element 1)", "40 outside the frame or invalid"});
  // The control: with points, a metric map with σ.
  const DepthEstimate e = estimator.Estimate(a.left, a.sparse);
  EXPECT_NE(e.alignment.mode, AlignmentMode::kDegenerate);
  EXPECT_GT(e.sigma.NumValid(), a.left.size.NumPixels() / 2);
  EXPECT_TRUE(e.warnings.empty()) << e.warnings.front();
}

// An image whose data does not match its size (a camera buffer with row padding, a truncated copy) is refused:
// it read out of bounds (a segfault, or silently garbage for a small mismatch). So is a frame-less point set.
TEST(DepthEstimator, ImageLayoutAndPointFrameAreChecked) {
  DepthEstimator& estimator = SharedEstimator();
  const BenchmarkInput a = SyntheticBenchmarkInput({120, 160}, 40, 1);
  ImageU8 short_data = a.left;
  short_data.data.resize(100);
  testing::ExpectErrorContaining([&] { estimator.Estimate(short_data, a.sparse); },
                                 {"DepthEstimator: rgb: data holds 100 values, but a 120x160x3 image needs", "57600"});
  ImageU8 big;
  big.size = {4000, 4000};
  big.channels = 3;
  big.data.assign(3, 1);
  EXPECT_THROW(estimator.Estimate(big, a.sparse), Error);
  testing::ExpectErrorContaining([&] { estimator.Estimate(ImageU8{}, a.sparse); }, {"rgb: the image is empty"});
  ImageU8 grey(a.left.size, 1, 128);
  testing::ExpectErrorContaining([&] { estimator.Estimate(grey, a.sparse); }, {"rgb has 1 channels"});
  SparsePoints frameless = a.sparse;
  frameless.frame = {};
  testing::ExpectErrorContaining([&] { estimator.Estimate(a.left, frameless); }, {"SparsePoints.frame is 0x0"});
  // The estimator is still usable.
  EXPECT_GT(estimator.Estimate(a.left, a.sparse).depth.NumValid(), 0);
}

// The points' frame against the image, as the file readers check it: transposed or another aspect ratio is an
// error; points all in the top-left corner of a frame set to the image's size (FLSea's 240x320 CSVs on their
// 608x968 images), or millimetre depths among metres, are warnings in the estimate.
TEST(DepthEstimator, SparseFrameMistakesAreErrorsOrWarnings) {
  DepthEstimator& estimator = SharedEstimator();
  const BenchmarkInput a = SyntheticBenchmarkInput({120, 160}, 40, 1);
  SparsePoints transposed = a.sparse;
  transposed.frame = {160, 120};
  testing::ExpectErrorContaining([&] { estimator.Estimate(a.left, transposed); },
                                 {"SparsePoints.frame: the 160x120 frame on the 120x160 image", "swapped"});
  SparsePoints wide = a.sparse;
  wide.frame = {40, 160};
  testing::ExpectErrorContaining([&] { estimator.Estimate(a.left, wide); }, {"not the image's frame"});
  // The same 40 points said to be in a frame 4x larger than the one they were measured in.
  SparsePoints small_frame = a.sparse;
  small_frame.frame = {480, 640};
  const DepthEstimate corner = estimator.Estimate(a.left, small_frame);
  ASSERT_EQ(corner.warnings.size(), 1u);
  EXPECT_NE(corner.warnings[0].find("all 40 points lie in the top-left"), std::string::npos) << corner.warnings[0];
  EXPECT_NE(corner.warnings[0].find("SparsePoints.frame = {"), std::string::npos) << corner.warnings[0];
  SparsePoints some_mm = a.sparse;
  for (size_t i = 0; i < 25; ++i) some_mm.points[i].depth_m *= 1000;  // most: then it is worth a word
  const DepthEstimate mm = estimator.Estimate(a.left, some_mm);
  ASSERT_EQ(mm.warnings.size(), 1u);
  EXPECT_NE(mm.warnings[0].find("25 of 40 depths are at or above 12 m"), std::string::npos) << mm.warnings[0];
  EXPECT_NE(mm.warnings[0].find("SparsePoint.depth_m is metres"), std::string::npos) << mm.warnings[0];
}

// The alignment's options are the estimator's: a narrower valid range drops the points beyond it.
TEST(DepthEstimator, AlignmentOptionsAreReachable) {
  const BenchmarkInput a = SyntheticBenchmarkInput({120, 160}, 40, 1);
  DepthEstimator& estimator = SharedEstimator();
  const DepthEstimate all = estimator.Estimate(a.left, a.sparse);
  float median_depth = 0;
  {
    std::vector<float> d;
    for (const SparsePoint& p : a.sparse.points) d.push_back(p.depth_m);
    std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
    median_depth = d[d.size() / 2];
  }
  long long nearer = 0;
  for (const SparsePoint& p : a.sparse.points) nearer += p.depth_m < median_depth;
  DepthEstimatorOptions o = SmallRandom();
  o.alignment.max_depth_m = median_depth;
  torch::manual_seed(0);
  DepthEstimator narrow(o);
  const DepthEstimate part = narrow.Estimate(a.left, a.sparse);
  EXPECT_EQ(all.alignment.points_used, 40);
  EXPECT_EQ(part.alignment.points_used, nearer);
  EXPECT_GT(part.alignment.rejected_range, 0);
  o.alignment.min_depth_m = -1;
  EXPECT_THROW(o.Check(), Error);
}

// Moving an estimator keeps its model (std::optional, containers).
TEST(DepthEstimator, IsMovable) {
  static_assert(std::is_nothrow_move_constructible_v<DepthEstimator>);
  static_assert(std::is_nothrow_move_assignable_v<DepthEstimator>);
  DepthEstimatorOptions o;
  o.weight_free = true;
  o.preprocess.fixed_size = {60, 80};
  DepthEstimator first(o);
  const BenchmarkInput in = SyntheticBenchmarkInput({120, 160}, 40, 3);
  const DepthEstimate before = first.Estimate(in.left, in.sparse);
  std::vector<DepthEstimator> held;
  held.push_back(std::move(first));
  EXPECT_EQ(held[0].Estimate(in.left, in.sparse).depth.depth_m, before.depth.depth_m);
}

// Several threads on one estimator: the network calls take turns, the results are those of one thread.
TEST(DepthEstimator, ConcurrentCallsOnOneEstimatorGiveTheSerialResults) {
  DepthEstimator& estimator = SharedEstimator();
  const BenchmarkInput a = SyntheticBenchmarkInput({120, 160}, 40, 1);
  const DepthEstimate serial = estimator.Estimate(a.left, a.sparse);
  std::vector<DepthEstimate> results(3);
  std::vector<std::thread> threads;
  for (auto& r : results) threads.emplace_back([&] { r = estimator.Estimate(a.left, a.sparse); });
  for (auto& t : threads) t.join();
  for (const auto& r : results) EXPECT_EQ(r.depth.depth_m, serial.depth.depth_m);
}

// Depths outside the alignment's valid range (0.1 < d < 12 m) are not used by it, nor as σ's support: adding a
// millimetre-like 500 and a driver's 1e30 changes neither the depth nor σ (σ grew 20x before).
TEST(DepthEstimator, OutOfRangeDepthsAreNoConfidenceSupport) {
  DepthEstimator& estimator = SharedEstimator();
  const BenchmarkInput a = SyntheticBenchmarkInput({120, 160}, 40, 1);
  SparsePoints polluted = a.sparse;
  // Where no real point is near (a shared raster pixel would drop the real one and change the alignment).
  const auto free_at = [&](float u, float v) {
    for (const SparsePoint& p : a.sparse.points) {
      if (std::abs(p.u - u) < 3 && std::abs(p.v - v) < 3) return false;
    }
    return true;
  };
  for (float depth : {500.0f, 1e30f}) {
    for (float u = 5.5f; u < 160; u += 7) {
      if (!free_at(u, depth > 1000 ? 100.5f : 60.5f)) continue;
      polluted.points.push_back({u, depth > 1000 ? 100.5f : 60.5f, depth});
      break;
    }
  }
  ASSERT_EQ(polluted.size(), a.sparse.size() + 2);
  const DepthEstimate clean = estimator.Estimate(a.left, a.sparse), dirty = estimator.Estimate(a.left, polluted);
  EXPECT_EQ(dirty.alignment.points_used, clean.alignment.points_used);
  EXPECT_EQ(dirty.depth.depth_m, clean.depth.depth_m);
  ASSERT_EQ(dirty.sigma.size, clean.sigma.size);
  EXPECT_EQ(dirty.sigma.depth_m, clean.sigma.depth_m);
}

// Two laser spots and a camera: stage 1 takes the laser formula (mode kLaser, t = 0) instead of least squares.
TEST(DepthEstimator, LaserCameraSelectsTheLaserAlignment) {
  DepthEstimator& estimator = SharedEstimator();
  const BenchmarkInput a = SyntheticBenchmarkInput({120, 160}, 40, 1);
  SparsePoints spots;
  spots.frame = a.left.size;
  spots.points = {{60.5f, 60.5f, 1.5f}, {100.5f, 60.5f, 1.5f}};
  FrameOptions frame;
  Intrinsics k;
  k.fx = k.fy = 150;
  k.cx = 79.5;
  k.cy = 59.5;
  k.size = a.left.size;
  frame.laser_camera = k;
  const DepthEstimate laser = estimator.Estimate(a.left, spots, frame);
  EXPECT_EQ(laser.alignment.mode, AlignmentMode::kLaser) << laser.alignment.reason;
  EXPECT_EQ(laser.alignment.shift, 0.0);
  // s = ((u2 − cx)/(fx·z2) − (u1 − cx)/(fx·z1)) / B: twice the baseline, half the scale, twice the depth.
  FrameOptions wide = frame;
  wide.laser.baseline_m = 2 * frame.laser.baseline_m;
  const DepthEstimate wider = estimator.Estimate(a.left, spots, wide);
  EXPECT_NEAR(wider.alignment.scale, laser.alignment.scale / 2, 1e-6 * laser.alignment.scale);
  // The batch shares one laser setting; the weight-free mode has no relative depth to scale.
  EXPECT_THROW(estimator.EstimateBatch({a.left, a.left}, {spots, spots}, {frame, wide}), Error);
  DepthEstimatorOptions wf;
  wf.weight_free = true;
  wf.preprocess.fixed_size = {60, 80};
  DepthEstimator weight_free(wf);
  testing::ExpectErrorContaining([&] { weight_free.Estimate(a.left, spots, frame); },
                                 {"FrameOptions.laser_camera needs the networks"});
  const DepthEstimate ls = estimator.Estimate(a.left, spots);
  EXPECT_NE(ls.alignment.mode, AlignmentMode::kLaser);
  EXPECT_EQ(ls.alignment.reason.find("laser"), std::string::npos) << ls.alignment.reason;
  // A batch may not mix laser and least-squares frames.
  EXPECT_THROW(estimator.EstimateBatch({a.left, a.left}, {spots, spots}, {frame, FrameOptions{}}), Error);
}

// A library leaves its host process alone unless asked: no thread-count change by default.
TEST(DepthEstimator, DoesNotChangeProcessSettingsByDefault) {
  const int before = torch::get_num_threads();
  DepthEstimatorOptions o;
  EXPECT_EQ(o.num_threads, 0);
  EXPECT_FALSE(o.retain_freed_memory);
  o.random_weights = true;
  o.preprocess.fixed_size = {112, 140};
  torch::set_num_threads(1);
  { DepthEstimator e(o); }
  EXPECT_EQ(torch::get_num_threads(), 1);
  torch::set_num_threads(before);
}

TEST(DepthEstimator, RejectsBadBatchesAndConflictingWeights) {
  DepthEstimator& estimator = SharedEstimator();
  const BenchmarkInput a = SyntheticBenchmarkInput({120, 160}, 10, 1);
  EXPECT_THROW(estimator.EstimateBatch({}, {}), Error);
  EXPECT_THROW(estimator.EstimateBatch({a.left, a.left}, {a.sparse}), Error);
  DepthEstimatorOptions o = SmallRandom();
  o.hashinit_table = "keys.tsv";
  EXPECT_THROW(o.Check(), Error);
  o.random_weights = false;
  EXPECT_THROW(DepthEstimator{o}, Error);  // the table does not exist: the error names it
}

// CUDA graphs are a CUDA-only replay: asking for them on the CPU (or in a build without them) is an error that
// says so, not a silent eager run. (Graphs vs eager on CUDA: nn/cuda_graph_test.cc.)
TEST(DepthEstimator, CudaGraphsOnTheCpuAreRefused) {
  DepthEstimatorOptions o = SmallRandom();
  o.cuda_graphs = true;
  testing::ExpectErrorContaining([&] { o.Check(); },
                                 {"cuda_graphs (--cuda-graphs) needs a CUDA device, got 'cpu'"});
  o.device = "cuda";
  if (!CudaAvailable()) {
    testing::ExpectErrorContaining([&] { o.Check(); }, {"device 'cuda' requested but this LibTorch build"});
  } else if (!CudaGraphsBuilt()) {
    testing::ExpectErrorContaining([&] { o.Check(); }, {"this build has no CUDA graph support"});
  } else {
    EXPECT_NO_THROW(o.Check());
  }
}

// Hashinit weights are the 336x448 architecture's: at another network size the error names both sizes.
TEST(DepthEstimator, HashinitAtAnotherNetworkSizeNamesBothSizes) {
  SPADE_REQUIRE_SHARED();
  DepthEstimatorOptions o;
  o.hashinit_table = testing::FixturePath("spade_keys.tsv");
  o.preprocess.fixed_size = {280, 378};
  testing::ExpectErrorContaining([&] { DepthEstimator estimator(o); },
                                 {"spade_keys.tsv (hashinit): made for a network input of about 336x448",
                                  "this model is for 280x378 (--size / network_size)"});
}

// No networks, no weights: the edge-aware completion at the network size, upsampled to the image, with σ.
TEST(DepthEstimator, WeightFreeModeNeedsNoWeightsAndReturnsConfidence) {
  DepthEstimatorOptions o;
  o.weight_free = true;
  o.preprocess.fixed_size = {60, 80};
  DepthEstimator estimator(o);
  EXPECT_EQ(estimator.stage2(), Stage2Method::kEdgeAwareCompletion);
  EXPECT_FALSE(estimator.HasRefinement());
  EXPECT_NE(estimator.WeightsSummary().find("no weights"), std::string::npos);
  const BenchmarkInput in = SyntheticBenchmarkInput({120, 160}, 40, 3);
  const DepthEstimate e = estimator.Estimate(in.left, in.sparse);
  EXPECT_EQ(e.stage2, Stage2Method::kEdgeAwareCompletion);
  EXPECT_EQ(e.alignment.mode, AlignmentMode::kNone);  // nothing aligned, and not "degenerate"
  EXPECT_STREQ(AlignmentModeName(e.alignment.mode), "none");
  ASSERT_EQ(e.depth.size, (ImageSize{120, 160}));
  ASSERT_EQ(e.sigma.size, e.depth.size);
  EXPECT_EQ(e.depth.NumValid(), 120 * 160);
  float lo = 1e9f, hi = 0;
  for (const SparsePoint& p : in.sparse.points) lo = std::min(lo, p.depth_m), hi = std::max(hi, p.depth_m);
  for (size_t i = 0; i < e.depth.depth_m.size(); ++i) {
    ASSERT_TRUE(e.sigma.valid[i]);
    EXPECT_GT(e.sigma.depth_m[i], 0.0f);
    // A convex combination of the samples in ln depth cannot leave their range by much.
    EXPECT_GE(e.depth.depth_m[i], 0.95f * lo);
    EXPECT_LE(e.depth.depth_m[i], 1.05f * hi);
  }
  EXPECT_GT(e.sparse_pixels, 0);
  // Network paths return σ too.
  const DepthEstimate n = SharedEstimator().Estimate(in.left, in.sparse);
  ASSERT_EQ(n.sigma.size, n.depth.size);
  EXPECT_GT(n.sigma.NumValid(), n.depth.NumValid() / 2);
  // No points inside the image: an error, not a map of zeros.
  SparsePoints outside;
  outside.frame = {120, 160};
  outside.points.push_back({-50.0f, -50.0f, 2.0f});
  EXPECT_THROW(estimator.Estimate(in.left, outside), Error);
  // Depths outside the valid range (a millimetre slip, a broken driver's 1e30) are not used, as by the
  // network's alignment: the output is that of the points without them.
  SparsePoints with_outliers = in.sparse;
  with_outliers.points.push_back({80.5f, 60.5f, 1500.0f});
  with_outliers.points.push_back({20.5f, 100.5f, 1e30f});
  with_outliers.points.push_back({140.5f, 10.5f, 0.05f});
  const DepthEstimate w = estimator.Estimate(in.left, with_outliers);
  EXPECT_EQ(w.alignment.rejected_range, 3);
  EXPECT_EQ(w.depth.depth_m, e.depth.depth_m);
  SparsePoints all_far = in.sparse;
  for (SparsePoint& p : all_far.points) p.depth_m *= 1000;  // millimetres
  EXPECT_THROW(estimator.Estimate(in.left, all_far), Error);
  // weight_free excludes weights, and stage 2 'edge-aware' is only the weight_free mode.
  o.random_weights = true;
  EXPECT_THROW(o.Check(), Error);
  DepthEstimatorOptions s;
  s.random_weights = true;
  s.stage2 = Stage2Method::kEdgeAwareCompletion;
  EXPECT_THROW(s.Check(), Error);
}

}  // namespace
}  // namespace spade
