// SPADE refinement network: state_dict names, parameter count, parity with the authors' Python code on
// deterministic hashinit weights (fixtures/README.md §4), gradients, train/eval behaviour and batching.
// CPU, float32, 2 threads.
#include "spade/nn/refinement.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <string>

#include "spade/checkpoint/hashinit.h"
#include "spade/checkpoint/load.h"
#include "spade/geometry/tensor_convert.h"
#include "spade/io/npy.h"
#include "spade/nn/device.h"
#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade {
namespace {

constexpr char kPrefix[] = "scale_map_learner.";

at::Tensor Fixture(const std::string& name) { return NpyToTensor(ReadNpy(testing::FixturePath(name))); }

std::vector<KeyTableEntry> RefinementKeyTable() {
  std::vector<KeyTableEntry> out;
  for (auto& e : ReadKeyTable(testing::FixturePath("spade_keys.tsv"))) {
    if (e.key.rfind(kPrefix, 0) == 0) out.push_back(std::move(e));
  }
  return out;
}

// Loads the hashinit weights of every `scale_map_learner.*` key strictly (parameters and buffers, aliases
// included); returns the number of tensors copied.
int64_t LoadHashinit(torch::nn::Module& module) {
  LoadOptions options;
  options.strip_prefix = kPrefix;
  options.source = "hashinit(spade_keys.tsv)";
  return LoadStrict(module, MakeHashinitStateDict(RefinementKeyTable()), options).loaded;
}

// Copies all parameters and buffers of src into dst (same architecture).
void CopyState(torch::nn::Module& dst, const torch::nn::Module& src) {
  torch::NoGradGuard no_grad;
  auto sp = src.named_parameters();
  for (auto& p : dst.named_parameters()) p.value().copy_(sp[p.key()]);
  auto sb = src.named_buffers();
  for (auto& b : dst.named_buffers()) b.value().copy_(sb[b.key()]);
}

std::string Sci(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3e", v);
  return buf;
}

double MaxAbsDiff(const at::Tensor& a, const at::Tensor& b) { return (a - b).abs().max().item<double>(); }

struct SmallInputs {
  at::Tensor ga, scale;
  std::vector<at::Tensor> layers;
};

// Random inputs at a small size (h x w) so the CPU tests stay fast.
SmallInputs MakeInputs(int64_t batch, int64_t h, int64_t w) {
  SmallInputs in;
  in.ga = torch::rand({batch, 1, h, w}) * 0.5 + 0.3;
  in.scale = torch::rand({batch, 1, h, w}) * 0.4 + 0.8;
  const int64_t ph = h / 14, pw = w / 14;
  in.layers = {torch::randn({batch, 64, 4 * ph, 4 * pw}) * 0.2, torch::randn({batch, 64, 2 * ph, 2 * pw}) * 0.2,
               torch::randn({batch, 64, ph, pw}) * 0.2, torch::randn({batch, 64, (ph + 1) / 2, (pw + 1) / 2}) * 0.2};
  return in;
}

TEST(RefinementOptions, DefaultsAreValidAndCheckNamesTheBadField) {
  RefinementOptions o;
  EXPECT_NO_THROW(o.Check());
  o.heads[2] = 7;
  try {
    o.Check();
    FAIL() << "expected spade::Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("heads[2]"), std::string::npos) << e.what();
  }
  RefinementOptions short_list;
  short_list.groups = {1, 2, 4};
  EXPECT_THROW(short_list.Check(), Error);
  RefinementOptions stem;
  stem.stem_channels = 48;
  EXPECT_THROW(stem.Check(), Error);
}

TEST(RefinementNet, ParameterCountCountsAliasesOnce) {
  RefinementNet net;
  // The paper's and the authors' state_dict's count: 29,356,547 values, aliases counted once.
  EXPECT_EQ(CountUniqueParameters(*net), 29356547);
  // The 17 alias keys are registered names of the same tensors: 308 parameter names for 291 tensors.
  EXPECT_EQ(net->named_parameters().size(), 308u);
  EXPECT_EQ(UniqueParameters(*net).size(), 291u);
  EXPECT_EQ(net->named_buffers().size(), 36u);  // 12 BatchNorms x (running_mean, running_var, num_batches_tracked)

  // Training initialisation: encoder convs kaiming-normal (std √(2/fan_in)), zero biases; bias tables std 0.01.
  auto params = net->named_parameters();
  const at::Tensor conv = params["encoder.conv1.0.weight"];  // fan_in 64·3·3
  EXPECT_NEAR(conv.std().item<double>(), std::sqrt(2.0 / 576.0), 0.003);
  EXPECT_EQ(params["encoder.conv1.0.bias"].abs().max().item<double>(), 0.0);
  EXPECT_NEAR(params["encoder.big_blocks.3.3.attns.1.rpe_table"].std().item<double>(), 0.01, 0.001);
  EXPECT_EQ(params["encoder.big_blocks.0.0.bn1.weight"].min().item<double>(), 1.0);
}

TEST(RefinementNet, StateKeysAndShapesMatchTheAuthorsStateDict) {
  SPADE_REQUIRE_SHARED();
  RefinementNet net;
  const auto table = RefinementKeyTable();
  ASSERT_EQ(table.size(), 344u);
  std::map<std::string, at::Tensor> mine;
  for (const auto& p : net->named_parameters()) mine[kPrefix + p.key()] = p.value();
  for (const auto& b : net->named_buffers()) mine[kPrefix + b.key()] = b.value();
  EXPECT_EQ(mine.size(), table.size());
  int aliases = 0;
  for (const auto& e : table) {
    auto it = mine.find(e.key);
    ASSERT_NE(it, mine.end()) << "missing key " << e.key;
    EXPECT_EQ(it->second.sizes().vec(), e.shape) << e.key;
    EXPECT_EQ(it->second.scalar_type(), e.dtype == "int64" ? at::kLong : at::kFloat) << e.key;
    if (!e.alias_of.empty()) {
      ++aliases;
      ASSERT_TRUE(mine.count(e.alias_of)) << e.alias_of;
      // Same parameter, not a copy: training one trains the other.
      EXPECT_EQ(it->second.unsafeGetTensorImpl(), mine[e.alias_of].unsafeGetTensorImpl()) << e.key;
    }
  }
  EXPECT_EQ(aliases, 17);
}

TEST(RefinementNet, RejectsBadInputs) {
  RefinementNet net;
  net->eval();
  torch::NoGradGuard no_grad;
  const SmallInputs in = MakeInputs(1, 64, 96);
  const at::Tensor fused = torch::zeros({1, 32, 64, 96});
  EXPECT_THROW(net->ForwardFromFused(in.ga.squeeze(1), in.scale, fused), Error);
  EXPECT_THROW(net->ForwardFromFused(in.ga, in.scale.narrow(3, 0, 90), fused), Error);
  EXPECT_THROW(net->ForwardFromFused(in.ga, in.scale, fused.narrow(1, 0, 31)), Error);
  EXPECT_THROW(net->ForwardFromFused(in.ga, in.scale.to(at::kDouble), fused), Error);
  EXPECT_THROW(net->forward(in.ga, in.scale, {in.layers[0], in.layers[1], in.layers[2]}), Error);
  std::vector<at::Tensor> wrong = in.layers;
  wrong[2] = wrong[2].narrow(1, 0, 32);
  EXPECT_THROW(net->forward(in.ga, in.scale, wrong), Error);
  // Too small: the last stage would be 1x1.
  const SmallInputs tiny = MakeInputs(1, 28, 28);
  EXPECT_THROW(net->ForwardFromFused(tiny.ga, tiny.scale, torch::zeros({1, 32, 28, 28})), Error);
}

// Hashinit-weighted network shared by the parity tests (building the weights takes a moment).
class RefinementParity : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    if (testing::SharedDir().empty()) return;
    torch::set_num_threads(2);
    net_ = new RefinementNet();
    loaded_ = LoadHashinit(**net_);
    (*net_)->eval();
  }
  static void TearDownTestSuite() {
    delete net_;
    net_ = nullptr;
  }
  void SetUp() override { SPADE_REQUIRE_SHARED(); }
  static RefinementNet* net_;
  static int64_t loaded_;
};
RefinementNet* RefinementParity::net_ = nullptr;
int64_t RefinementParity::loaded_ = 0;

TEST_F(RefinementParity, StrictLoadCoversEveryKey) { EXPECT_EQ(loaded_, 344); }

TEST_F(RefinementParity, DinoFusionMatchesTheReference) {
  torch::NoGradGuard no_grad;
  std::vector<at::Tensor> layers;
  for (int i = 1; i <= 4; ++i) layers.push_back(Fixture("dav2_rn" + std::to_string(i) + "_336x448.npy"));
  const at::Tensor expected = Fixture("spade_dino_fused32.npy");
  const at::Tensor fused = (*net_)->FuseDinoFeatures(layers);
  ASSERT_EQ(fused.sizes().vec(), expected.sizes().vec());
  // The rn fixtures are float16 (rounding up to 4.9e-4 on values up to 1.2); the reference fused the float32
  // maps. Tolerance 1e-3 absolute on values of std 0.036 (measured max error: 4.3e-5).
  const double err = MaxAbsDiff(fused, expected);
  EXPECT_LT(err, 1e-3) << "max |fused − reference| = " << err;
  RecordProperty("max_abs_error", Sci(err));
}

TEST_F(RefinementParity, EncoderStagesMatchTheReferenceStatistics) {
  torch::NoGradGuard no_grad;
  std::ifstream f(testing::FixturePath("spade_stats.json"));
  ASSERT_TRUE(f.good());
  const nlohmann::json stats = nlohmann::json::parse(f);
  const auto stages = (*net_)->EncoderStages(Fixture("spade_ga_inv.npy"), Fixture("spade_scale_dense_jbf.npy"),
                                             Fixture("spade_dino_fused32.npy"));
  ASSERT_EQ(stages.size(), 4u);
  for (int s = 0; s < 4; ++s) {
    const auto& ref = stats.at("encoder_stage" + std::to_string(s));
    EXPECT_EQ(stages[s].sizes().vec(), ref.at("shape").get<std::vector<int64_t>>()) << "stage " << s;
    // Stage maps have values up to ~11; 1e-4 relative to the map's std (1.2 .. 1.5).
    const double std_ref = ref.at("std").get<double>();
    EXPECT_NEAR(stages[s].mean().item<double>(), ref.at("mean").get<double>(), 1e-4 * std_ref) << "stage " << s;
    EXPECT_NEAR(stages[s].std(/*unbiased=*/false).item<double>(), std_ref, 1e-4 * std_ref) << "stage " << s;
    const auto first8 = ref.at("first8").get<std::vector<double>>();
    const at::Tensor flat = stages[s].flatten();
    for (size_t i = 0; i < first8.size(); ++i) {
      EXPECT_NEAR(flat[static_cast<int64_t>(i)].item<double>(), first8[i], 1e-4 * std_ref)
          << "stage " << s << " #" << i;
    }
  }
}

TEST_F(RefinementParity, ScaleMapMatchesTheReference) {
  torch::NoGradGuard no_grad;
  const at::Tensor expected = Fixture("spade_scales.npy");
  const at::Tensor scales = (*net_)->ForwardFromFused(
      Fixture("spade_ga_inv.npy"), Fixture("spade_scale_dense_jbf.npy"), Fixture("spade_dino_fused32.npy"));
  ASSERT_EQ(scales.sizes().vec(), expected.sizes().vec());
  // Target 1e-4 relative: max|e^ − reference| / max|reference| (scales lie in [0.96, 1.10]; measured 2.2e-7).
  const double err = MaxAbsDiff(scales, expected) / expected.abs().max().item<double>();
  EXPECT_LT(err, 1e-4) << "max relative error " << err;
  RecordProperty("max_rel_error", Sci(err));
  EXPECT_GE(scales.min().item<double>(), 0.0);
}

TEST(RefinementNet, GradientReachesEveryTrainableParameter) {
  torch::set_num_threads(2);
  torch::manual_seed(3);
  RefinementNet net;
  net->train();
  const SmallInputs in = MakeInputs(2, 64, 96);
  const at::Tensor out = net->forward(in.ga, in.scale, in.layers);
  ASSERT_EQ(out.sizes().vec(), (std::vector<int64_t>{2, 1, 64, 96}));
  (out * torch::randn_like(out)).sum().backward();
  int checked = 0;
  for (const auto& p : net->named_parameters()) {
    const at::Tensor& g = p.value().grad();
    // The reference never runs refinenet4.resConfUnit1 (no skip input at the coarsest level).
    if (p.key().rfind("scratch.refinenet4.resConfUnit1.", 0) == 0) {
      EXPECT_FALSE(g.defined() && g.abs().sum().item<double>() > 0) << p.key();
      continue;
    }
    ASSERT_TRUE(g.defined()) << "no gradient for " << p.key();
    EXPECT_GT(g.abs().sum().item<double>(), 0.0) << "zero gradient for " << p.key();
    ++checked;
  }
  EXPECT_EQ(checked, 308 - 4);
}

TEST(RefinementNet, BatchNormUsesBatchStatisticsInTrainAndRunningStatisticsInEval) {
  torch::set_num_threads(2);
  torch::manual_seed(5);
  RefinementOptions no_drop;
  no_drop.drop_path_max = 0.0;  // isolate BatchNorm from stochastic depth
  RefinementNet net(no_drop);
  const SmallInputs in = MakeInputs(2, 64, 96);
  const at::Tensor fused = net->FuseDinoFeatures(in.layers, {64, 96}).detach();
  torch::NoGradGuard no_grad;
  auto buffers = net->named_buffers();
  const at::Tensor mean = buffers["encoder.big_blocks.0.0.bn1.running_mean"];
  const at::Tensor tracked = buffers["encoder.big_blocks.0.0.bn1.num_batches_tracked"];

  net->eval();
  const at::Tensor mean_before = mean.clone();
  const at::Tensor eval_a = net->ForwardFromFused(in.ga, in.scale, fused);
  EXPECT_EQ(tracked.item<int64_t>(), 0);
  // Eval mode: running statistics are read, not updated; changing them changes the output.
  EXPECT_TRUE(torch::equal(mean, mean_before));
  for (auto& b : net->named_buffers()) {
    if (b.key().find("running_var") != std::string::npos) b.value().mul_(4.0);
  }
  const at::Tensor eval_b = net->ForwardFromFused(in.ga, in.scale, fused);
  EXPECT_GT(MaxAbsDiff(eval_a, eval_b), 1e-4);

  // Train mode: batch statistics, so the (altered) running statistics do not matter; they get updated.
  net->train();
  const at::Tensor train_a = net->ForwardFromFused(in.ga, in.scale, fused);
  EXPECT_EQ(tracked.item<int64_t>(), 1);
  EXPECT_FALSE(torch::equal(mean, mean_before));
  for (auto& b : net->named_buffers()) {
    if (b.key().find("running_var") != std::string::npos) b.value().fill_(123.0);
  }
  const at::Tensor train_b = net->ForwardFromFused(in.ga, in.scale, fused);
  EXPECT_LT(MaxAbsDiff(train_a, train_b), 1e-5);
  EXPECT_GT(MaxAbsDiff(train_a, eval_a), 1e-4);
}

// A default-architecture network with random weights (seed) in eval mode, drop path off, 2 threads.
RefinementNet EvalNetWithoutDropPath(uint64_t seed) {
  torch::set_num_threads(2);
  torch::manual_seed(seed);
  RefinementOptions no_drop;
  no_drop.drop_path_max = 0.0;
  RefinementNet net(no_drop);
  net->eval();
  return net;
}

// Inference (eval, no autograd) folds each BatchNorm into its convolution; eval mode with autograd on runs the
// BatchNorms. Both must agree for non-trivial statistics, and the fold must follow weights that change in place
// (loading) or are replaced (module->to, ToChannelsLast use set_data).
TEST(RefinementNet, FoldedBatchNormGivesTheBatchNormResult) {
  RefinementNet net = EvalNetWithoutDropPath(11);
  const SmallInputs in = MakeInputs(1, 64, 96);
  at::Tensor fused;
  {
    torch::NoGradGuard no_grad;
    fused = net->FuseDinoFeatures(in.layers, {64, 96});
    for (auto& b : net->named_buffers()) {
      if (b.key().find("running_mean") != std::string::npos) b.value().copy_(torch::randn_like(b.value()) * 0.3);
      if (b.key().find("running_var") != std::string::npos) b.value().copy_(torch::rand_like(b.value()) * 2 + 0.2);
    }
    for (auto& p : net->named_parameters()) {
      if (p.key().find(".bn") == std::string::npos) continue;
      if (p.key().find("weight") != std::string::npos) p.value().copy_(torch::rand_like(p.value()) + 0.5);
      if (p.key().find("bias") != std::string::npos) p.value().copy_(torch::randn_like(p.value()) * 0.2);
    }
  }
  auto unfolded = [&] { return net->ForwardFromFused(in.ga, in.scale, fused).detach(); };  // autograd on
  auto folded = [&] {
    torch::NoGradGuard no_grad;
    return net->ForwardFromFused(in.ga, in.scale, fused);
  };
  auto relative = [](const at::Tensor& a, const at::Tensor& b) {
    return MaxAbsDiff(a, b) / b.abs().max().item<double>();
  };
  const at::Tensor reference = unfolded();
  EXPECT_LT(relative(folded(), reference), 1e-5);

  // In place (as a checkpoint load does): the next inference folds the new statistics.
  {
    torch::NoGradGuard no_grad;
    net->named_buffers()["encoder.big_blocks.0.0.bn1.running_var"].mul_(3.0);
  }
  const at::Tensor reference_b = unfolded();
  ASSERT_GT(relative(reference_b, reference), 1e-4);
  EXPECT_LT(relative(folded(), reference_b), 1e-5);

  // Replaced storage (set_data, as module->to() and ToChannelsLast do): folded again as well.
  {
    torch::NoGradGuard no_grad;
    at::Tensor w = net->named_parameters()["encoder.big_blocks.0.0.conv2.weight"];
    w.set_data(w * 1.5);
  }
  const at::Tensor reference_c = unfolded();
  ASSERT_GT(relative(reference_c, reference_b), 1e-4);
  EXPECT_LT(relative(folded(), reference_c), 1e-5);
}

// With channels-last weights (the bf16 CPU network's layout) inference runs each block's CBAM fused
// (nn/cpu_kernels.h); it must give the unfused forward's result (autograd on: BatchNorm and CBAM as separate
// ops), in float32 to rounding and in bfloat16 to that precision. Batch 2 checks the per-element offsets.
TEST(RefinementNet, ChannelsLastInferenceEqualsTheUnfusedForward) {
  RefinementNet net = EvalNetWithoutDropPath(12);
  ToChannelsLast(*net);
  const SmallInputs in = MakeInputs(2, 56, 84);
  at::Tensor fused;
  {
    torch::NoGradGuard no_grad;
    for (auto& b : net->named_buffers()) {
      if (b.key().find("running_var") != std::string::npos) b.value().copy_(torch::rand_like(b.value()) * 2 + 0.2);
    }
    fused = net->FuseDinoFeatures(in.layers, {56, 84});
  }
  const at::Tensor reference = net->ForwardFromFused(in.ga, in.scale, fused).detach();
  auto inference = [&](c10::ScalarType type) {
    torch::NoGradGuard no_grad;
    return net->ForwardFromFused(in.ga.to(type), in.scale.to(type), fused.to(type)).to(torch::kFloat);
  };
  const double range = reference.abs().max().item<double>();
  EXPECT_LT(MaxAbsDiff(inference(torch::kFloat), reference) / range, 1e-5);
  net->to(torch::kBFloat16);
  ToChannelsLast(*net);
  const at::Tensor bf16 = inference(torch::kBFloat16);
  EXPECT_LT((bf16 - reference).abs().median().item<double>() / range, 1e-2);
}

// The shifted-window relative-position bias equals grid_sample of the table at (query − key)/2, including keys
// exactly on the border (p = ±1), several groups and a batch of 2; it declines sizes and positions it cannot do.
TEST(RefinementNet, ShiftedWindowBiasEqualsGridSampleOfTheTable) {
  torch::manual_seed(3);
  const int64_t batch = 2, groups = 2, heads = 4, h = 9, w = 13, hk = 3, wk = 4;
  const at::Tensor table = torch::randn({heads, 2 * h - 1, 2 * w - 1});
  at::Tensor pos = torch::rand({batch * groups, hk, wk, 2}) * 2 - 1;
  pos[0][0][0] = torch::tensor({-1.0f, -1.0f});
  pos[1][2][3] = torch::tensor({1.0f, 1.0f});
  pos[2][1][2] = torch::tensor({-1.0f, 1.0f});
  const at::Tensor bias = refinement_detail::ShiftedWindowBias(table, pos, batch, groups, h, w);
  ASSERT_TRUE(bias.defined());
  ASSERT_EQ(bias.sizes().vec(), (std::vector<int64_t>{batch * heads, hk * wk, h * w}));

  // Reference: grid_sample (bilinear, zeros, align_corners) at the displacement of every query/key pair.
  const auto ys = torch::arange(h, torch::kFloat).div(h - 1).mul(2).sub(1);
  const auto xs = torch::arange(w, torch::kFloat).div(w - 1).mul(2).sub(1);
  const auto grid = torch::meshgrid({ys, xs}, "ij");
  const at::Tensor query = torch::stack({grid[0], grid[1]}, -1).reshape({1, h * w, 1, 2});
  const at::Tensor displacement = (query - pos.reshape({batch * groups, 1, hk * wk, 2})).mul(0.5);
  const at::Tensor tables = table.unsqueeze(0).expand({batch, -1, -1, -1}).reshape(
      {batch * groups, heads / groups, 2 * h - 1, 2 * w - 1});
  const at::Tensor expected = at::grid_sampler(tables, displacement.flip({-1}), 0, 0, true)
                                  .reshape({batch * heads, h * w, hk * wk})
                                  .transpose(1, 2);
  EXPECT_LT(MaxAbsDiff(bias, expected), 1e-5);

  EXPECT_FALSE(refinement_detail::ShiftedWindowBias(table, pos, batch, groups, h + 1, w).defined());
  at::Tensor outside = pos.clone();
  outside[1][0][0][1] = 1.01f;
  EXPECT_FALSE(refinement_detail::ShiftedWindowBias(table, outside, batch, groups, h, w).defined());
}

TEST(RefinementNet, DropPathIsStochasticInTrainAndIdentityInEval) {
  torch::set_num_threads(2);
  torch::manual_seed(7);
  RefinementNet net;  // drop path up to 0.2
  RefinementOptions no_drop;
  no_drop.drop_path_max = 0.0;
  RefinementNet plain(no_drop);
  CopyState(*plain, *net);
  const SmallInputs in = MakeInputs(2, 64, 96);
  torch::NoGradGuard no_grad;
  const at::Tensor fused = net->FuseDinoFeatures(in.layers, {64, 96});

  // Eval: deterministic, and the same as a network without drop path.
  net->eval();
  plain->eval();
  const at::Tensor e1 = net->ForwardFromFused(in.ga, in.scale, fused);
  const at::Tensor e2 = net->ForwardFromFused(in.ga, in.scale, fused);
  EXPECT_TRUE(torch::equal(e1, e2));
  EXPECT_LT(MaxAbsDiff(e1, plain->ForwardFromFused(in.ga, in.scale, fused)), 1e-6);

  // Train: BatchNorm is deterministic given the batch, so differences between passes come from drop path.
  net->train();
  plain->train();
  const at::Tensor reference = plain->ForwardFromFused(in.ga, in.scale, fused);
  int differing = 0;
  for (int i = 0; i < 6; ++i) {
    if (MaxAbsDiff(net->ForwardFromFused(in.ga, in.scale, fused), reference) > 1e-5) ++differing;
  }
  EXPECT_GE(differing, 3) << "drop path rarely fired in 6 train passes";
  // Without drop path, train passes repeat exactly.
  EXPECT_LT(MaxAbsDiff(plain->ForwardFromFused(in.ga, in.scale, fused), reference), 1e-6);
}

TEST(RefinementNet, BatchOfTwoEqualsTwoBatchesOfOne) {
  torch::set_num_threads(2);
  torch::manual_seed(11);
  RefinementNet net;
  net->eval();
  torch::NoGradGuard no_grad;
  const SmallInputs in = MakeInputs(2, 96, 128);
  const at::Tensor both = net->forward(in.ga, in.scale, in.layers);
  for (int64_t b = 0; b < 2; ++b) {
    std::vector<at::Tensor> layers;
    for (const auto& l : in.layers) layers.push_back(l.narrow(0, b, 1));
    const at::Tensor one = net->forward(in.ga.narrow(0, b, 1), in.scale.narrow(0, b, 1), layers);
    EXPECT_LT(MaxAbsDiff(one, both.narrow(0, b, 1)), 1e-5) << "batch element " << b;
  }
  // The grid cache is keyed by size: another size in between does not disturb the first.
  const SmallInputs other = MakeInputs(1, 64, 96);
  (void)net->forward(other.ga, other.scale, other.layers);
  EXPECT_LT(MaxAbsDiff(net->forward(in.ga, in.scale, in.layers), both), 1e-6);
}

TEST(RefinementNet, BFloat16ForwardTracksFloat32) {
  torch::set_num_threads(2);
  torch::manual_seed(13);
  RefinementNet net;
  net->eval();
  torch::NoGradGuard no_grad;
  const SmallInputs in = MakeInputs(1, 64, 96);
  const at::Tensor fp32 = net->forward(in.ga, in.scale, in.layers);
  net->to(at::kBFloat16);
  std::vector<at::Tensor> layers;
  for (const auto& l : in.layers) layers.push_back(l.to(at::kBFloat16));
  const at::Tensor bf16 = net->forward(in.ga.to(at::kBFloat16), in.scale.to(at::kBFloat16), layers);
  EXPECT_EQ(bf16.scalar_type(), at::kBFloat16);
  // bfloat16 keeps 8 significant bits; through ~40 layers the scale map stays within a few percent.
  const double err = MaxAbsDiff(bf16.to(at::kFloat), fp32) / fp32.abs().max().item<double>();
  EXPECT_LT(err, 5e-2) << "bf16 vs fp32 relative error " << err;
  RecordProperty("max_rel_error", Sci(err));
}

}  // namespace
}  // namespace spade
