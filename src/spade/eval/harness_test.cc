#include "spade/eval/harness.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>

#include "spade/eval/sampling.h"
#include "spade/eval/sweep_plot.h"
#include "spade/io/depth_io.h"
#include "spade/io/frame_list.h"
#include "spade/io/sparse_io.h"
#include "spade/testing/testing.h"
#include "spade/util/atomic_file.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

// A test-only method: nearest sparse point (brute force) on a coarse 60x80 grid, which the harness then
// upsamples to the ground-truth size. It stands in for the geometry baselines to exercise the harness.
class CoarseNearest : public DepthMethod {
 public:
  std::string Name() const override { return "test_nn"; }
  DepthMap Predict(const EvalFrame& frame) override {
    const ImageSize size{60, 80};
    const SparsePoints pts = frame.sparse.ScaledTo(size);
    DepthMap out(size);
    for (int r = 0; r < size.height; ++r) {
      for (int c = 0; c < size.width; ++c) {
        double best = std::numeric_limits<double>::infinity();
        float depth = 0;
        for (const SparsePoint& p : pts.points) {
          const double du = p.u - (c + 0.5), dv = p.v - (r + 0.5);
          const double d2 = du * du + dv * dv;
          if (d2 < best) best = d2, depth = p.depth_m;
        }
        out.Set(r, c, depth);
      }
    }
    last_ = out;
    return out;
  }
  static DepthMap last_;
};
DepthMap CoarseNearest::last_;

// Writes each prediction of the wrapped method to <dir>/<id>.npy.
class Recording : public DepthMethod {
 public:
  explicit Recording(std::string dir) : dir_(std::move(dir)) {}
  std::string Name() const override { return "test_nn"; }
  DepthMap Predict(const EvalFrame& frame) override {
    DepthMap d = inner_.Predict(frame);
    WriteDepth(dir_ + "/" + frame.id + ".npy", d);
    return d;
  }

 private:
  CoarseNearest inner_;
  std::string dir_;
};

void RegisterTestMethods(const std::string& record_dir) {
  RegisterDepthMethod("test_nn", [](const MethodOptions&) { return std::make_unique<CoarseNearest>(); });
  RegisterDepthMethod("test_nn_record",
                      [record_dir](const MethodOptions&) { return std::make_unique<Recording>(record_dir); });
}

// The FLSea frame of the fixtures: image, ground truth, sparse CSV (240x320 frame).
struct FlseaFiles {
  std::string rgb, gt, csv;
};
FlseaFiles FixtureFrameFiles() {
  const std::string id = "16233044541765633", dir = testing::FlseaDir();
  return {dir + "/rgb/" + id + ".tiff", dir + "/gt_depth/" + id + "_SeaErra_abs_depth.tif",
          dir + "/sparse_csv/" + id + "_features.csv"};
}

EvalOptions FlseaOptions(const std::string& method) {
  EvalOptions o;
  o.list = testing::FlseaDir() + "/list.txt";
  o.sparse_frame = ImageSize{240, 320};
  MethodOptions m;
  m.name = method;
  o.methods = {m};
  return o;
}

TEST(Harness, FlseaNearestNeighbourUsesAllFifteenFramesAndWritesOutputs) {
  SPADE_REQUIRE_SHARED();
  const std::string tmp = testing::TempDir();
  RegisterTestMethods(tmp);
  EvalOptions o = FlseaOptions("test_nn");
  o.out_dir = tmp + "/out";
  long long calls = 0;
  const EvalResult r = RunEvaluation(o, [&](long long done, long long total, const std::string&) {
    ++calls;
    EXPECT_EQ(total, 15);
    EXPECT_EQ(done, calls);
  });
  EXPECT_EQ(calls, 15);
  ASSERT_EQ(r.runs.size(), 1u);
  EXPECT_EQ(r.runs[0].frames.size(), 15u);
  EXPECT_TRUE(r.runs[0].skipped.empty());
  ASSERT_EQ(r.runs[0].summary.size(), 3u);
  EXPECT_EQ(r.runs[0].summary[0].frames, 15);
  for (const MetricInfo& m : AllMetrics()) EXPECT_TRUE(std::isfinite(r.runs[0].summary[0].mean.*(m.field))) << m.key;
  // Nearest-neighbour from the ground-truth-sampled points is a coarse but real estimate.
  EXPECT_GT(r.runs[0].summary[0].mean.mae, 0.01);
  EXPECT_LT(r.runs[0].summary[0].mean.mae, 2.0);

  std::ifstream in(o.out_dir + "/metrics.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("frames_listed"), 15);
  const nlohmann::json& run = j.at("runs").at(0);
  EXPECT_EQ(run.at("method"), "test_nn");
  EXPECT_EQ(run.at("frames_used"), 15);
  EXPECT_TRUE(run.at("frames_skipped").empty());
  for (const char* range : {"10", "5", "2"}) {
    const nlohmann::json& rj = run.at("ranges").at(range);
    for (const MetricInfo& m : AllMetrics()) EXPECT_TRUE(std::isfinite(rj.at(m.key).get<double>())) << m.key;
  }
  EXPECT_DOUBLE_EQ(run.at("ranges").at("10").at("mae").get<double>(), r.runs[0].summary[0].mean.mae);
  const std::string md = ReadFileToString(o.out_dir + "/metrics.md");
  EXPECT_NE(md.find("| test_nn | all points | 15 |"), std::string::npos) << md;
  const std::string csv = ReadFileToString(o.out_dir + "/frames.csv");
  // Header + one row per (frame, range) evaluated; some frames have no ground truth under 2 m.
  size_t evaluated = 0;
  for (const FrameMetrics& fm : r.runs[0].frames)
    for (const RangeErrors& re : fm.ranges) evaluated += re.evaluated;
  EXPECT_EQ(r.runs[0].summary[2].frames, static_cast<long long>(evaluated) - 30);
  EXPECT_EQ(Split(Trim(csv), '\n').size(), 1u + evaluated);
}

TEST(Harness, FilesMethodReproducesTheMethodItRead) {
  SPADE_REQUIRE_SHARED();
  const std::string tmp = testing::TempDir();
  const std::string pred_dir = tmp + "/pred";
  CreateDirectories(pred_dir);
  RegisterTestMethods(pred_dir);
  EvalOptions o = FlseaOptions("test_nn_record");
  o.max_frames = 5;
  const EvalResult direct = RunEvaluation(o);
  EvalOptions f = FlseaOptions("files");
  f.max_frames = 5;
  f.methods[0].pred_dir = pred_dir;
  const EvalResult read = RunEvaluation(f);
  ASSERT_EQ(read.runs[0].frames.size(), 5u);
  for (size_t r = 0; r < 3; ++r) {
    for (const MetricInfo& m : AllMetrics()) {
      EXPECT_EQ(read.runs[0].summary[r].mean.*(m.field), direct.runs[0].summary[r].mean.*(m.field)) << m.key;
    }
  }
  EXPECT_EQ(read.runs[0].method, "files");
  // A frame without a prediction file fails alone, with an error naming the folder and the frame.
  f.max_frames = 6;
  const EvalResult missing = RunEvaluation(f);
  EXPECT_EQ(missing.runs[0].frames.size(), 5u);
  ASSERT_EQ(missing.runs[0].failed.size(), 1u);
  EXPECT_NE(missing.runs[0].failed[0].reason.find("no prediction for frame"), std::string::npos)
      << missing.runs[0].failed[0].reason;
  EXPECT_NE(missing.runs[0].failed[0].reason.find(pred_dir), std::string::npos) << missing.runs[0].failed[0].reason;
  EXPECT_NE(missing.runs[0].failed[0].reason.find("_depth.npy"), std::string::npos) << missing.runs[0].failed[0].reason;
  EXPECT_TRUE(read.warnings.empty()) << read.warnings[0];  // metres: nothing to say about the unit
}

// `spade infer --list --out-dir` writes <id>_depth.<ext>: "files" reads those too, <id>.<ext> first when both exist.
TEST(Harness, FilesMethodFindsWhatInferWrites) {
  const std::string dir = testing::TempDir() + "/infer_out";
  CreateDirectories(dir);
  const std::string infer_named = dir + "/f_depth.npy";
  WriteFloatMapNpy(infer_named, ImageSize{2, 2}, std::vector<float>(4, 1.0f));
  EXPECT_EQ(FindPredictionFile(dir, "f"), infer_named);
  WriteFloatMapNpy(dir + "/f.tif", ImageSize{2, 2}, std::vector<float>(4, 1.0f));
  EXPECT_EQ(FindPredictionFile(dir, "f"), dir + "/f.tif");
  WriteFloatMapNpy(dir + "/g_depth.npy", ImageSize{2, 2}, std::vector<float>(4, 1.0f));
  WriteFloatMapNpy(dir + "/g_depth.pfm", ImageSize{2, 2}, std::vector<float>(4, 1.0f));
  testing::ExpectErrorContaining([&] { FindPredictionFile(dir, "g"); }, {"several predictions for frame g"});
  testing::ExpectErrorContaining([&] { FindPredictionFile(dir, "h"); },
                                 {dir, "no prediction for frame h", "h.npy/.tif/.tiff/.png/.pfm/.exr",
                                  "h_depth.npy/.tif/.tiff/.png/.pfm/.exr"});
}

// Predictions in millimetres read as metres score nonsense (MAE in the thousands of metres): one warning per
// method, naming the fix, whatever the number of frames or samplings.
TEST(Harness, FilesMethodWarnsOnceAboutPredictionsInMillimetres) {
  SPADE_REQUIRE_SHARED();
  const std::string tmp = testing::TempDir();
  const std::string pred_dir = tmp + "/pred_m";
  CreateDirectories(pred_dir);
  RegisterTestMethods(pred_dir);
  EvalOptions o = FlseaOptions("test_nn_record");
  o.max_frames = 3;
  RunEvaluation(o);
  const std::string mm_dir = tmp + "/pred_mm";
  CreateDirectories(mm_dir);
  for (const FrameEntry& e : ReadFrameList(o.list)) {
    if (!FileExists(pred_dir + "/" + e.id + ".npy")) continue;
    const DepthMap metres = ReadDepth(pred_dir + "/" + e.id + ".npy");
    std::vector<float> mm = metres.depth_m;
    for (float& d : mm) d *= 1000;
    WriteFloatMapNpy(mm_dir + "/" + e.id + ".npy", metres.size, mm);
  }
  EvalOptions f = FlseaOptions("files");
  f.max_frames = 3;
  f.sweep = "points";
  f.sweep_points = {100, 50};
  f.methods[0].pred_dir = mm_dir;
  const EvalResult r = RunEvaluation(f);
  ASSERT_EQ(r.runs.size(), 2u);
  EXPECT_EQ(r.runs[0].frames.size(), 3u);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find(mm_dir + ": predictions look like millimetres (median prediction / ground truth = "),
            std::string::npos)
      << r.warnings[0];
  EXPECT_NE(r.warnings[0].find("use --pred-unit mm (16-bit files) or --pred-scale 0.001"), std::string::npos)
      << r.warnings[0];
  // Read with the scale it names: metres again, nothing to say.
  f.methods[0].pred_read.scale = 0.001f;
  EXPECT_TRUE(RunEvaluation(f).warnings.empty());
  // Far too small (kilometres): the power of ten that would fix it.
  f.methods[0].pred_read.scale = 1e-6f;
  const EvalResult km = RunEvaluation(f);
  ASSERT_EQ(km.warnings.size(), 1u);
  EXPECT_NE(km.warnings[0].find("predictions are not in metres"), std::string::npos) << km.warnings[0];
  EXPECT_NE(km.warnings[0].find("--pred-scale 1000"), std::string::npos) << km.warnings[0];
}

TEST(Harness, SkippedFramesRecordTheirReason) {
  SPADE_REQUIRE_SHARED();
  const std::string tmp = testing::TempDir();
  RegisterTestMethods(tmp);
  const FlseaFiles f = FixtureFrameFiles();
  const std::string &rgb = f.rgb, &gt = f.gt, &csv = f.csv;
  // Sparse points all deeper than 18 m; ground truth all 30 m; ground truth all zero (unreadable).
  WriteBytesAtomically(tmp + "/deep.csv", "row,column,depth\n10,10,25\n20,30,40\n");
  WriteDepth(tmp + "/far.npy", DepthMap::FromMetres(ImageSize{4, 4}, std::vector<float>(16, 30.0f)));
  WriteFloatMapNpy(tmp + "/zero.npy", ImageSize{4, 4}, std::vector<float>(16, 0.0f));
  std::filesystem::create_directories(tmp + "/a");
  std::filesystem::create_directories(tmp + "/b");
  std::filesystem::create_directories(tmp + "/c");
  std::filesystem::create_directories(tmp + "/d");
  std::filesystem::copy_file(rgb, tmp + "/a/deep_sparse.tiff");
  std::filesystem::copy_file(rgb, tmp + "/b/far_gt.tiff");
  std::filesystem::copy_file(rgb, tmp + "/c/zero_gt.tiff");
  std::filesystem::copy_file(rgb, tmp + "/d/transposed_gt.tiff");
  std::filesystem::create_directories(tmp + "/e");
  std::filesystem::copy_file(rgb, tmp + "/e/stretched_gt.tiff");
  // A square crop of the ground truth (1.59x off the image's aspect): scored stretched, and said once.
  WriteDepth(tmp + "/square.npy", DepthMap::FromMetres(ImageSize{400, 400}, std::vector<float>(400 * 400, 2.0f)));
  // Ground truth of the image's size transposed: resized onto the image it scored 0.42 m MAE, silently.
  WriteDepth(tmp + "/transposed.npy", DepthMap::FromMetres(ImageSize{968, 608}, std::vector<float>(968 * 608, 2.0f)));
  WriteBytesAtomically(tmp + "/list.txt", rgb + " " + gt + " " + csv + "\n" +                         //
                                              "a/deep_sparse.tiff " + gt + " deep.csv\n" +              //
                                              "b/far_gt.tiff far.npy " + csv + "\n" +                   //
                                              "c/zero_gt.tiff zero.npy " + csv + "\n" +                 //
                                              "d/transposed_gt.tiff transposed.npy " + csv + "\n" +    //
                                              "e/stretched_gt.tiff square.npy " + csv + "\n");
  EvalOptions o;
  o.list = tmp + "/list.txt";
  o.sparse_frame = {240, 320};  // FLSea's CSVs
  MethodOptions m;
  m.name = "test_nn";
  o.methods = {m};
  o.out_dir = tmp + "/out";
  const EvalResult r = RunEvaluation(o);
  ASSERT_EQ(r.runs[0].frames.size(), 2u);
  ASSERT_EQ(r.runs[0].skipped.size(), 4u);
  // The 4x4 far.npy is as far off, but skipped: not counted.
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_EQ(r.warnings[0], tmp + "/square.npy: the 400x400 ground truth on the 608x968 image: aspect ratios 1 and "
                                 "0.628 (height / width) differ 1.59x, so the ground truth is stretched unevenly: "
                                 "scored anyway; is it a crop of the image's ground truth?")
      << r.warnings[0];
  EXPECT_EQ(r.runs[0].skipped[0].id, "deep_sparse");
  EXPECT_NE(r.runs[0].skipped[0].reason.find("no sparse point in [0.1, 18] m (of 2)"), std::string::npos)
      << r.runs[0].skipped[0].reason;
  EXPECT_EQ(r.runs[0].skipped[1].id, "far_gt");
  EXPECT_NE(r.runs[0].skipped[1].reason.find("no ground truth in [0.1, 18] m"), std::string::npos)
      << r.runs[0].skipped[1].reason;
  EXPECT_EQ(r.runs[0].skipped[2].id, "zero_gt");
  EXPECT_NE(r.runs[0].skipped[2].reason.find("ground truth unusable"), std::string::npos) << r.runs[0].skipped[2].reason;
  EXPECT_EQ(r.runs[0].skipped[3].id, "transposed_gt");
  EXPECT_NE(r.runs[0].skipped[3].reason.find("ground truth unusable: the 968x608 ground truth on the 608x968 image"),
            std::string::npos)
      << r.runs[0].skipped[3].reason;
  std::ifstream in(o.out_dir + "/metrics.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("runs").at(0).at("frames_used"), 2);
  EXPECT_EQ(j.at("runs").at(0).at("frames_skipped").size(), 4u);
  EXPECT_EQ(j.at("runs").at(0).at("frames_skipped").at(1).at("id"), "far_gt");
}

// Ground truth as 16-bit millimetres: skipped without its unit (the reader refuses to guess), scored with it as
// the float file (to the millimetre rounding).
TEST(Harness, IntegerGroundTruthIsReadInTheGivenUnit) {
  SPADE_REQUIRE_SHARED();
  const std::string tmp = testing::TempDir();
  RegisterTestMethods(tmp);
  const FlseaFiles f = FixtureFrameFiles();
  const std::string &rgb = f.rgb, &gt = f.gt, &csv = f.csv;
  WriteDepth(tmp + "/gt_mm.png", ReadDepth(gt), DepthEncoding::kMillimetresU16);
  WriteBytesAtomically(tmp + "/float.txt", rgb + " " + gt + " " + csv + "\n");
  WriteBytesAtomically(tmp + "/mm.txt", rgb + " gt_mm.png " + csv + "\n");
  EvalOptions o;
  o.sparse_frame = {240, 320};
  MethodOptions m;
  m.name = "test_nn";
  o.methods = {m};
  o.list = tmp + "/float.txt";
  const EvalResult reference = RunEvaluation(o);
  ASSERT_EQ(reference.runs[0].frames.size(), 1u);
  o.list = tmp + "/mm.txt";
  const EvalResult unknown = RunEvaluation(o);
  ASSERT_EQ(unknown.runs[0].skipped.size(), 1u);
  EXPECT_NE(unknown.runs[0].skipped[0].reason.find("gt_mm.png"), std::string::npos)
      << unknown.runs[0].skipped[0].reason;
  o.gt_encoding = DepthEncoding::kMillimetresU16;
  const EvalResult mm = RunEvaluation(o);
  ASSERT_EQ(mm.runs[0].frames.size(), 1u);
  const double mae = mm.runs[0].frames[0].ranges.at(0).errors.mae;
  const double want = reference.runs[0].frames[0].ranges.at(0).errors.mae;
  EXPECT_NEAR(mae, want, 1e-3) << "float GT " << want;
}

TEST(Harness, PointSweepSubsetsAreSeededAndPlotted) {
  SPADE_REQUIRE_SHARED();
  const std::string csv = testing::FlseaDir() + "/sparse_csv/16233044541765633_features.csv";
  const SparsePoints all = ReadSparsePoints(csv, ImageSize{240, 320});
  SparseSampling s{50, ""};
  std::string reason;
  const SparsePoints a = SampleSparsePoints(all, DepthMap(), s, "f", nullptr, &reason);
  const SparsePoints b = SampleSparsePoints(all, DepthMap(), s, "f", nullptr, &reason);
  const SparsePoints c = SampleSparsePoints(all, DepthMap(), s, "g", nullptr, &reason);
  ASSERT_EQ(a.size(), 50u);
  EXPECT_TRUE(reason.empty());
  bool same = true, differs = false;
  for (size_t i = 0; i < a.size(); ++i) {
    same &= a.points[i].u == b.points[i].u && a.points[i].v == b.points[i].v;
    differs |= a.points[i].u != c.points[i].u;
  }
  EXPECT_TRUE(same);     // same seed and frame: same subset
  EXPECT_TRUE(differs);  // another frame id: another subset
  EXPECT_EQ(SampleSparsePoints(all, DepthMap(), SparseSampling{100000, ""}, "f", nullptr, &reason).size(), all.size());

  const std::string tmp = testing::TempDir();
  RegisterTestMethods(tmp);
  EvalOptions o = FlseaOptions("test_nn");
  o.max_frames = 2;
  o.sweep = "points";
  o.out_dir = tmp + "/sweep";
  const EvalResult r = RunEvaluation(o);
  ASSERT_EQ(r.runs.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(r.runs[i].sampling.points, o.sweep_points[i]);
    for (long long n : r.runs[i].frame_points) EXPECT_LE(n, o.sweep_points[i]);
  }
  EXPECT_EQ(r.runs[3].frame_points[0], 10);
  if (SweepPlotAvailable()) {
    EXPECT_TRUE(FileExists(o.out_dir + "/sweep.png"));
    EXPECT_GT(ReadFileToString(o.out_dir + "/sweep.png").size(), 1000u);
  }
}

// A method that throws a non-spade exception on every second frame: those frames are recorded as failed with
// the message, and the run goes on over the rest.
class FailsEverySecondFrame : public DepthMethod {
 public:
  std::string Name() const override { return "test_flaky"; }
  DepthMap Predict(const EvalFrame& frame) override {
    if (calls_++ % 2 == 1) throw std::bad_alloc();
    return inner_.Predict(frame);
  }

 private:
  int calls_ = 0;
  CoarseNearest inner_;
};

TEST(Harness, AFrameThatThrowsAnyExceptionFailsAloneAndTheRunGoesOn) {
  SPADE_REQUIRE_SHARED();
  RegisterDepthMethod("test_flaky", [](const MethodOptions&) { return std::make_unique<FailsEverySecondFrame>(); });
  EvalOptions o = FlseaOptions("test_flaky");
  o.max_frames = 4;
  o.out_dir = testing::TempDir() + "/flaky";
  const EvalResult r = RunEvaluation(o);
  const EvalRun& run = r.runs[0];
  EXPECT_EQ(run.frames.size(), 2u);
  ASSERT_EQ(run.failed.size(), 2u);
  EXPECT_FALSE(run.failed[0].id.empty());
  EXPECT_NE(run.failed[0].reason.find("bad_alloc"), std::string::npos) << run.failed[0].reason;
  const auto json = nlohmann::json::parse(ReadFileToString(o.out_dir + "/metrics.json"));
  EXPECT_EQ(json.at("runs")[0].at("frames_failed").size(), 2u);
}

// The sparse frame defaults to each image's size (as in `spade infer`): FLSea's 240x320 CSVs then draw one warning
// for the run naming the fix; missing files fail at once, naming the folder paths resolve against.
TEST(Harness, DefaultFrameIsTheImageAndMisfitsAndMissingFilesAreSaidOnce) {
  SPADE_REQUIRE_SHARED();
  const std::string tmp = testing::TempDir();
  RegisterTestMethods(tmp);
  EvalOptions o = FlseaOptions("test_nn");
  o.sparse_frame = ImageSize{};
  o.max_frames = 2;
  EvalResult r = RunEvaluation(o);
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("top-left"), std::string::npos) << r.warnings[0];
  EXPECT_NE(r.warnings[0].find("--sparse-frame 240x320"), std::string::npos) << r.warnings[0];
  EXPECT_NE(r.warnings[0].find("(and the same on 1 more of the 2 frames)"), std::string::npos) << r.warnings[0];
  o.sparse_frame = ImageSize{240, 320};
  EXPECT_TRUE(RunEvaluation(o).warnings.empty());

  EvalOptions missing = FlseaOptions("test_nn");
  missing.root = tmp + "/nowhere";
  testing::ExpectErrorContaining([&] { RunEvaluation(missing); },
                                 {"15 of 15 frames name files that do not exist", tmp + "/nowhere/rgb/",
                                  "resolved against --root '" + tmp + "/nowhere'"});
  const std::string id = "16233044541765633";
  WriteFloatMapNpy(tmp + "/sparse.npy", ImageSize{4, 4}, std::vector<float>(16, 2.0f));
  WriteBytesAtomically(tmp + "/image_sparse.txt", testing::FlseaDir() + "/rgb/" + id + ".tiff " +
                                                      testing::FlseaDir() + "/gt_depth/" + id +
                                                      "_SeaErra_abs_depth.tif sparse.npy\n");
  EvalOptions image = FlseaOptions("test_nn");
  image.list = tmp + "/image_sparse.txt";
  testing::ExpectErrorContaining([&] { RunEvaluation(image); },
                                 {tmp + "/sparse.npy", "--sparse-frame 240x320 applies to text point files only"});
}

// A test-only method with a confidence model: CoarseNearest's depth and σ = 0.05 m + 5 % of the depth on the same
// coarse grid (the harness resizes both), invalid in the top-left coarse pixel.
class CoarseNearestWithSigma : public DepthMethod {
 public:
  std::string Name() const override { return "test_sigma"; }
  DepthMap Predict(const EvalFrame& frame) override { return inner_.Predict(frame); }
  DepthMap PredictWithConfidence(const EvalFrame& frame, DepthMap* sigma_m) override {
    DepthMap d = inner_.Predict(frame);
    *sigma_m = DepthMap(d.size);
    for (size_t i = 0; i < d.depth_m.size(); ++i) {
      sigma_m->depth_m[i] = 0.05f + 0.05f * d.depth_m[i];
      sigma_m->valid[i] = i != 0;
    }
    return d;
  }

 private:
  CoarseNearest inner_;
};

TEST(Harness, MethodsWithSigmaGetConfidenceScoresAndOthersNone) {
  SPADE_REQUIRE_SHARED();
  const std::string tmp = testing::TempDir();
  RegisterTestMethods(tmp);
  RegisterDepthMethod("test_sigma", [](const MethodOptions&) { return std::make_unique<CoarseNearestWithSigma>(); });
  EvalOptions o = FlseaOptions("test_nn");
  MethodOptions with_sigma;
  with_sigma.name = "test_sigma";
  o.methods.push_back(with_sigma);
  o.max_frames = 3;
  o.out_dir = tmp + "/sigma";
  const EvalResult r = RunEvaluation(o);
  ASSERT_EQ(r.runs.size(), 2u);
  const EvalRun& plain = r.runs[0];
  const EvalRun& sigma = r.runs[1];
  EXPECT_FALSE(plain.HasConfidence());
  ASSERT_TRUE(sigma.HasConfidence());
  ASSERT_EQ(sigma.frames.size(), 3u);
  ASSERT_EQ(sigma.confidence.size(), 3u);
  ASSERT_EQ(plain.confidence.size(), 3u);
  EXPECT_TRUE(plain.confidence[0].ranges.empty());
  // The same depth through the σ path scores the same.
  for (size_t i = 0; i < 3; ++i) {
    for (const MetricInfo& m : AllMetrics()) {
      EXPECT_EQ(sigma.summary[i].mean.*(m.field), plain.summary[i].mean.*(m.field)) << m.key;
    }
  }
  ASSERT_EQ(sigma.confidence_summary.size(), 3u);
  const ConfidenceSummary& c = sigma.confidence_summary[0];
  EXPECT_EQ(c.frames, 3);
  EXPECT_GT(c.mean.invalid_sigma_pixels, 0);  // the invalid coarse pixel, spread by the resize
  EXPECT_EQ(c.mean.num_pixels + c.mean.invalid_sigma_pixels, sigma.summary[0].mean.num_pixels);
  EXPECT_GT(c.mean.coverage_1sigma, 0.0);
  EXPECT_LE(c.mean.coverage_1sigma, c.mean.coverage_2sigma);
  EXPECT_LE(c.mean.coverage_2sigma, 1.0);
  ASSERT_EQ(c.mean.curve_mae.size(), 20u);
  EXPECT_NEAR(c.mean.curve_mae[0], sigma.summary[0].mean.mae, 0.05);  // all σ-valid pixels kept at f = 0
  EXPECT_GE(c.mean.ause_random_mae, 0.0);

  const nlohmann::json j = nlohmann::json::parse(ReadFileToString(o.out_dir + "/metrics.json"));
  const nlohmann::json& jr = j.at("runs");
  EXPECT_FALSE(jr.at(0).at("ranges").at("10").contains("confidence"));
  const nlohmann::json& jc = jr.at(1).at("ranges").at("10").at("confidence");
  for (const char* k : {"coverage_1sigma", "coverage_2sigma", "ause_mae", "ause_rmse", "ause_random_mae",
                        "ause_random_rmse", "frames", "pixels", "invalid_sigma_pixels"}) {
    EXPECT_TRUE(jc.contains(k)) << k;
  }
  for (const char* k : {"fractions", "curve_mae", "oracle_mae", "random_mae", "curve_rmse", "oracle_rmse",
                        "random_rmse"}) {
    EXPECT_EQ(jc.at(k).size(), 20u) << k;
  }
  EXPECT_EQ(jc.at("frames"), 3);
  EXPECT_DOUBLE_EQ(jc.at("ause_mae").get<double>(), c.mean.ause_mae);
  EXPECT_EQ(j.at("units").at("ause_mae"), "m");
  EXPECT_EQ(j.at("units").at("coverage_1sigma"), "");

  const std::string md = ReadFileToString(o.out_dir + "/metrics.md");
  const size_t table = md.find("Confidence (σ)");
  ASSERT_NE(table, std::string::npos) << md;
  EXPECT_NE(md.find("| test_sigma | all points | 10 | 3 |", table), std::string::npos) << md;
  EXPECT_EQ(md.find("| test_nn |", table), std::string::npos) << md;
  EXPECT_EQ(FormatConfidenceTable(r, 5).find("| 10 |"), std::string::npos);

  const std::vector<std::string> csv = Split(Trim(ReadFileToString(o.out_dir + "/frames.csv")), '\n');
  const size_t columns = Split(csv[0], ',').size();
  EXPECT_NE(csv[0].find(",coverage_1sigma,"), std::string::npos);
  bool plain_empty = false, sigma_filled = false;
  for (size_t i = 1; i < csv.size(); ++i) {
    EXPECT_EQ(Split(csv[i], ',').size(), columns) << csv[i];
    const std::string& row = csv[i];
    if (row.rfind("test_nn,", 0) == 0) plain_empty |= row.size() > 8 && row.substr(row.size() - 8) == ",,,,,,,,";
    if (row.rfind("test_sigma,", 0) == 0) sigma_filled |= row.back() != ',';
  }
  EXPECT_TRUE(plain_empty);
  EXPECT_TRUE(sigma_filled);
  if (SweepPlotAvailable()) {
    EXPECT_GT(ReadFileToString(o.out_dir + "/sparsification.png").size(), 1000u);
    EXPECT_NE(std::find(r.files_written.begin(), r.files_written.end(), o.out_dir + "/sparsification.png"),
              r.files_written.end());
  }

  // Without a method that has σ: no confidence table, no plot, no confidence units.
  EvalOptions none = FlseaOptions("test_nn");
  none.max_frames = 1;
  none.out_dir = tmp + "/no_sigma";
  const EvalResult rn = RunEvaluation(none);
  EXPECT_EQ(FormatConfidenceTable(rn), "");
  EXPECT_EQ(ReadFileToString(none.out_dir + "/metrics.md").find("Confidence"), std::string::npos);
  EXPECT_FALSE(FileExists(none.out_dir + "/sparsification.png"));
  const nlohmann::json jn = nlohmann::json::parse(ReadFileToString(none.out_dir + "/metrics.json"));
  EXPECT_FALSE(jn.at("units").contains("ause_mae"));
}

TEST(Harness, OptionsCheckNamesTheField) {
  RegisterTestMethods(testing::TempDir());  // the options name test_nn, which Check looks up
  EvalOptions o;
  auto message = [](const EvalOptions& opt) {
    try {
      opt.Check();
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message(o).find("EvalOptions.list"), std::string::npos);
  o.list = "x.txt";
  EXPECT_NE(message(o).find("EvalOptions.methods"), std::string::npos);
  MethodOptions files;
  files.name = "files";
  o.methods = {files};
  EXPECT_NE(message(o).find("MethodOptions.pred_dir"), std::string::npos);
  o.methods[0].name = "test_nn";
  o.sweep = "bogus";
  EXPECT_NE(message(o).find("EvalOptions.sweep"), std::string::npos);
  o.sweep = "";
  o.methods = {o.methods[0], o.methods[0]};  // --method test_nn,test_nn: the second would overwrite the first
  EXPECT_NE(message(o).find("'test_nn' is given twice"), std::string::npos) << message(o);
  o.methods.pop_back();
  o.sampling.pattern = "spiral";
  EXPECT_NE(message(o).find("unknown sparse pattern"), std::string::npos);
  MethodOptions unknown;
  unknown.name = "no_such_method";
  EXPECT_THROW(MakeDepthMethod(unknown), Error);
  // An unknown name is the options' mistake, found before any frame is read (and a command's progress starts).
  o.sampling.pattern = "";
  o.methods = {unknown};
  EXPECT_NE(message(o).find("unknown method 'no_such_method'; available: "), std::string::npos) << message(o);
  EXPECT_NE(message(o).find("files"), std::string::npos) << message(o);
  // The laser pattern without intrinsics would skip every frame: refused, naming the option.
  o.methods[0].name = "test_nn";
  o.sampling.pattern = "laser";
  EXPECT_NE(message(o).find("EvalOptions.intrinsics_path"), std::string::npos) << message(o);
  EXPECT_NE(message(o).find("--intrinsics"), std::string::npos) << message(o);
  o.intrinsics_path = "K.txt";
  EXPECT_EQ(message(o), "");
  // A sweep keeps its other patterns; only its laser run is skipped.
  o.sampling.pattern = "";
  o.intrinsics_path = "";
  o.sweep = "patterns";
  EXPECT_EQ(message(o), "");
}

}  // namespace
}  // namespace spade
