#include "spade/io/colorize.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "spade/io/image_io.h"
#include "spade/util/check.h"
#include "spade/util/statistics.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

// Degree-5 (turbo) and degree-6 (inferno) polynomial fits, coefficients from c0 upwards, per channel.
constexpr double kTurbo[3][6] = {
    {0.13572138, 4.61539260, -42.66032258, 132.13108234, -152.94239396, 59.28637943},
    {0.09140261, 2.19418839, 4.84296658, -14.18503333, 4.27729857, 2.82956604},
    {0.10667330, 12.64194608, -60.58204836, 110.36276771, -89.90310912, 27.34824973}};
constexpr double kInferno[3][7] = {
    {0.0002189403691192265, 0.1065134194856116, 11.60249308247187, -41.70399613139459, 77.162935699427,
     -71.31942824499214, 25.13112622477341},
    {0.001651004631001012, 0.5639564367884091, -3.972853965665698, 17.43639888205313, -33.40235894210092,
     32.62606426397723, -12.24266895238567},
    {-0.01948089843709184, 3.932712388889277, -15.9423941062914, 44.35414519872813, -81.80730925738993,
     73.20951985803202, -23.07032500287172}};

template <size_t N>
std::uint8_t Channel(const double (&c)[N], double t) {
  double v = 0;
  for (size_t i = N; i-- > 0;) v = v * t + c[i];
  return static_cast<std::uint8_t>(std::lround(std::clamp(v, 0.0, 1.0) * 255.0));
}

ColorRange ChooseRange(const std::vector<float>& values, const ColorizeOptions& o) {
  ColorRange r;
  if (o.max_value > o.min_value) {
    r.low = o.min_value;
    r.high = o.max_value;
  } else {
    const std::vector<double> v(values.begin(), values.end());
    r.low = static_cast<float>(Percentile(v, o.low_percentile));
    r.high = static_cast<float>(Percentile(v, o.high_percentile));
  }
  if (!(r.high > r.low)) r.high = r.low + std::max(1e-6f, std::fabs(r.low) * 1e-6f);  // constant map
  return r;
}

// `t_of(i)` gives t for pixel i or a negative number for an invalid (black) pixel.
template <typename TOf>
ImageU8 Paint(ImageSize size, const ColorizeOptions& o, TOf t_of) {
  ImageU8 image(size, 3, 0);
  for (long long i = 0; i < size.NumPixels(); ++i) {
    const float t = t_of(i);
    if (t >= 0) ColormapRgb(o.colormap, t, &image.data[static_cast<size_t>(i) * 3]);
  }
  return image;
}

// Appends a bar on the right: top = t 1 (near/warm), bottom = t 0, with labels value(t).
ImageU8 AddColourBar(const ImageU8& picture, const ColorizeOptions& o, float value_at_top, float value_at_bottom,
                     const std::string& unit) {
  const int h = picture.size.height, w = picture.size.width, bw = o.colour_bar_width;
  cv::Mat canvas(h, w + bw, CV_8UC3, cv::Scalar(0, 0, 0));
  for (int r = 0; r < h; ++r) std::memcpy(canvas.ptr<std::uint8_t>(r), &picture.data[static_cast<size_t>(r) * w * 3], w * 3);
  const int margin = std::max(4, h / 40), x0 = w + 4, strip = std::max(6, bw / 5);
  const int y0 = margin, y1 = h - margin - 1;
  for (int y = y0; y <= y1; ++y) {
    std::uint8_t rgb[3];
    ColormapRgb(o.colormap, 1.0f - static_cast<float>(y - y0) / std::max(1, y1 - y0), rgb);
    cv::line(canvas, {x0, y}, {x0 + strip - 1, y}, cv::Scalar(rgb[0], rgb[1], rgb[2]));  // canvas is RGB
  }
  const double scale = std::clamp(h / 600.0, 0.3, 1.0) * 0.45;
  for (int i = 0; i <= 4; ++i) {
    const float f = i / 4.0f;
    const int y = y0 + static_cast<int>(std::lround(f * (y1 - y0)));
    const float v = value_at_top + f * (value_at_bottom - value_at_top);
    char label[32];
    std::snprintf(label, sizeof(label), std::fabs(v) >= 100 ? "%.0f%s" : std::fabs(v) >= 0.1 ? "%.2g%s" : "%.3g%s",
                  v, unit.c_str());
    if (std::fabs(v) >= 10 && std::fabs(v) < 100) std::snprintf(label, sizeof(label), "%.1f%s", v, unit.c_str());
    cv::line(canvas, {x0 + strip, y}, {x0 + strip + 3, y}, cv::Scalar(255, 255, 255));
    cv::putText(canvas, label, {x0 + strip + 5, std::clamp(y + 4, 10, h - 2)}, cv::FONT_HERSHEY_SIMPLEX, scale,
                cv::Scalar(255, 255, 255), 1, cv::LINE_AA);
  }
  ImageU8 out({h, w + bw}, 3);
  for (int r = 0; r < h; ++r)
    std::memcpy(&out.data[static_cast<size_t>(r) * (w + bw) * 3], canvas.ptr<std::uint8_t>(r), (w + bw) * 3);
  return out;
}

}  // namespace

Colormap ParseColormap(const std::string& name) {
  const std::string n = ToLower(Trim(name));
  if (n == "turbo") return Colormap::kTurbo;
  if (n == "inferno") return Colormap::kInferno;
  SPADE_THROW("unknown colormap '", name, "' (choose turbo or inferno)");
}

void ColormapRgb(Colormap map, float t, std::uint8_t rgb[3]) {
  const double x = std::clamp(static_cast<double>(std::isfinite(t) ? t : 0.0f), 0.0, 1.0);
  for (int ch = 0; ch < 3; ++ch) rgb[ch] = map == Colormap::kTurbo ? Channel(kTurbo[ch], x) : Channel(kInferno[ch], x);
}

void ColorizeOptions::Check() const {
  SPADE_CHECK(std::isfinite(min_value) && std::isfinite(max_value), "ColorizeOptions.min_value/max_value must be finite");
  SPADE_CHECK(max_value == 0.0f || max_value > min_value, "ColorizeOptions.max_value ", max_value,
              " must exceed min_value ", min_value, " (or be 0 for an automatic range)");
  SPADE_CHECK(low_percentile >= 0 && low_percentile < high_percentile && high_percentile <= 100,
              "ColorizeOptions.low_percentile/high_percentile must satisfy 0 <= low < high <= 100, got ",
              low_percentile, ", ", high_percentile);
  SPADE_CHECK(colour_bar_width >= 30 && colour_bar_width <= 1000, "ColorizeOptions.colour_bar_width must be 30..1000, got ",
              colour_bar_width);
}

ImageU8 ColorizeDepth(const DepthMap& depth, const ColorizeOptions& options, ColorRange* used) {
  options.Check();
  std::vector<float> values;
  values.reserve(depth.depth_m.size());
  for (size_t i = 0; i < depth.depth_m.size(); ++i)
    if (depth.valid[i] && std::isfinite(depth.depth_m[i])) values.push_back(depth.depth_m[i]);
  SPADE_CHECK(!values.empty(), "ColorizeDepth: the ", depth.size.ToString(), " depth map has no valid pixel");
  const ColorRange range = ChooseRange(values, options);
  if (used != nullptr) *used = range;
  const ImageU8 picture = Paint(depth.size, options, [&](long long i) {
    const size_t j = static_cast<size_t>(i);
    if (!depth.valid[j] || !std::isfinite(depth.depth_m[j])) return -1.0f;
    return std::clamp((range.high - depth.depth_m[j]) / (range.high - range.low), 0.0f, 1.0f);
  });
  return options.colour_bar ? AddColourBar(picture, options, range.low, range.high, " m") : picture;
}

ImageU8 ColorizeInverseDepth(const InverseDepthMap& map, const ColorizeOptions& options, ColorRange* used) {
  options.Check();
  std::vector<float> values;
  for (float v : map.values)
    if (std::isfinite(v)) values.push_back(v);
  SPADE_CHECK(!values.empty(), "ColorizeInverseDepth: the ", map.size.ToString(), " map has no finite value");
  const ColorRange range = ChooseRange(values, options);
  if (used != nullptr) *used = range;
  const ImageU8 picture = Paint(map.size, options, [&](long long i) {
    const float v = map.values[static_cast<size_t>(i)];
    if (!std::isfinite(v)) return -1.0f;
    return std::clamp((v - range.low) / (range.high - range.low), 0.0f, 1.0f);
  });
  return options.colour_bar ? AddColourBar(picture, options, range.high, range.low, map.metric ? " 1/m" : "")
                            : picture;
}

void WriteColorPng(const std::string& path, const ImageU8& image) {
  SPADE_CHECK(FileExtension(path) == ".png", path, ": colour pictures are written as .png");
  WriteRgbImage(path, image);
}

}  // namespace spade
