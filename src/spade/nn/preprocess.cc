#include "spade/nn/preprocess.h"

#include <ATen/Parallel.h>
#include <torch/torch.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "spade/util/check.h"

namespace spade {
namespace F = torch::nn::functional;

namespace {

// Source taps of one output coordinate, as PyTorch's upsample kernels compute them (align_corners false):
// src = (in/out)·(dst + 0.5) − 0.5.
struct CubicTap {
  std::array<int64_t, 4> index;  // clamped to [0, in − 1]
  std::array<double, 4> weight;
};
struct LinearTap {
  std::array<int64_t, 2> index;
  std::array<float, 2> weight;
};

// Keys' cubic convolution kernel with A = −0.75 (PyTorch's get_cubic_upsample_coefficients).
std::vector<CubicTap> CubicTaps(int64_t in, int64_t out) {
  constexpr double A = -0.75;
  auto near = [](double x) { return ((A + 2) * x - (A + 3)) * x * x + 1; };          // |x| <= 1
  auto far = [](double x) { return ((A * x - 5 * A) * x + 8 * A) * x - 4 * A; };  // 1 < |x| < 2
  const double scale = static_cast<double>(in) / static_cast<double>(out);
  std::vector<CubicTap> taps(static_cast<size_t>(out));
  for (int64_t d = 0; d < out; ++d) {
    const double real = scale * (static_cast<double>(d) + 0.5) - 0.5;
    const double floor = std::floor(real);
    const double t = real - floor;
    auto& tap = taps[static_cast<size_t>(d)];
    tap.weight = {far(t + 1.0), near(t), near(1.0 - t), far(2.0 - t)};
    for (int j = 0; j < 4; ++j) {
      tap.index[j] = std::clamp<int64_t>(static_cast<int64_t>(floor) - 1 + j, 0, in - 1);
    }
  }
  return taps;
}

// PyTorch's (1.13 CPU) linear taps: a float32 scale in/out, the source coordinate scale·(d + 0.5) − 0.5 in double,
// negative ones clamped to 0, the weights rounded to float32.
std::vector<LinearTap> LinearTaps(int64_t in, int64_t out) {
  const double scale = static_cast<float>(in) / static_cast<float>(out);
  std::vector<LinearTap> taps(static_cast<size_t>(out));
  for (int64_t d = 0; d < out; ++d) {
    const double real = std::max(scale * (static_cast<double>(d) + 0.5) - 0.5, 0.0);
    const int64_t i0 = static_cast<int64_t>(real);
    const int64_t offset = i0 < in - 1 ? 1 : 0;
    const float lambda1 = static_cast<float>(std::min(std::max(real - static_cast<double>(i0), 0.0), 1.0));
    taps[static_cast<size_t>(d)] = {{i0, i0 + offset}, {1.0f - lambda1, lambda1}};
  }
  return taps;
}

// The same for align_corners = true: source coordinate (in − 1)/(out − 1)·d, the scale in float32 as LibTorch's.
std::vector<LinearTap> AlignCornersTaps(int64_t in, int64_t out) {
  const float scale = out > 1 ? static_cast<float>(in - 1) / static_cast<float>(out - 1) : 0.0f;
  std::vector<LinearTap> taps(static_cast<size_t>(out));
  for (int64_t d = 0; d < out; ++d) {
    const float real = scale * static_cast<float>(d);
    const int64_t i0 = static_cast<int64_t>(real);
    const int64_t offset = i0 < in - 1 ? 1 : 0;
    const float lambda1 = std::min(std::max(real - static_cast<float>(i0), 0.0f), 1.0f);
    taps[static_cast<size_t>(d)] = {{i0, i0 + offset}, {1.0f - lambda1, lambda1}};
  }
  return taps;
}

}  // namespace

at::Tensor PreprocessImage(const ImageU8& image, const PreprocessOptions& options) {
  options.Check();
  SPADE_CHECK(image.channels == 3, "expected an RGB image with 3 channels, got ", image.channels);
  SPADE_CHECK(!image.size.Empty(), "image is empty");
  const ImageSize size = NetworkInputSize(image.size, options);
  // Straight from the 8-bit pixels to the network-size tensor: each output value reads its 16 (bicubic) or 4
  // (bilinear) source pixels, converted and normalised on the fly, so no full-resolution float copy of the
  // frame is made (a 4000x3000 frame would need 288 MB in float64). Same operations in the same order as
  // the tensor version (x/255, [normalise,] resize, [normalise,] cast), see ResizeReference in the test.
  at::Tensor out = torch::empty({1, 3, size.height, size.width}, torch::kFloat32);
  float* dst = out.data_ptr<float>();
  const uint8_t* src = image.data.data();
  const int64_t in_h = image.size.height, in_w = image.size.width, out_h = size.height, out_w = size.width;
  const int64_t plane = out_h * out_w;
  const auto& n = options.normalization;
  if (options.mode == PreprocessMode::kOfficial) {
    // x/255 in float64, bicubic (A = -0.75, half-pixel centres, clamped taps) in float64, normalise, float32.
    const auto taps_y = CubicTaps(in_h, out_h), taps_x = CubicTaps(in_w, out_w);
    for (int64_t oy = 0; oy < out_h; ++oy) {
      const CubicTap& ty = taps_y[static_cast<size_t>(oy)];
      for (int64_t ox = 0; ox < out_w; ++ox) {
        const CubicTap& tx = taps_x[static_cast<size_t>(ox)];
        for (int c = 0; c < 3; ++c) {
          double value = 0.0;
          for (int j = 0; j < 4; ++j) {
            const uint8_t* row = src + (ty.index[j] * in_w) * 3 + c;
            double along_x = 0.0;
            for (int i = 0; i < 4; ++i) along_x += (static_cast<double>(row[tx.index[i] * 3]) / 255.0) * tx.weight[i];
            value += along_x * ty.weight[j];
          }
          dst[c * plane + oy * out_w + ox] = static_cast<float>((value - n.mean[c]) / n.std[c]);
        }
      }
    }
    return out;
  }
  // x/255 and normalisation in float32 per source pixel, then bilinear (align_corners false, no antialias).
  std::array<std::array<float, 256>, 3> normalised;  // the 256 possible values of each channel
  for (int c = 0; c < 3; ++c) {
    const float mean = static_cast<float>(n.mean[c]), std = static_cast<float>(n.std[c]);
    for (int v = 0; v < 256; ++v) normalised[c][v] = (static_cast<float>(v) / 255.0f - mean) / std;
  }
  const auto taps_y = LinearTaps(in_h, out_h), taps_x = LinearTaps(in_w, out_w);
  for (int64_t oy = 0; oy < out_h; ++oy) {
    const LinearTap& ty = taps_y[static_cast<size_t>(oy)];
    const uint8_t* row0 = src + ty.index[0] * in_w * 3;
    const uint8_t* row1 = src + ty.index[1] * in_w * 3;
    for (int64_t ox = 0; ox < out_w; ++ox) {
      const LinearTap& tx = taps_x[static_cast<size_t>(ox)];
      for (int c = 0; c < 3; ++c) {
        const auto& lut = normalised[c];
        const float top = lut[row0[tx.index[0] * 3 + c]] * tx.weight[0] + lut[row0[tx.index[1] * 3 + c]] * tx.weight[1];
        const float bottom =
            lut[row1[tx.index[0] * 3 + c]] * tx.weight[0] + lut[row1[tx.index[1] * 3 + c]] * tx.weight[1];
        dst[c * plane + oy * out_w + ox] = top * ty.weight[0] + bottom * ty.weight[1];
      }
    }
  }
  return out;
}

at::Tensor ResizeAlignCorners(const at::Tensor& map, ImageSize size) {
  SPADE_CHECK(map.dim() == 3 || map.dim() == 4, "expected a [B, H, W] or [B, C, H, W] map, got ", map.sizes());
  auto x = map.dim() == 3 ? map.unsqueeze(1) : map;
  if (x.size(2) != size.height || x.size(3) != size.width) {
    x = F::interpolate(x, F::InterpolateFuncOptions()
                              .size(std::vector<int64_t>{size.height, size.width})
                              .mode(torch::kBilinear)
                              .align_corners(true));
  }
  return map.dim() == 3 ? x.squeeze(1) : x;
}

void ResizeAlignCornersInto(const at::Tensor& map, ImageSize size, float* out) {
  SPADE_CHECK(map.numel() > 0 && map.dim() >= 2 && map.numel() == map.size(-1) * map.size(-2), "expected one map, got ",
              map.sizes());
  const auto x = map.reshape({1, 1, map.size(-2), map.size(-1)}).to(torch::kCPU, torch::kFloat32).contiguous();
  const int64_t h = x.size(2), w = x.size(3);
  if (h == size.height && w == size.width) {
    torch::from_blob(out, {1, 1, h, w}, torch::kFloat32).copy_(x);
    return;
  }
  // LibTorch 1.13 runs a single-channel resize on one thread (it splits the work over channels); here output rows
  // go to all of them. 336x448 → 608x968, 2 threads: 2.5 → 0.4 ms. LibTorch's taps and weights; its sums are
  // ordered differently (agreement to a few float32 ulps).
  const auto taps_y = AlignCornersTaps(h, size.height), taps_x = AlignCornersTaps(w, size.width);
  const float* in = x.data_ptr<float>();
  at::parallel_for(0, size.height, 16, [&](int64_t begin, int64_t end) {
    for (int64_t y = begin; y < end; ++y) {
      const LinearTap& ty = taps_y[static_cast<size_t>(y)];
      const float* top = in + ty.index[0] * w;
      const float* bottom = in + ty.index[1] * w;
      float* row = out + y * size.width;
      for (int64_t c = 0; c < size.width; ++c) {
        const LinearTap& tx = taps_x[static_cast<size_t>(c)];
        row[c] = ty.weight[0] * tx.weight[0] * top[tx.index[0]] + ty.weight[0] * tx.weight[1] * top[tx.index[1]] +
                 ty.weight[1] * tx.weight[0] * bottom[tx.index[0]] + ty.weight[1] * tx.weight[1] * bottom[tx.index[1]];
      }
    }
  });
}

}  // namespace spade
