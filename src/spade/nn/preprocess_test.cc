// PreprocessImage (straight from 8-bit pixels to the network-size tensor) against the tensor version it replaced
// (x/255 and normalisation on a full-resolution float copy, then at::upsample_*), on random images that are
// shrunk, enlarged and kept, in both modes. The FLSea / DA V2 fixture parity is in dav2_test.cc.
#include "spade/nn/preprocess.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <random>
#include <string>

#include "spade/geometry/tensor_convert.h"
#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade {
namespace {

at::Tensor Normalise(const at::Tensor& x01, const ImageNormalization& n) {
  const auto opts = torch::TensorOptions().dtype(x01.scalar_type());
  const auto mean = torch::tensor({n.mean[0], n.mean[1], n.mean[2]}, torch::kFloat64).to(opts).view({1, 3, 1, 1});
  const auto std = torch::tensor({n.std[0], n.std[1], n.std[2]}, torch::kFloat64).to(opts).view({1, 3, 1, 1});
  return (x01 - mean) / std;
}

// The official order (SPEC §1): float64 x/255, bicubic, normalise, float32; the fixed order: float32 x/255,
// normalise, bilinear.
at::Tensor Reference(const ImageU8& image, const PreprocessOptions& options) {
  const ImageSize size = NetworkInputSize(image.size, options);
  const auto u8 = ImageToTensor(image);
  if (options.mode == PreprocessMode::kOfficial) {
    auto x = u8.to(torch::kFloat64) / 255.0;
    if (size != image.size) x = at::upsample_bicubic2d(x, {size.height, size.width}, false);
    return Normalise(x, options.normalization).to(torch::kFloat32);
  }
  auto x = Normalise(u8.to(torch::kFloat32) / 255.0f, options.normalization);
  if (size != image.size) x = at::upsample_bilinear2d(x, {size.height, size.width}, false);
  return x;
}

ImageU8 RandomImage(ImageSize size, unsigned seed) {
  std::mt19937 rng(seed);
  ImageU8 image(size, 3);
  for (auto& v : image.data) v = static_cast<uint8_t>(rng() & 0xff);
  return image;
}

TEST(Preprocess, MatchesTheTensorVersionInBothModes) {
  for (const PreprocessMode mode : {PreprocessMode::kOfficial, PreprocessMode::kFixed}) {
    PreprocessOptions options;
    options.mode = mode;
    const ImageSize net = NetworkInputSize({608, 968}, options);
    // Shrink (the FLSea size and a 4000x3000-like aspect), enlarge, and the network size itself.
    for (const ImageSize size : {ImageSize{608, 968}, ImageSize{301, 403}, ImageSize{97, 131}, net}) {
      const ImageU8 image = RandomImage(size, static_cast<unsigned>(size.width * 7 + size.height));
      const auto got = PreprocessImage(image, options);
      const auto want = Reference(image, options);
      ASSERT_EQ(got.sizes(), want.sizes()) << size.ToString();
      ASSERT_EQ(got.scalar_type(), torch::kFloat32);
      // Values up to ~2.6: a float32 ulp is 2.4e-7; the sums may round differently (FMA) by about one ulp.
      const double err = (got - want).abs().max().item<double>();
      EXPECT_LT(err, 1e-6) << (mode == PreprocessMode::kOfficial ? "official " : "fixed ") << size.ToString();
    }
  }
}

TEST(Preprocess, OfficialSizeRefusesExtremeAspectRatios) {
  PreprocessOptions options;
  options.mode = PreprocessMode::kOfficial;
  EXPECT_EQ(NetworkInputSize({608, 968}, options), (ImageSize{518, 826}));
  EXPECT_EQ(NetworkInputSize({500, 4000}, options), (ImageSize{518, 4144}));  // 8:1, the longest handled
  // 8x2000 would become 518x129500; 1x50 000 000 would overflow int.
  for (const ImageSize extreme : {ImageSize{8, 2000}, ImageSize{2000, 8}, ImageSize{1, 50000000}}) {
    try {
      NetworkInputSize(extreme, options);
      ADD_FAILURE() << extreme.ToString() << " accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("beyond the longest side handled (4144 pixels)"), std::string::npos)
          << e.what();
    }
  }
  options.mode = PreprocessMode::kFixed;  // the fixed size takes any image
  EXPECT_EQ(NetworkInputSize({8, 2000}, options), options.fixed_size);
}

// --input-size 5000 ran for hours: the lower bound of both sides is capped, and so is the area it gives.
TEST(Preprocess, OfficialInputSizeIsBounded) {
  PreprocessOptions options;
  options.mode = PreprocessMode::kOfficial;
  options.official_input_size = PreprocessOptions::kMaxOfficialInputSize;
  options.Check();
  EXPECT_EQ(NetworkInputSize({500, 500}, options), (ImageSize{2044, 2044}));
  testing::ExpectErrorContaining([&] { NetworkInputSize({608, 968}, options); },
                                 {"a 608x968 image would enter the network at 2044x3248", "lower --input-size"});
  options.official_input_size = 5000;
  testing::ExpectErrorContaining([&] { options.Check(); },
                                 {"official_input_size (--input-size) must be in 1..2044, got 5000"});
  options.official_input_size = 0;
  EXPECT_THROW(options.Check(), Error);
}

// The frame-size resize (its own row-parallel loop) gives LibTorch's bilinear align_corners result: up and down,
// a single output row or column, the same size, a strided or reduced-precision input.
TEST(ResizeAlignCornersInto, EqualsLibTorchBilinear) {
  torch::manual_seed(5);
  const at::Tensor map = torch::rand({1, 1, 37, 53}) * 10;
  for (const ImageSize size : {ImageSize{100, 97}, ImageSize{20, 31}, ImageSize{1, 60}, ImageSize{45, 1},
                               ImageSize{37, 53}}) {
    for (const at::Tensor& input : {map, map.transpose(2, 3).contiguous().transpose(2, 3), map.to(torch::kBFloat16)}) {
      std::vector<float> out(static_cast<size_t>(size.NumPixels()), -1.0f);
      ResizeAlignCornersInto(input, size, out.data());
      const at::Tensor expected =
          at::upsample_bilinear2d(input.to(torch::kFloat), {size.height, size.width}, /*align_corners=*/true);
      const at::Tensor got = torch::from_blob(out.data(), {1, 1, size.height, size.width}, torch::kFloat);
      // The same taps and weights; the float32 sums are ordered differently (a few ulps).
      EXPECT_LT((got - expected).abs().max().item<double>(), 5e-6 * expected.abs().max().item<double>())
          << size.ToString() << " " << input.scalar_type() << " strides " << input.strides();
    }
  }
}

}  // namespace
}  // namespace spade
