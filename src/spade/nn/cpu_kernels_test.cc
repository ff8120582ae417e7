#include "spade/nn/cpu_kernels.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace spade {
namespace {

// One batch element of a channels-last map as [pixels, channels] rows; 19 and 40 channels exercise the
// kernels' 16-lane blocks and their remainders.
at::Tensor Rows(int64_t pixels, int64_t channels, c10::ScalarType type) {
  return (torch::randn({pixels, channels}) * 2).to(type).contiguous();
}

// float32 gains holding values of the map's type (the sigmoids that produce them run in that type).
at::Tensor Gains(int64_t n, c10::ScalarType type) { return torch::rand({n}).to(type).to(torch::kFloat).contiguous(); }

const uint16_t* Bits(const at::Tensor& t) { return reinterpret_cast<const uint16_t*>(t.data_ptr<at::BFloat16>()); }
uint16_t* MutableBits(at::Tensor& t) { return reinterpret_cast<uint16_t*>(t.data_ptr<at::BFloat16>()); }

TEST(CpuKernels, ChannelSumMaxEqualsTheReductions) {
  torch::manual_seed(1);
  for (const auto type : {torch::kFloat, torch::kBFloat16}) {
    for (const int64_t channels : {19, 40}) {
      const int64_t pixels = 333;
      const at::Tensor f = Rows(pixels, channels, type);
      std::vector<float> sum(channels, 0.0f), max(channels, -std::numeric_limits<float>::infinity());
      // Two calls over a split range accumulate like one.
      for (const auto& [begin, end] : {std::pair<int64_t, int64_t>{0, 100}, {100, pixels}}) {
        if (type == torch::kFloat) {
          cpu::ChannelSumMax(f.data_ptr<float>(), channels, begin, end, sum.data(), max.data());
        } else {
          cpu::ChannelSumMax(Bits(f), channels, begin, end, sum.data(), max.data());
        }
      }
      const at::Tensor values = f.to(torch::kFloat);
      const at::Tensor got_sum = torch::from_blob(sum.data(), {channels}, torch::kFloat);
      const at::Tensor got_max = torch::from_blob(max.data(), {channels}, torch::kFloat);
      EXPECT_LT((got_sum - values.sum(0)).abs().max().item<float>(), 1e-3) << channels;
      EXPECT_TRUE(at::equal(got_max, values.amax(0))) << channels;
    }
  }
}

TEST(CpuKernels, GatedChannelMeanMaxRoundsLikeTheUnfusedOps) {
  torch::manual_seed(2);
  for (const auto type : {torch::kFloat, torch::kBFloat16}) {
    for (const int64_t channels : {19, 40}) {
      const int64_t pixels = 211;
      const at::Tensor f = Rows(pixels, channels, type);
      const at::Tensor scale = Gains(channels, type);
      at::Tensor pooled = at::empty({pixels, 2}, f.options());
      if (type == torch::kFloat) {
        cpu::GatedChannelMeanMax(f.data_ptr<float>(), scale.data_ptr<float>(), channels, 0, pixels,
                                 pooled.data_ptr<float>());
      } else {
        cpu::GatedChannelMeanMax(Bits(f), scale.data_ptr<float>(), channels, 0, pixels, MutableBits(pooled));
      }
      // The unfused sequence: g = scale·f in the map's type, then its mean and maximum over channels.
      const at::Tensor g = scale.to(type) * f;
      const at::Tensor mean = g.mean(1).to(torch::kFloat), max = g.amax(1).to(torch::kFloat);
      const double step = type == torch::kFloat ? 1e-6 : 1.0 / 128;  // one rounding step of the mean
      EXPECT_TRUE(at::all(at::le((pooled.select(1, 0).to(torch::kFloat) - mean).abs(), mean.abs() * step + 1e-6))
                      .item<bool>())
          << channels;
      EXPECT_TRUE(at::equal(pooled.select(1, 1).to(torch::kFloat), max)) << channels;
    }
  }
}

TEST(CpuKernels, GatedResidualReluEqualsAddcmulAndRelu) {
  torch::manual_seed(3);
  for (const auto type : {torch::kFloat, torch::kBFloat16}) {
    const int64_t pixels = 97, channels = 40;
    const at::Tensor x = Rows(pixels, channels, type), f = Rows(pixels, channels, type);
    const at::Tensor scale = Gains(channels, type), gate = Gains(pixels, type);
    at::Tensor out = at::empty_like(x);
    if (type == torch::kFloat) {
      cpu::GatedResidualRelu(x.data_ptr<float>(), f.data_ptr<float>(), scale.data_ptr<float>(),
                             gate.data_ptr<float>(), channels, 0, pixels, out.data_ptr<float>());
    } else {
      cpu::GatedResidualRelu(Bits(x), Bits(f), scale.data_ptr<float>(), gate.data_ptr<float>(), channels, 0, pixels,
                             MutableBits(out));
    }
    const at::Tensor g = scale.to(type) * f;
    const at::Tensor expected = at::addcmul(x, gate.to(type).unsqueeze(1), g).relu_();
    // bfloat16: the same value (both round the float32 result once); float32: LibTorch may fuse the multiply-add.
    if (type == torch::kBFloat16) {
      EXPECT_TRUE(at::equal(out, expected));
    } else {
      EXPECT_LT((out - expected).abs().max().item<float>(), 1e-6 * expected.abs().max().item<float>());
    }
    EXPECT_GE(out.min().item<float>(), 0.0f);
  }
}

TEST(CpuKernels, BFloat16RoundingKeepsNaNAndRoundsToNearestEven) {
  // y = x + gate·f with x = f = 1: 1 + 2^-8 is halfway between 1 and 1 + 2^-7 (ties to even: 1), 1 + 3·2^-8
  // halfway between 1 + 2^-7 and 1 + 2^-6 (even: 1 + 2^-6); a NaN residual stays NaN through the ReLU.
  const int64_t pixels = 3, channels = 1;
  const at::Tensor x =
      torch::tensor({1.0f, 1.0f, std::numeric_limits<float>::quiet_NaN()}).to(torch::kBFloat16).reshape({3, 1});
  const at::Tensor f = at::ones({pixels, channels}, torch::kBFloat16);
  const std::vector<float> scale = {1.0f}, gate = {1.0f / 256, 3.0f / 256, 1.0f};
  at::Tensor out = at::empty_like(x);
  cpu::GatedResidualRelu(Bits(x), Bits(f), scale.data(), gate.data(), channels, 0, pixels, MutableBits(out));
  EXPECT_EQ(out[0][0].item<float>(), 1.0f);
  EXPECT_EQ(out[1][0].item<float>(), 1.0f + 1.0f / 64);
  EXPECT_TRUE(std::isnan(out[2][0].item<float>()));
}

}  // namespace
}  // namespace spade
