// The network methods of the harness end to end on the fixture frame with deterministic (hashinit) weights:
// `spade` must reproduce the authors' evaluation of that frame (fixtures/metrics_case.json).
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "spade/checkpoint/hashinit.h"
#include "spade/checkpoint/torch_checkpoint.h"
#include "spade/eval/harness.h"
#include "spade/testing/testing.h"
#include "spade/util/atomic_file.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

constexpr char kFrame[] = "16233044541765633";

struct Fixture {
  std::string dir, list, weights;
};

const Fixture& SharedSetup() {
  static Fixture f = [] {
    Fixture x;
    x.dir = testing::TempDir();
    const std::string flsea = testing::FlseaDir();
    x.list = x.dir + "/list.txt";
    WriteBytesAtomically(x.list, flsea + "/rgb/" + kFrame + ".tiff " + flsea + "/gt_depth/" + kFrame +
                                     "_SeaErra_abs_depth.tif " + flsea + "/sparse_csv/" + kFrame + "_features.csv\n");
    x.weights = x.dir + "/spade_hashinit.pt";
    SaveTorchCheckpoint(x.weights, MakeHashinitStateDict(ReadKeyTable(testing::FixturePath("spade_keys.tsv"))));
    return x;
  }();
  return f;
}

EvalOptions Options(const std::string& method, const std::string& weights) {
  EvalOptions o;
  o.list = SharedSetup().list;
  o.sparse_frame = ImageSize{240, 320};
  MethodOptions m;
  m.name = method;
  m.weights = weights;
  o.methods = {m};
  return o;
}

TEST(NetworkMethods, SpadeReproducesTheAuthorsMetricsOnTheFixtureFrame) {
  SPADE_REQUIRE_SHARED();
  const EvalResult r = RunEvaluation(Options("spade", SharedSetup().weights));
  ASSERT_EQ(r.runs.size(), 1u);
  ASSERT_EQ(r.runs[0].frames.size(), 1u);
  std::ifstream in(testing::FixturePath("metrics_case.json"));
  const auto expected = nlohmann::json::parse(in).at("ranges");
  const auto& summary = r.runs[0].summary;
  ASSERT_EQ(summary.size(), 3u);
  for (const RangeSummary& s : summary) {
    const auto& e = expected.at(std::to_string(static_cast<int>(s.range_m))).at("float64");
    // The prediction agrees with the authors' to ~1e-6 relative (nn_spade_model_test); metrics to 1e-4.
    EXPECT_NEAR(s.mean.mae, e.at("mae").get<double>(), 1e-4 * e.at("mae").get<double>()) << s.range_m;
    EXPECT_NEAR(s.mean.rmse, e.at("rmse").get<double>(), 1e-4 * e.at("rmse").get<double>()) << s.range_m;
    EXPECT_NEAR(s.mean.abs_rel, e.at("abs_rel").get<double>(), 1e-4 * e.at("abs_rel").get<double>());
    EXPECT_NEAR(s.mean.silog, e.at("silog").get<double>(), 1e-4 * e.at("silog").get<double>());
    EXPECT_NEAR(s.mean.delta1, e.at("a1").get<double>(), 1e-4);
    std::printf("range %g m: MAE %.6f (authors %.6f), AbsRel %.6f (authors %.6f)\n", s.range_m, s.mean.mae,
                e.at("mae").get<double>(), s.mean.abs_rel, e.at("abs_rel").get<double>());
  }
}

TEST(NetworkMethods, WeightFreeStageTwoAndAlignmentOnlyRunFromTheSameCheckpoint) {
  SPADE_REQUIRE_SHARED();
  for (const char* method : {"ga", "ga-scalemap"}) {
    const EvalResult r = RunEvaluation(Options(method, SharedSetup().weights));
    ASSERT_EQ(r.runs[0].frames.size(), 1u) << method;
    EXPECT_TRUE(std::isfinite(r.runs[0].summary[0].mean.mae)) << method;
    EXPECT_GT(r.runs[0].summary[0].mean.mae, 0.0) << method;
  }
}

TEST(NetworkMethods, SpadeWithoutRefinementWeightsSaysWhatToDo) {
  SPADE_REQUIRE_SHARED();
  StateDict backbone;
  for (const auto& [key, value] : MakeHashinitStateDict(ReadKeyTable(testing::FixturePath("dav2_vits_keys.tsv"))).items)
    backbone.Add(key, value);
  const std::string path = SharedSetup().dir + "/dav2.pth";
  SaveTorchCheckpoint(path, backbone);
  EvalOptions options = Options("spade", "");
  options.methods[0].backbone = path;
  try {
    RunEvaluation(options);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("ga-scalemap"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace spade

namespace spade {
namespace {

TEST(NetworkMethods, LaserPatternUsesTheLaserAlignment) {
  SPADE_REQUIRE_SHARED();
  const std::string dir = testing::TempDir();
  // FLSea publishes no intrinsics with these frames: a plausible pinhole (about 52 degrees horizontal field).
  WriteBytesAtomically(dir + "/K.txt", "1000 0 483.5\n0 1000 303.5\n0 0 1\n968 608\n");
  EvalOptions o;
  o.list = testing::FlseaDir() + "/list.txt";
  o.sparse_frame = ImageSize{240, 320};
  o.sampling.pattern = "laser";
  o.intrinsics_path = dir + "/K.txt";
  MethodOptions m;
  m.name = "ga";
  m.weights = SharedSetup().weights;
  o.methods = {m};
  const EvalResult r = RunEvaluation(o);
  const EvalRun& run = r.runs[0];
  EXPECT_EQ(run.frames.size() + run.skipped.size(), 15u);
  ASSERT_GT(run.frames.size(), 0u) << "no frame has GT within 3 m at the laser spots";
  for (const auto& s : run.skipped) EXPECT_FALSE(s.reason.empty());
  for (long long n : run.frame_points) EXPECT_EQ(n, 2);
  std::printf("laser pattern: %zu frames used, %zu skipped\n", run.frames.size(), run.skipped.size());
  // The weight-free method in the same sweep completes the two spots (it has nothing to scale by the laser
  // formula): the same frames are scored, none failed.
  MethodOptions edge;
  edge.name = "edge-aware";
  o.methods = {m, edge};
  const EvalResult both = RunEvaluation(o);
  ASSERT_EQ(both.runs.size(), 2u);
  EXPECT_TRUE(both.runs[1].failed.empty()) << both.runs[1].failed.front().reason;
  EXPECT_EQ(both.runs[1].frames.size(), run.frames.size());
  // Without intrinsics every frame would be skipped: refused before any frame is read, naming the option.
  o.intrinsics_path.clear();
  testing::ExpectErrorContaining([&] { RunEvaluation(o); }, {"laser pattern", "--intrinsics"});
}

// Points only beyond the alignment's 12 m (but inside the harness's 18 m): the network methods cannot scale the
// frame; it is skipped for them with that reason, not counted as their failure (the run would exit 3).
TEST(NetworkMethods, FramesWithoutAPointInTheAlignmentRangeAreSkippedNotFailed) {
  SPADE_REQUIRE_SHARED();
  const std::string dir = testing::TempDir();
  const std::string flsea = testing::FlseaDir();
  std::string csv = "row,column,depth\n";
  for (int i = 0; i < 30; ++i) csv += StrCat(8 * i + 4, ",", 10 * i + 5, ",", 13.0 + 0.1 * i, "\n");
  WriteBytesAtomically(dir + "/far.csv", csv);
  WriteBytesAtomically(dir + "/list.txt", flsea + "/rgb/" + kFrame + ".tiff " + flsea + "/gt_depth/" + kFrame +
                                              "_SeaErra_abs_depth.tif " + dir + "/far.csv\n");
  EvalOptions o = Options("ga", SharedSetup().weights);
  o.list = dir + "/list.txt";
  const EvalResult r = RunEvaluation(o);
  ASSERT_EQ(r.runs.size(), 1u);
  EXPECT_TRUE(r.runs[0].failed.empty()) << r.runs[0].failed.front().reason;
  ASSERT_EQ(r.runs[0].skipped.size(), 1u);
  EXPECT_EQ(r.runs[0].skipped[0].reason, "no sparse point in (0.1, 12) m, the alignment's range (of 30)");
}

}  // namespace
}  // namespace spade
