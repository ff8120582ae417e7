#include "spade/app/figure.h"

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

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

int TextWidth(const std::string& text, double scale, int thickness) {
  int baseline = 0;
  return cv::getTextSize(text, cv::FONT_HERSHEY_SIMPLEX, scale, thickness, &baseline).width;
}

// A label laid out to fit `max_width` pixels: on one line, shrunk down to 80 % if that is enough, otherwise
// wrapped at spaces (a single word wider than the space is shrunk until it fits).
struct FittedText {
  std::vector<std::string> lines;
  double scale = 1;
};

FittedText FitText(const std::string& text, double scale, int thickness, int max_width) {
  const int width = TextWidth(text, scale, thickness);
  if (width <= max_width || text.empty()) return {{text}, scale};
  if (width * 0.8 <= max_width) return {{text}, scale * max_width / width};
  FittedText fitted{{}, scale * 0.9};
  std::string line;
  size_t start = 0;
  while (start <= text.size()) {
    size_t end = text.find(' ', start);
    if (end == std::string::npos) end = text.size();
    const std::string word = text.substr(start, end - start);
    const std::string longer = line.empty() ? word : line + " " + word;
    if (!line.empty() && TextWidth(longer, fitted.scale, thickness) > max_width) {
      fitted.lines.push_back(line);
      line = word;
    } else {
      line = longer;
    }
    start = end + 1;
  }
  fitted.lines.push_back(line);
  for (const std::string& l : fitted.lines)
    fitted.scale = std::min(fitted.scale, fitted.scale * max_width / std::max(1, TextWidth(l, fitted.scale, thickness)));
  return fitted;
}

// Height in pixels of `lines` lines of text at `scale` with their spacing.
int LinesHeight(size_t lines, double scale) { return static_cast<int>(std::lround(lines * 30.0 * scale)); }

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
  // Labels and title fit their width (shrunk or wrapped) instead of running into the next panel or off the
  // figure; their strips grow when a wrapped label needs more lines than fit.
  const double title_scale = options.font_scale * 1.15;
  const FittedText fitted_title = FitText(title, title_scale, 2, width - 2 * options.gap_px - 4);
  std::vector<FittedText> labels;
  int label_height = options.label_height;
  for (size_t i = 0; i < panels.size(); ++i) {
    labels.push_back(FitText(panels[i].label, options.font_scale, 1, scaled[i].cols + options.gap_px - 4));
    if (options.label_height > 0 && labels.back().lines.size() > 1)
      label_height = std::max(label_height, LinesHeight(labels.back().lines.size(), labels.back().scale) + 10);
  }
  int title_height = options.title_height;
  if (title_height > 0 && fitted_title.lines.size() > 1)
    title_height = std::max(title_height, LinesHeight(fitted_title.lines.size(), fitted_title.scale) + 12);
  const int height = title_height + label_height + options.panel_height + options.gap_px;
  cv::Mat canvas(height, width, CV_8UC3, cv::Scalar(28, 28, 32));
  // Text is set bottom-up from the strip's lower edge, so a one-line label sits where it always did.
  const auto put_lines = [&](const FittedText& t, int x, int bottom_baseline, int thickness) {
    const int line_step = LinesHeight(1, t.scale);
    for (size_t k = 0; k < t.lines.size(); ++k) {
      const int baseline = bottom_baseline - static_cast<int>(t.lines.size() - 1 - k) * line_step;
      PutText(canvas, t.lines[k], {x, baseline}, t.scale, thickness);
    }
  };
  if (title_height > 0) put_lines(fitted_title, options.gap_px + 2, title_height - 11, 2);
  int x = options.gap_px;
  const int y = title_height + label_height;
  for (size_t i = 0; i < panels.size(); ++i) {
    scaled[i].copyTo(canvas(cv::Rect(x, y, scaled[i].cols, scaled[i].rows)));
    if (label_height > 0) put_lines(labels[i], x + 2, y - 9, 1);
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
  ImageU8 picture(gt.size, 3);
  std::uint8_t rgb[3];
  bool above_max = false;
  for (size_t i = 0; i < err.size(); ++i) {
    std::uint8_t* px = &picture.data[i * 3];
    if (err[i] < 0) {
      std::fill(px, px + 3, 60);  // invalid: dark grey, apart from the colour map's black
      continue;
    }
    above_max = above_max || err[i] > max_m;
    ColormapRgb(colormap, std::min(1.0f, err[i] / max_m), rgb);
    std::copy(rgb, rgb + 3, px);
  }
  // Bright (large error) at the top; errors above max_m take the top colour, so that end reads "> max".
  ColourBarOptions bar;
  bar.colormap = colormap;
  bar.warm_value = max_m;
  bar.cold_value = 0;
  bar.warm_end = above_max ? ColourBarEnd::kSaturated : ColourBarEnd::kClosed;
  bar.caption = "abs error (m)";
  bar.min_width = 100;
  return AppendColourBar(picture, bar);
}

}  // namespace spade
