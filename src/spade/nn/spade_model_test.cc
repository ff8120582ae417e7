// Parity of the full SPADE model with the authors' code on deterministic weights (fixtures/README.md §4), stage
// by stage; strict loading with the authors' names; freezing; per-element alignment fallback in a batch. The
// parity suite runs on CPU or the device named by SPADE_TEST_DEVICE (e.g. cuda); results are compared on the CPU.
#include "spade/geometry/tensor_convert.h"
#include "spade/nn/spade_model.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "spade/checkpoint/hashinit.h"
#include "spade/checkpoint/load.h"
#include "spade/checkpoint/torch_checkpoint.h"
#include "spade/io/npy.h"
#include "spade/nn/device.h"
#include "spade/testing/testing.h"

namespace spade {
namespace {

at::Tensor Fixture(const std::string& name) { return NpyToTensor(ReadNpy(testing::FixturePath(name))); }

double RelativeMaxError(const at::Tensor& a, const at::Tensor& b) {
  return (a - b).abs().max().item<double>() / b.abs().max().item<double>();
}

c10::Device TestDevice() {
  static const c10::Device device = DeviceFromEnvironment("SPADE_TEST_DEVICE");
  return device;
}

StateDict HashinitSpade() { return MakeHashinitStateDict(ReadKeyTable(testing::FixturePath("spade_keys.tsv"))); }

class SpadeParity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (testing::SharedDir().empty()) return;
    torch::set_num_threads(2);
    model_ = new SpadeModel();
    LoadStrict(**model_, HashinitSpade());
    (*model_)->eval();
    (*model_)->to(TestDevice());
    if (TestDevice().is_cuda()) SetAllowTf32(false);  // TF32 would round to ~1e-3
    torch::NoGradGuard no_grad;
    output_ = new SpadeOutput((*model_)->Forward(Fixture("spade_image_336x448.npy").to(TestDevice()),
                                                 Fixture("spade_sparse_336x448.npy").to(TestDevice())));
  }
  static void TearDownTestSuite() {
    delete output_;
    delete model_;
  }
  void SetUp() override { SPADE_REQUIRE_SHARED(); }
  // Tolerance for every float32 map: 1e-4 of its maximum (SPEC: ~1e-5 expected from BLAS/thread differences).
  static void ExpectClose(const at::Tensor& actual_on_device, const std::string& fixture, double tolerance = 1e-4) {
    const auto actual = actual_on_device.cpu();
    const auto expected = Fixture(fixture);
    ASSERT_EQ(actual.sizes(), expected.sizes()) << fixture;
    const double err = RelativeMaxError(actual, expected);
    std::printf("%-28s max |error| / max = %.3g\n", fixture.c_str(), err);
    EXPECT_LT(err, tolerance) << fixture;
  }
  static SpadeModel* model_;
  static SpadeOutput* output_;
};
SpadeModel* SpadeParity::model_ = nullptr;
SpadeOutput* SpadeParity::output_ = nullptr;

TEST_F(SpadeParity, EveryStageMatchesTheAuthorsCode) {
  const auto& out = *output_;
  ExpectClose(out.relative, "spade_rel_depth.npy");
  ExpectClose(out.ga_inverse, "spade_ga_inv.npy");
  ExpectClose(out.sparse_scale.epsilon, "spade_scale_sparse.npy");
  // The range weight exp(−Δz~²/(2·0.001²)) amplifies the guide's float32 rounding (~1e-6 relative) by
  // Δz~/σr² ≈ 1e3: 1e-3 here (the filter alone, on the fixture guide, is checked to 1e-5 in geometry tests).
  ExpectClose(out.scale_filtered, "spade_scale_dense_jbf.npy", 1e-3);
  {
    torch::NoGradGuard no_grad;
    std::vector<at::Tensor> layers(out.layers_rn.begin(), out.layers_rn.end());
    ExpectClose((*model_)->refinement()->FuseDinoFeatures(layers), "spade_dino_fused32.npy");
  }
  ExpectClose(out.scales, "spade_scales.npy");
  ExpectClose(out.inverse, "spade_pred_inv.npy");
  ExpectClose(out.depth_m, "spade_metric.npy");
}

TEST_F(SpadeParity, AlignmentMatchesTheAuthorsFit) {
  std::ifstream in(testing::FixturePath("spade_ga.json"));
  const auto ga = nlohmann::json::parse(in);
  ASSERT_EQ(output_->alignment.size(), 1u);
  const auto& a = output_->alignment[0];
  EXPECT_EQ(a.mode, AlignmentMode::kAffine);
  EXPECT_EQ(a.points_used, ga["n_valid"].get<long long>());
  EXPECT_NEAR(a.scale, ga["scale"].get<double>(), 1e-4 * ga["scale"].get<double>());
  EXPECT_NEAR(a.shift, ga["shift"].get<double>(), 1e-4 * ga["shift"].get<double>());
}

TEST_F(SpadeParity, BatchFallsBackPerElement) {
  torch::NoGradGuard no_grad;
  const auto image = Fixture("spade_image_336x448.npy").to(TestDevice());
  const auto sparse = torch::cat({Fixture("spade_sparse_336x448.npy"), Fixture("spade_sparse_negative_336x448.npy")})
                          .to(TestDevice());
  const auto out = (*model_)->Forward(torch::cat({image, image}), sparse);
  ASSERT_EQ(out.alignment.size(), 2u);
  EXPECT_EQ(out.alignment[0].mode, AlignmentMode::kAffine);
  EXPECT_EQ(out.alignment[1].mode, AlignmentMode::kScaleOnly);
  EXPECT_EQ(out.alignment[1].shift, 0.0);
  // Element 0 equals the batch-1 run.
  EXPECT_LT(RelativeMaxError(out.inverse.slice(0, 0, 1), output_->inverse), 1e-5);
}

TEST(SpadeModel, ParameterCountsAndKeyNames) {
  SPADE_REQUIRE_SHARED();
  SpadeModel model;
  const auto table = ReadKeyTable(testing::FixturePath("spade_keys.tsv"));
  std::set<std::string> keys;
  for (const auto& e : table) keys.insert(e.key);
  std::set<std::string> model_keys;
  for (const auto& p : model->named_parameters()) model_keys.insert(p.key());
  for (const auto& b : model->named_buffers()) model_keys.insert(b.key());
  EXPECT_EQ(model_keys, keys);
  EXPECT_EQ(CountUniqueParameters(*model->refinement()), 29356547);
  EXPECT_EQ(CountUniqueParameters(*model->backbone()), 24785089);
  EXPECT_EQ(CountUniqueParameters(*model), 54141636);
}

TEST(SpadeModel, StrictLoadNamesMissingAndMisshapedKeys) {
  SPADE_REQUIRE_SHARED();
  SpadeModel model;
  StateDict dict = HashinitSpade();
  StateDict broken;
  for (const auto& [key, value] : dict.items) {
    if (key == "scale_map_learner.scratch.output_conv.output_conv.0.bias") continue;  // missing
    if (key == "depth_head.scratch.output_conv1.weight") {
      broken.Add(key, torch::zeros({32, 64, 5, 5}));  // misshaped
      continue;
    }
    broken.Add(key, value);
  }
  try {
    LoadStrict(*model, broken);
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("scale_map_learner.scratch.output_conv.output_conv.0.bias"), std::string::npos) << message;
    EXPECT_NE(message.find("depth_head.scratch.output_conv1.weight"), std::string::npos) << message;
    EXPECT_NE(message.find("32x64x5x5"), std::string::npos) << message;
  }
}

TEST(SpadeModel, SeparateBackboneAndRefinementFilesGiveTheSameModel) {
  SPADE_REQUIRE_SHARED();
  torch::set_num_threads(2);
  const StateDict full = HashinitSpade();
  StateDict backbone, refinement;
  for (const auto& [key, value] : full.items) {
    (key.rfind("scale_map_learner.", 0) == 0 ? refinement : backbone).Add(key, value);
  }
  const std::string dir = testing::TempDir();
  SaveTorchCheckpoint(dir + "/full.pt", full);
  SaveTorchCheckpoint(dir + "/dav2.pth", backbone);
  SaveTorchCheckpoint(dir + "/refinement.pt", refinement);

  SpadeModel a, b;
  const auto ra = LoadSpadeWeights(*a, {dir + "/full.pt", ""});
  EXPECT_TRUE(ra.backbone_loaded && ra.refinement_loaded);
  const auto rb = LoadSpadeWeights(*b, {dir + "/refinement.pt", dir + "/dav2.pth"});
  EXPECT_EQ(rb.backbone_source, dir + "/dav2.pth");
  EXPECT_EQ(rb.refinement_source, dir + "/refinement.pt");
  for (const auto& pa : a->named_parameters()) {
    EXPECT_TRUE(torch::equal(pa.value(), b->named_parameters()[pa.key()])) << pa.key();
  }
  // A refinement-only file without a backbone is refused with advice.
  SpadeModel c;
  try {
    LoadSpadeWeights(*c, {dir + "/refinement.pt", ""});
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--backbone"), std::string::npos) << e.what();
  }
}

// Weights made at the default 336x448 input, loaded into a model built for another input size (a user's --size):
// one message naming both sizes instead of six rpe_table shape mismatches.
TEST(SpadeModel, WeightsForAnotherInputSizeNameBothSizes) {
  SPADE_REQUIRE_SHARED();
  const std::string dir = testing::TempDir();
  SaveTorchCheckpoint(dir + "/full.pt", HashinitSpade());
  SpadeModelOptions o;
  o.refinement.input_height = 280;
  o.refinement.input_width = 378;
  SpadeModel small(o);
  testing::ExpectErrorContaining([&] { LoadSpadeWeights(*small, {dir + "/full.pt", ""}); },
                                 {dir + "/full.pt", "made for a network input of about 336x448", "this model is for 280x378",
                                  "rpe_table is 2x167x223"});
  // The same sizes load as before; a dict without the tables is left to the strict loader.
  SpadeModel same;
  EXPECT_NO_THROW(CheckRefinementInputSize(HashinitSpade(), "scale_map_learner.", *same->refinement(), "x"));
  EXPECT_NO_THROW(CheckRefinementInputSize(StateDict{}, "scale_map_learner.", *small->refinement(), "x"));
}

TEST(SpadeModel, GradientsReachEveryRefinementParameterAndNoBackboneParameter) {
  SPADE_REQUIRE_SHARED();
  torch::set_num_threads(2);
  SpadeModel model;
  LoadStrict(*model, HashinitSpade());
  // Eval mode: drop path (rates up to 0.2, batch 1) would otherwise drop whole branches at random.
  model->eval();
  // A smaller input keeps the test fast; the network runs at any size that gives >= 2x2 at the coarsest stage.
  const auto image = Fixture("spade_image_336x448.npy").slice(2, 0, 224).slice(3, 0, 224).contiguous();
  const auto sparse = Fixture("spade_sparse_336x448.npy").slice(2, 0, 224).slice(3, 0, 224).contiguous();
  const auto out = model->Forward(image, sparse);
  out.inverse.mean().backward();
  for (const auto& p : model->backbone()->named_parameters()) {
    EXPECT_FALSE(p.value().grad().defined()) << "frozen backbone got a gradient: " << p.key();
  }
  int64_t without = 0;
  for (const auto& p : model->refinement()->named_parameters()) {
    // The authors' decoder, like DPT, builds refinenet4 with a skip unit it never runs (no skip input).
    if (p.key().rfind("scratch.refinenet4.resConfUnit1.", 0) == 0) continue;
    const auto& g = p.value().grad();
    if (!g.defined() || g.abs().sum().item<double>() == 0.0) {
      ++without;
      ADD_FAILURE() << "no gradient reaches " << p.key();
    }
  }
  EXPECT_EQ(without, 0);
}

}  // namespace
}  // namespace spade
