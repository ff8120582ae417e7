#include "spade/app/demo.h"

#include <gtest/gtest.h>

#include <cmath>

#include "spade/app/figure.h"
#include "spade/checkpoint/hashinit.h"
#include "spade/checkpoint/torch_checkpoint.h"
#include "spade/io/depth_io.h"
#include "spade/io/image_io.h"
#include "spade/io/npz.h"
#include "spade/io/ply.h"
#include "spade/testing/testing.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"

namespace spade {
namespace {

const DemoMethodScore& Score(const DemoCase& c, const std::string& method) {
  for (const auto& s : c.scores)
    if (s.method == method) return s;
  throw Error("no score for " + method);
}

TEST(Demo, WeightFreeRunWritesEveryFileAndScoresEveryBaseline) {
  DemoOptions o;
  o.out_dir = testing::TempDir() + "/demo";
  o.use_weights = false;
  o.run_motorcycle = FileExists(std::string(kSkimageDataDir) + "/motorcycle_disp.npz") && NpzDeflateSupported();
  if (!o.run_motorcycle) std::printf("note: the Motorcycle case is skipped (python3-skimage or zlib missing)\n");
  o.figure_panel_height = 160;
  const DemoResult r = RunDemo(o);
  EXPECT_FALSE(r.network);
  EXPECT_NE(r.rule.find("edge-aware"), std::string::npos);
  ASSERT_EQ(r.cases.size(), o.run_motorcycle ? 2u : 1u);
  for (const DemoCase& c : r.cases) {
    EXPECT_EQ(c.written_method, "edge-aware");
    ASSERT_EQ(c.scores.size(), 4u);
    for (const auto& s : c.scores) {
      ASSERT_TRUE(s.metrics.ranges.at(0).evaluated) << c.name << " " << s.method;
      EXPECT_GT(s.metrics.ranges[0].errors.num_pixels, 1000);
    }
    const DepthMap depth = ReadDepth(o.out_dir + "/" + c.name + "_depth.tiff");
    EXPECT_EQ(depth.size, c.size);
    EXPECT_EQ(ReadDepth(o.out_dir + "/" + c.name + "_depth.npy").depth_m, depth.depth_m);
    EXPECT_GT(ReadPly(o.out_dir + "/" + c.name + "_points.ply").size(), static_cast<size_t>(c.size.NumPixels() / 2));
    const ImageU8 fig = ReadRgbImage(c.figure_path);
    EXPECT_EQ(fig.size.height, 160 + 30 + 36 + 8);  // panel + label + title strips + bottom gap
    EXPECT_GT(fig.size.width, 5 * 160);
    EXPECT_GT(c.color_range.high, c.color_range.low);
    EXPECT_GT(c.error_max_m, 0);
  }
  const DemoCase& last = r.cases.back();
  ASSERT_EQ(last.name, "synthetic");
  // Measured (seed 11, 360x480, 197 exact points; the generator is deterministic): linear AbsRel 0.151, nn 0.160,
  // guided 0.154 (the far seabed has few points). The bound catches a broken pipeline, not a 0.01 change.
  EXPECT_LT(Score(last, "linear").metrics.ranges[0].errors.abs_rel, 0.2);
  if (o.run_motorcycle) {
    const DemoCase& m = r.cases.front();
    EXPECT_GT(m.sparse_points, 300);
    // Measured (OpenCV 4.6, 619 stereo points): linear AbsRel 0.075, MAE 0.235 m; nn 0.076, guided 0.071.
    EXPECT_LT(Score(m, "linear").metrics.ranges[0].errors.abs_rel, 0.1);
    // The image guide pays off at the object edges. Measured (903 band-matched points): edge-aware MAE 0.168 m,
    // RMSE 0.334 m; linear 0.199 / 0.374.
    EXPECT_LT(Score(m, "edge-aware").metrics.ranges[0].errors.mae, 0.92 * Score(m, "linear").metrics.ranges[0].errors.mae);
    EXPECT_LT(Score(m, "edge-aware").metrics.ranges[0].errors.rmse, 0.95 * Score(m, "linear").metrics.ranges[0].errors.rmse);
  }
  EXPECT_TRUE(FileExists(o.out_dir + "/metrics.md"));
  EXPECT_TRUE(FileExists(o.out_dir + "/metrics.json"));
  EXPECT_NE(FormatDemoTable(r).find("| edge-aware (written) |"), std::string::npos);
}

TEST(Demo, MissingWeightsNoteNamesTheFilesAndFolders) {
  const std::string note = MissingWeightsNote({"models", "/srv/models"});
  EXPECT_NE(note.find("depth_anything_v2_vits.pth"), std::string::npos);
  EXPECT_NE(note.find("underwater_depth_pipeline.pt"), std::string::npos);
  EXPECT_NE(note.find("Apache-2.0"), std::string::npos);
  EXPECT_NE(note.find("looked in: models, /srv/models"), std::string::npos);
  EXPECT_NE(note.find("\n  spade models download all\n"), std::string::npos) << note;
}

// With weights in a models folder the demo runs the network path: the full SPADE model (stage 1 + refinement)
// from underwater_depth_pipeline.pt, or stage 1 + the filtered scale map from a backbone alone. Hashinit weights
// (fixtures key tables): the numbers are meaningless, the path taken is what is checked.
TEST(Demo, WeightsInTheModelsFolderSelectTheNetworkPath) {
  SPADE_REQUIRE_SHARED();
  const std::string models = testing::TempDir() + "/demo_models";
  CreateDirectories(models);
  DemoOptions o;
  o.out_dir = testing::TempDir() + "/demo_net";
  o.models_dir = models;
  o.run_motorcycle = false;
  o.synthetic.size = {120, 160};
  o.baselines = {"linear"};
  o.num_threads = 2;

  const std::string backbone = models + "/depth_anything_v2_vits.pth";
  SaveTorchCheckpoint(backbone, MakeHashinitStateDict(ReadKeyTable(testing::FixturePath("dav2_vits_keys.tsv"))));
  const DemoResult stage1 = RunDemo(o);
  EXPECT_TRUE(stage1.network);
  EXPECT_EQ(stage1.network_name, "ga-scalemap");
  ASSERT_EQ(stage1.cases.size(), 1u);
  EXPECT_EQ(stage1.cases[0].written_method, "ga-scalemap");
  EXPECT_NE(stage1.weights_summary.find(backbone), std::string::npos) << stage1.weights_summary;

  const std::string full = models + "/underwater_depth_pipeline.pt";
  SaveTorchCheckpoint(full, MakeHashinitStateDict(ReadKeyTable(testing::FixturePath("spade_keys.tsv"))));
  const DemoResult spade = RunDemo(o);
  EXPECT_TRUE(spade.network);
  EXPECT_EQ(spade.network_name, "spade");
  EXPECT_EQ(spade.cases[0].written_method, "spade");
  EXPECT_NE(spade.weights_summary.find(full), std::string::npos) << spade.weights_summary;
  bool scored = false;
  for (const auto& sc : spade.cases[0].scores) scored = scored || sc.method == "spade";
  EXPECT_TRUE(scored);
}

TEST(Demo, MissingExplicitWeightsAndBadOptionsThrow) {
  DemoOptions o;
  o.out_dir = testing::TempDir() + "/demo2";
  o.run_motorcycle = false;
  o.weights_path = testing::TempDir() + "/absent.pt";
  EXPECT_THROW(RunDemo(o), Error);
  DemoOptions bad;
  bad.run_motorcycle = bad.run_synthetic = false;
  EXPECT_THROW(bad.Check(), Error);
  DemoOptions missing;
  missing.out_dir = testing::TempDir() + "/demo3";
  missing.use_weights = false;
  missing.run_synthetic = false;
  missing.skimage_dir = testing::TempDir() + "/no_skimage";
  try {
    RunDemo(missing);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("python3-skimage"), std::string::npos) << e.what();
  }
}

TEST(Figure, AbsErrorMapColoursErrorsAndMarksInvalidPixels) {
  DepthMap gt(ImageSize{4, 5}), pred(ImageSize{4, 5});
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 5; ++c) {
      gt.Set(r, c, 2.0f);
      pred.Set(r, c, 2.0f + 0.1f * c);
    }
  gt.valid[0] = 0;
  float used = 0;
  const ImageU8 e = ColorizeAbsError(pred, gt, 0.4f, Colormap::kInferno, &used);
  EXPECT_EQ(used, 0.4f);
  EXPECT_EQ(e.size.height, 4);
  EXPECT_EQ(e.size.width, 5 + 100);
  EXPECT_EQ(e.at(0, 0, 0), 60);  // invalid: dark grey
  std::uint8_t lo[3], hi[3];
  ColormapRgb(Colormap::kInferno, 0.0f, lo);
  ColormapRgb(Colormap::kInferno, 1.0f, hi);
  EXPECT_EQ(e.at(1, 0, 0), lo[0]);
  EXPECT_EQ(e.at(1, 4, 1), hi[1]);
  DepthMap other(ImageSize{3, 5});
  EXPECT_THROW(ColorizeAbsError(pred, other), Error);

  const ImageU8 fig = ComposeFigure({{ImageU8(ImageSize{50, 100}, 3, 200), "a"}, {ImageU8(ImageSize{25, 25}, 1, 9), "b"}},
                                    "title", FigureOptions{});
  EXPECT_EQ(fig.size.height, 300 + 30 + 36 + 8);
  EXPECT_EQ(fig.size.width, 8 + 600 + 8 + 300 + 8);
  EXPECT_THROW(ComposeFigure({}, "t"), Error);
}

}  // namespace
}  // namespace spade
