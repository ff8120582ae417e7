#include "spade/eval/sweep_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "spade/util/atomic_file.h"
#include "spade/util/check.h"

#ifdef SPADE_EVAL_WITH_OPENCV
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#endif

namespace spade {

#ifndef SPADE_EVAL_WITH_OPENCV

bool SweepPlotAvailable() { return false; }
void DrawSweepPlot(const std::string& png_path, const SweepPlotData&) {
  SPADE_THROW(png_path, ": cannot draw the sweep plot, this build has no OpenCV");
}

#else

bool SweepPlotAvailable() { return true; }

namespace {

// A "nice" tick step (1, 2 or 5 × 10^k) giving about `target` intervals over `span`.
double NiceStep(double span, int target) {
  const double raw = span / target;
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / mag;
  return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * mag;
}

std::string TickText(double v, double step) {
  std::ostringstream s;
  const int digits = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
  s.setf(std::ios::fixed);
  s.precision(digits);
  s << v;
  return s.str();
}

}  // namespace

void DrawSweepPlot(const std::string& png_path, const SweepPlotData& data) {
  SPADE_CHECK(!data.x_ticks.empty(), png_path, ": sweep plot without x ticks");
  double lo = INFINITY, hi = -INFINITY;
  for (const SweepSeries& s : data.series) {
    SPADE_CHECK(s.values.size() == data.x_ticks.size(), png_path, ": series '", s.name, "' has ", s.values.size(),
                " values for ", data.x_ticks.size(), " ticks");
    for (double v : s.values) {
      if (std::isfinite(v)) {
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
    }
  }
  if (!std::isfinite(lo)) lo = 0, hi = 1;
  lo = std::min(lo, 0.0);  // errors: start the axis at 0
  if (hi <= lo) hi = lo + 1;
  const double step = NiceStep(hi - lo, 5);
  hi = std::ceil(hi / step) * step;

  const int width = 900, height = 600, left = 100, right = 200, top = 40, bottom = 90;
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar black(0, 0, 0), grey(220, 220, 220);
  const int x0 = left, x1 = width - right, y0 = height - bottom, y1 = top;
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  auto px = [&](size_t i) {
    return data.x_ticks.size() == 1 ? (x0 + x1) / 2
                                    : x0 + 30 + static_cast<int>(i * (x1 - x0 - 60) / (data.x_ticks.size() - 1));
  };
  auto py = [&](double v) { return y0 - static_cast<int>(std::lround((v - lo) / (hi - lo) * (y0 - y1))); };
  // Grid and y ticks.
  for (double v = lo; v <= hi + step * 1e-6; v += step) {
    const int y = py(v);
    cv::line(img, {x0, y}, {x1, y}, grey, 1);
    cv::line(img, {x0 - 5, y}, {x0, y}, black, 1);
    const std::string t = TickText(v, step);
    int base = 0;
    const cv::Size sz = cv::getTextSize(t, font, 0.45, 1, &base);
    cv::putText(img, t, {x0 - 10 - sz.width, y + sz.height / 2}, font, 0.45, black, 1, cv::LINE_AA);
  }
  // X ticks.
  for (size_t i = 0; i < data.x_ticks.size(); ++i) {
    const int x = px(i);
    cv::line(img, {x, y0}, {x, y0 + 5}, black, 1);
    int base = 0;
    const cv::Size sz = cv::getTextSize(data.x_ticks[i], font, 0.5, 1, &base);
    cv::putText(img, data.x_ticks[i], {x - sz.width / 2, y0 + 25}, font, 0.5, black, 1, cv::LINE_AA);
  }
  cv::rectangle(img, {x0, y1}, {x1, y0}, black, 1);
  // Axis labels.
  {
    int base = 0;
    const cv::Size sz = cv::getTextSize(data.x_label, font, 0.55, 1, &base);
    cv::putText(img, data.x_label, {(x0 + x1 - sz.width) / 2, height - 30}, font, 0.55, black, 1, cv::LINE_AA);
    // The y label, drawn horizontally then rotated into place.
    const cv::Size ys = cv::getTextSize(data.y_label, font, 0.55, 1, &base);
    cv::Mat label(ys.height + base + 6, ys.width + 6, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(label, data.y_label, {3, ys.height + 3}, font, 0.55, black, 1, cv::LINE_AA);
    cv::Mat rotated;
    cv::rotate(label, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int ry = std::max(0, (y0 + y1 - rotated.rows) / 2);
    if (rotated.rows + ry <= height && rotated.cols + 10 <= left) {
      rotated.copyTo(img(cv::Rect(10, ry, rotated.cols, rotated.rows)));
    }
  }
  // Series (BGR colours).
  static const cv::Scalar kColours[] = {{180, 119, 31}, {14, 127, 255}, {44, 160, 44}, {40, 39, 214},
                                        {189, 103, 148}, {75, 86, 140}, {194, 119, 227}, {127, 127, 127}};
  for (size_t s = 0; s < data.series.size(); ++s) {
    const cv::Scalar colour = kColours[s % 8];
    const SweepSeries& series = data.series[s];
    for (size_t i = 0; i < series.values.size(); ++i) {
      if (!std::isfinite(series.values[i])) continue;
      const cv::Point p(px(i), py(series.values[i]));
      cv::circle(img, p, 4, colour, cv::FILLED, cv::LINE_AA);
      if (i + 1 < series.values.size() && std::isfinite(series.values[i + 1])) {
        cv::line(img, p, {px(i + 1), py(series.values[i + 1])}, colour, 2, cv::LINE_AA);
      }
    }
    const int ly = y1 + 20 + static_cast<int>(s) * 24;
    cv::line(img, {x1 + 15, ly}, {x1 + 45, ly}, colour, 2, cv::LINE_AA);
    cv::putText(img, series.name, {x1 + 52, ly + 5}, font, 0.5, black, 1, cv::LINE_AA);
  }
  std::vector<uchar> png;
  SPADE_CHECK(cv::imencode(".png", img, png), png_path, ": PNG encoding failed");
  WriteBytesAtomically(png_path, std::string(png.begin(), png.end()));
}

#endif

}  // namespace spade
