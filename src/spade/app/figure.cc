#include "spade/app/figure.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "spade/util/check.h"
#include "spade/util/statistics.h"

namespace spade {
namespace {

cv::Mat ToMat(const ImageU8& image) {
  SPADE_CHECK(!image.Empty() && (image.channels == 3 || image.channels == 1), "figure: panel must be RGB or grey");
  cv::Mat m(image.size.height, image.size.width, image.channels == 3 ? CV_8UC3 : CV_8UC1,
            const_cast<std::uint8_t*>(image.data.data()));
  cv::Mat rgb;
  if (image.channels == 1)
    cv::cvtColor(m, rgb, cv::COLOR_GRAY2RGB);
  else
    rgb = m.clone();
  return rgb;
}

ImageU8 FromMat(const cv::Mat& m) {
  ImageU8 out(ImageSize{m.rows, m.cols}, 3);
  for (int r = 0; r < m.rows; ++r) std::copy(m.ptr<std::uint8_t>(r), m.ptr<std::uint8_t>(r) + m.cols * 3,
                                             out.data.begin() + static_cast<size_t>(r) * m.cols * 3);
  return out;
}

void PutText(cv::Mat& canvas, const std::string& text, cv::Point origin, double scale, int thickness = 1) {
  cv::putText(canvas, text, origin, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(235, 235, 235), thickness,
              cv::LINE_AA);
}

}  // namespace

void FigureOptions::Check() const {
  SPADE_CHECK(panel_height >= 16, "FigureOptions.panel_height must be >= 16, got ", panel_height);
  SPADE_CHECK(gap_px >= 0, "FigureOptions.gap_px must be >= 0, got ", gap_px);
  SPADE_CHECK(label_height >= 0, "FigureOptions.label_height must be >= 0, got ", label_height);
  SPADE_CHECK(title_height >= 0, "FigureOptions.title_height must be >= 0, got ", title_height);
  SPADE_CHECK(font_scale > 0, "FigureOptions.font_scale must be > 0, got ", font_scale);
}

ImageU8 ComposeFigure(const std::vector<FigurePanel>& panels, const std::string& title,
                      const FigureOptions& options) {
  options.Check();
  SPADE_CHECK(!panels.empty(), "figure: no panels");
  std::vector<cv::Mat> scaled;
  int width = options.gap_px;
  for (const FigurePanel& p : panels) {
    const cv::Mat m = ToMat(p.image);
    const int w = std::max(1, static_cast<int>(std::lround(m.cols * double(options.panel_height) / m.rows)));
    cv::Mat s;
    cv::resize(m, s, cv::Size(w, options.panel_height), 0, 0, m.rows > options.panel_height ? cv::INTER_AREA
                                                                                           : cv::INTER_LINEAR);
    scaled.push_back(s);
    width += w + options.gap_px;
  }
  const int height = options.title_height + options.label_height + options.panel_height + options.gap_px;
  cv::Mat canvas(height, width, CV_8UC3, cv::Scalar(28, 28, 32));
  if (options.title_height > 0)
    PutText(canvas, title, {options.gap_px + 2, options.title_height - 11}, options.font_scale * 1.15, 2);
  int x = options.gap_px;
  const int y = options.title_height + options.label_height;
  for (size_t i = 0; i < panels.size(); ++i) {
    scaled[i].copyTo(canvas(cv::Rect(x, y, scaled[i].cols, scaled[i].rows)));
    if (options.label_height > 0) PutText(canvas, panels[i].label, {x + 2, y - 9}, options.font_scale);
    x += scaled[i].cols + options.gap_px;
  }
  return FromMat(canvas);
}

ImageU8 ColorizeAbsError(const DepthMap& prediction, const DepthMap& gt, float max_m, Colormap colormap,
                         float* used_max_m) {
  SPADE_CHECK(prediction.size == gt.size, "ColorizeAbsError: prediction ", prediction.size.ToString(),
              " and ground truth ", gt.size.ToString(), " differ in size");
  std::vector<double> errors;
  std::vector<float> err(gt.size.NumPixels(), -1.0f);
  for (size_t i = 0; i < err.size(); ++i)
    if (prediction.valid[i] && gt.valid[i]) {
      err[i] = std::abs(prediction.depth_m[i] - gt.depth_m[i]);
      errors.push_back(err[i]);
    }
  SPADE_CHECK(!errors.empty(), "ColorizeAbsError: no pixel is valid in both maps");
  if (max_m <= 0) {
    max_m = std::max(static_cast<float>(Percentile(std::move(errors), 95)), 1e-3f);
  }
  if (used_max_m) *used_max_m = max_m;
  const int h = gt.size.height, w = gt.size.width, bar_w = 100;
  cv::Mat canvas(h, w + bar_w, CV_8UC3, cv::Scalar(0, 0, 0));
  std::uint8_t rgb[3];
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const float e = err[static_cast<size_t>(r) * w + c];
      cv::Vec3b& px = canvas.at<cv::Vec3b>(r, c);
      if (e < 0) {
        px = cv::Vec3b(60, 60, 60);
        continue;
      }
      ColormapRgb(colormap, std::min(1.0f, e / max_m), rgb);
      px = cv::Vec3b(rgb[0], rgb[1], rgb[2]);
    }
  // Colour bar: bright (large error) at the top, with five labels in metres.
  const int x0 = w + 8, strip = 16, top = 8, bottom = h - 9;
  for (int y = top; y <= bottom; ++y) {
    ColormapRgb(colormap, 1.0f - float(y - top) / float(std::max(1, bottom - top)), rgb);
    cv::line(canvas, {x0, y}, {x0 + strip - 1, y}, cv::Scalar(rgb[0], rgb[1], rgb[2]));
  }
  const double font = std::max(0.35, std::min(0.6, h / 700.0));
  for (int k = 0; k <= 4; ++k) {
    const int y = top + (bottom - top) * k / 4;
    char text[32];
    std::snprintf(text, sizeof text, k == 0 ? ">%.2f m" : "%.2f m", max_m * (1.0 - k / 4.0));
    cv::line(canvas, {x0 + strip, y}, {x0 + strip + 3, y}, cv::Scalar(255, 255, 255));
    cv::putText(canvas, text, {x0 + strip + 5, y + 4}, cv::FONT_HERSHEY_SIMPLEX, font, cv::Scalar(255, 255, 255), 1,
                cv::LINE_AA);
  }
  return FromMat(canvas);
}

}  // namespace spade
