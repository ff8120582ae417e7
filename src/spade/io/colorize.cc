#include "spade/io/colorize.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "spade/config.h"
#include "spade/io/axis_ticks.h"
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
    // A (nearly) constant map, e.g. one sparse point's plane at 2.4999998..2.5000002 m: its float noise spread
    // over the whole colour map was a speckle of clipped colours. At least 1e-4 of the value, centred.
    const float mid = 0.5f * (r.low + r.high), min_span = std::fabs(mid) * 1e-4f;
    if (r.high - r.low < min_span) {
      r.low = mid - 0.5f * min_span;
      r.high = mid + 0.5f * min_span;
    }
  }
  if (!(r.high > r.low)) r.high = r.low + std::max(1e-6f, std::fabs(r.low) * 1e-6f);  // constant map
  return r;
}

// Paints the values where valid(i) holds (the rest stay black) on *range, counting the values beyond it.
// warm_is_low: depth (small = near = warm); otherwise inverse depth (large = warm).
template <typename Valid>
ImageU8 Paint(ImageSize size, const std::vector<float>& values, Valid valid, bool warm_is_low,
              const ColorizeOptions& o, ColorRange* range) {
  std::uint8_t below_rgb[3], above_rgb[3];
  if (o.mark_out_of_range) {
    ColormapClipRgb(o.colormap, /*beyond_warm_end=*/warm_is_low, below_rgb);
    ColormapClipRgb(o.colormap, /*beyond_warm_end=*/!warm_is_low, above_rgb);
  } else {
    ColormapRgb(o.colormap, warm_is_low ? 1.0f : 0.0f, below_rgb);
    ColormapRgb(o.colormap, warm_is_low ? 0.0f : 1.0f, above_rgb);
  }
  const float low = range->low, high = range->high, span = high - low;
  ImageU8 image(size, 3, 0);
  for (size_t i = 0; i < values.size(); ++i) {
    if (!valid(i)) continue;
    const float v = values[i];
    std::uint8_t* px = &image.data[i * 3];
    if (v < low) {
      ++range->below_low;
      std::copy(below_rgb, below_rgb + 3, px);
    } else if (v > high) {
      ++range->above_high;
      std::copy(above_rgb, above_rgb + 3, px);
    } else {
      ColormapRgb(o.colormap, warm_is_low ? (high - v) / span : (v - low) / span, px);
    }
  }
  return image;
}

// The colour bar of a painted picture: caps where values fell beyond the range.
ImageU8 WithColourBar(const ImageU8& picture, const ColorizeOptions& o, const ColorRange& range, bool warm_is_low,
                      const std::string& default_caption) {
  const ColourBarEnd beyond = o.mark_out_of_range ? ColourBarEnd::kClipped : ColourBarEnd::kSaturated;
  const ColourBarEnd low_end = range.below_low > 0 ? beyond : ColourBarEnd::kClosed;
  const ColourBarEnd high_end = range.above_high > 0 ? beyond : ColourBarEnd::kClosed;
  ColourBarOptions bar;
  bar.colormap = o.colormap;
  bar.warm_value = warm_is_low ? range.low : range.high;
  bar.cold_value = warm_is_low ? range.high : range.low;
  bar.warm_end = warm_is_low ? low_end : high_end;
  bar.cold_end = warm_is_low ? high_end : low_end;
  bar.caption = o.colour_bar_caption.empty() ? default_caption : o.colour_bar_caption;
  bar.min_width = o.colour_bar_width;
  return AppendColourBar(picture, bar);
}

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;

cv::Size TextSize(const std::string& text, double scale, int thickness, int* baseline = nullptr) {
  int base = 0;
  const cv::Size size = cv::getTextSize(text, kFont, scale, thickness, &base);
  if (baseline != nullptr) *baseline = base;
  return size;
}

// An end value with one decimal more than the ticks need, trailing zeros dropped ("2.35", "11.3", "0").
std::string EndLabel(double v, double tick_step) {
  std::string text = FormatTick(v, tick_step / 10);
  if (text.find('.') != std::string::npos) {
    while (text.back() == '0') text.pop_back();
    if (text.back() == '.') text.pop_back();
  }
  return text == "-0" ? "0" : text;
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

void ColormapClipRgb(Colormap map, bool beyond_warm_end, std::uint8_t rgb[3]) {
  static constexpr std::uint8_t kWhite[3] = {255, 255, 255}, kCyan[3] = {0, 255, 255}, kMagenta[3] = {255, 0, 255};
  const std::uint8_t* c = !beyond_warm_end ? kMagenta : map == Colormap::kTurbo ? kWhite : kCyan;
  std::copy(c, c + 3, rgb);
}

ImageU8 AppendColourBar(const ImageU8& picture, const ColourBarOptions& o) {
  SPADE_CHECK(picture.channels == 3 && !picture.Empty(), "AppendColourBar: the picture must be RGB, got ",
              picture.channels, " channels of ", picture.size.ToString());
  SPADE_CHECK(std::isfinite(o.warm_value) && std::isfinite(o.cold_value) && o.warm_value != o.cold_value,
              "AppendColourBar: the end values must be finite and differ, got ", o.warm_value, " and ",
              o.cold_value);
  SPADE_CHECK(o.min_width >= 0 && o.min_width <= 4000, "ColourBarOptions.min_width must be 0..4000, got ",
              o.min_width);
  const int h = picture.size.height, w = picture.size.width;
  // Sizes follow the height so that the labels stay readable when a figure scales the picture to ~300 px.
  const double scale = std::clamp(h / 580.0, 0.35, 1.6);
  const int thickness = scale >= 0.9 ? 2 : 1;
  const int text_h = TextSize("0", scale, thickness).height;
  const auto px = [scale](double at_scale_1) { return static_cast<int>(std::lround(at_scale_1 * scale)); };
  const int pad = std::max(3, px(8)), strip = std::max(8, px(24)), tick = std::max(3, px(6)), cap = strip;
  const int end_room = std::max(cap, text_h / 2 + 1) + pad;  // caps and half an end label fit above and below
  int y_top = end_room, y_bottom = h - 1 - end_room;
  const bool labelled = y_bottom - y_top >= 2 * text_h;
  if (!labelled) {  // a few rows only: the strip alone
    y_top = 0;
    y_bottom = h - 1;
  }

  const double lo = std::min(o.warm_value, o.cold_value), hi = std::max(o.warm_value, o.cold_value);
  const auto y_of = [&](double v) {
    const double t = (v - o.cold_value) / (double(o.warm_value) - o.cold_value);
    return static_cast<int>(std::lround(y_bottom - t * (y_bottom - y_top)));
  };
  struct Label {
    int y;
    std::string text;
  };
  std::vector<Label> labels;
  if (labelled) {
    const int target = std::clamp((y_bottom - y_top) / (5 * text_h), 2, 6);  // labels well apart
    const double step = NiceTickStep(hi - lo, target);
    const auto end_label = [&](double v, ColourBarEnd end) {
      const std::string value = EndLabel(v, step);
      return end == ColourBarEnd::kClosed ? value : (v == lo ? "< " : "> ") + value;
    };
    labels.push_back({y_top, end_label(o.warm_value, o.warm_end)});
    labels.push_back({y_bottom, end_label(o.cold_value, o.cold_end)});
    for (double v : NiceTicks(lo, hi, target)) {
      const int y = y_of(v);
      // Round ticks too close to an end label would overlap it.
      if (std::abs(y - y_top) < 1.8 * text_h || std::abs(y - y_bottom) < 1.8 * text_h) continue;
      labels.push_back({y, FormatTick(v, step)});
    }
  }
  int label_w = 0;
  for (const Label& l : labels) label_w = std::max(label_w, TextSize(l.text, scale, thickness).width);
  // The caption, upwards along the right side, shrunk to fit the height.
  double caption_scale = scale * 0.9;
  int caption_base = 0;
  cv::Size caption_size;
  if (labelled && !o.caption.empty()) {
    caption_size = TextSize(o.caption, caption_scale, 1, &caption_base);
    if (caption_size.width > h - 2 * pad) {
      caption_scale *= double(h - 2 * pad) / caption_size.width;
      caption_size = TextSize(o.caption, caption_scale, 1, &caption_base);
    }
  }
  const int x_strip = w + pad, x_label = x_strip + strip + tick + pad / 2 + 1;
  const int x_caption = x_label + label_w + pad;
  const int caption_w = caption_size.width > 0 ? caption_size.height + caption_base + pad : 0;
  const int bar_w = std::max(o.min_width, x_caption + caption_w - w);

  cv::Mat canvas(h, w + bar_w, CV_8UC3, cv::Scalar(0, 0, 0));  // RGB order throughout
  for (int r = 0; r < h; ++r)
    std::memcpy(canvas.ptr<std::uint8_t>(r), &picture.data[static_cast<size_t>(r) * w * 3], static_cast<size_t>(w) * 3);
  std::uint8_t rgb[3];
  for (int y = y_top; y <= y_bottom; ++y) {
    ColormapRgb(o.colormap, static_cast<float>(y_bottom - y) / std::max(1, y_bottom - y_top), rgb);
    cv::line(canvas, {x_strip, y}, {x_strip + strip - 1, y}, cv::Scalar(rgb[0], rgb[1], rgb[2]));
  }
  // Caps: triangles beyond the ends, in the colour the values beyond them are painted.
  const auto draw_cap = [&](ColourBarEnd end, bool warm) {
    const int base_y = warm ? y_top - 1 : y_bottom + 1, tip_y = warm ? y_top - cap : y_bottom + cap;
    const cv::Point left{x_strip - 1, base_y}, right{x_strip + strip, base_y}, tip{x_strip + (strip - 1) / 2, tip_y};
    if (end == ColourBarEnd::kClosed || !labelled) return std::vector<cv::Point>{left, right};
    if (end == ColourBarEnd::kClipped) {
      ColormapClipRgb(o.colormap, warm, rgb);
    } else {
      ColormapRgb(o.colormap, warm ? 1.0f : 0.0f, rgb);
    }
    const cv::Point triangle[3] = {left, right, tip};
    cv::fillConvexPoly(canvas, triangle, 3, cv::Scalar(rgb[0], rgb[1], rgb[2]));
    return std::vector<cv::Point>{left, tip, right};
  };
  const std::vector<cv::Point> top = draw_cap(o.warm_end, true), bottom = draw_cap(o.cold_end, false);
  // A grey outline keeps the dark ends (inferno's black) visible on the black background.
  std::vector<cv::Point> outline = top;
  outline.insert(outline.end(), bottom.rbegin(), bottom.rend());
  if (labelled) cv::polylines(canvas, outline, /*isClosed=*/true, cv::Scalar(128, 128, 128), 1, cv::LINE_AA);
  const cv::Scalar white(255, 255, 255);
  for (const Label& l : labels) {
    cv::line(canvas, {x_strip + strip, l.y}, {x_strip + strip + tick - 1, l.y}, white, thickness);
    cv::putText(canvas, l.text, {x_label, l.y + text_h / 2}, kFont, scale, white, thickness, cv::LINE_AA);
  }
  if (caption_size.width > 0) {
    cv::Mat text(caption_size.height + caption_base + 2, caption_size.width + 2, CV_8UC3, cv::Scalar(0, 0, 0));
    cv::putText(text, o.caption, {1, caption_size.height + 1}, kFont, caption_scale, white, 1, cv::LINE_AA);
    cv::Mat upwards;
    cv::rotate(text, upwards, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int x = std::min(x_caption, canvas.cols - upwards.cols), y = std::max(0, (h - upwards.rows) / 2);
    if (x >= w && y + upwards.rows <= h) upwards.copyTo(canvas(cv::Rect(x, y, upwards.cols, upwards.rows)));
  }
  ImageU8 out({h, w + bar_w}, 3);
  for (int r = 0; r < h; ++r)
    std::memcpy(&out.data[static_cast<size_t>(r) * (w + bar_w) * 3], canvas.ptr<std::uint8_t>(r),
                static_cast<size_t>(w + bar_w) * 3);
  return out;
}

void ColorizeOptions::Check() const {
  SPADE_CHECK(std::isfinite(min_value) && std::isfinite(max_value), "ColorizeOptions.min_value/max_value must be finite");
  SPADE_CHECK(max_value == 0.0f || max_value > min_value, "ColorizeOptions.max_value ", max_value,
              " must exceed min_value ", min_value, " (or be 0 for an automatic range)");
  SPADE_CHECK(low_percentile >= 0 && low_percentile < high_percentile && high_percentile <= 100,
              "ColorizeOptions.low_percentile/high_percentile must satisfy 0 <= low < high <= 100, got ",
              low_percentile, ", ", high_percentile);
  SPADE_CHECK(colour_bar_width >= 0 && colour_bar_width <= 1000, "ColorizeOptions.colour_bar_width must be 0..1000, got ",
              colour_bar_width);
}

ImageU8 ColorizeDepth(const DepthMap& depth, const ColorizeOptions& options, ColorRange* used) {
  options.Check();
  std::vector<float> values;
  values.reserve(depth.depth_m.size());
  const auto valid = [&](size_t i) { return depth.valid[i] && std::isfinite(depth.depth_m[i]); };
  for (size_t i = 0; i < depth.depth_m.size(); ++i)
    if (valid(i)) values.push_back(depth.depth_m[i]);
  SPADE_CHECK(!values.empty(), "ColorizeDepth: the ", depth.size.ToString(), " depth map has no valid pixel");
  ColorRange range = ChooseRange(values, options);
  const ImageU8 picture = Paint(depth.size, depth.depth_m, valid, /*warm_is_low=*/true, options, &range);
  if (used != nullptr) *used = range;
  return options.colour_bar ? WithColourBar(picture, options, range, /*warm_is_low=*/true, "depth (m)") : picture;
}

ImageU8 ColorizeInverseDepth(const InverseDepthMap& map, const ColorizeOptions& options, ColorRange* used) {
  options.Check();
  std::vector<float> values;
  for (float v : map.values)
    if (std::isfinite(v)) values.push_back(v);
  SPADE_CHECK(!values.empty(), "ColorizeInverseDepth: the ", map.size.ToString(), " map has no finite value");
  ColorRange range = ChooseRange(values, options);
  const auto finite = [&](size_t i) { return std::isfinite(map.values[i]); };
  const ImageU8 picture = Paint(map.size, map.values, finite, /*warm_is_low=*/false, options, &range);
  if (used != nullptr) *used = range;
  if (!options.colour_bar) return picture;
  return WithColourBar(picture, options, range, /*warm_is_low=*/false,
                       map.metric ? "inverse depth (1/m): larger = nearer" : "relative inverse depth: larger = nearer");
}

void WriteColorPng(const std::string& path, const ImageU8& image) {
  CheckColorPicturePath(path);
  WriteRgbImage(path, image);
}

void CheckColorPicturePath(const std::string& path) {
#ifdef SPADE_HAVE_OPENCV_IMGCODECS
  SPADE_CHECK(FileExtension(path) == ".png", path, ": colour pictures are written as .png");
#else  // no PNG encoder: the colour view goes to a PPM
  SPADE_CHECK(FileExtension(path) == ".ppm", path,
              ": colour pictures are written as .ppm in this build (no OpenCV image codecs: "
              "SPADE_WITH_OPENCV_IMGCODECS=OFF)");
#endif
}

}  // namespace spade
