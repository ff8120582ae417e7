#include "spade/io/line_plot.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "spade/util/atomic_file.h"
#include "spade/util/check.h"

namespace spade {
namespace {

cv::Scalar Bgr(int rgb) { return cv::Scalar(rgb & 0xff, (rgb >> 8) & 0xff, (rgb >> 16) & 0xff); }

}  // namespace

bool LinePlotAvailable() { return true; }

void DrawLinePlot(const std::string& png_path, const LinePlotData& data) {
  const bool categorical = !data.x_ticks.empty();
  double ylo = INFINITY, yhi = -INFINITY, xlo = INFINITY, xhi = -INFINITY;
  bool whole_x = true;  // every x is a whole number (steps): no fractional x ticks
  for (const LinePlotSeries& s : data.series) {
    if (categorical) {
      SPADE_CHECK(s.values.size() == data.x_ticks.size(), png_path, ": series '", s.name, "' has ", s.values.size(),
                  " values for ", data.x_ticks.size(), " ticks");
    } else {
      SPADE_CHECK(s.x.size() == s.values.size(), png_path, ": series '", s.name, "' has ", s.values.size(),
                  " values at ", s.x.size(), " x positions");
    }
    for (size_t i = 0; i < s.values.size(); ++i) {
      if (!std::isfinite(s.values[i]) || (!categorical && !std::isfinite(s.x[i]))) continue;
      ylo = std::min(ylo, s.values[i]);
      yhi = std::max(yhi, s.values[i]);
      if (categorical) continue;
      xlo = std::min(xlo, s.x[i]);
      xhi = std::max(xhi, s.x[i]);
      whole_x = whole_x && s.x[i] == std::round(s.x[i]);
    }
  }
  const PlotAxis y = ChoosePlotAxis(ylo, yhi, data.y_scale, data.y_from_zero);
  const PlotAxis x = categorical ? PlotAxis{} : ChoosePlotAxis(xlo, xhi, AxisScale::kLinear, false, whole_x);

  const int font = cv::FONT_HERSHEY_SIMPLEX;
  const double tick_scale = 0.5;
  auto text_size = [&](const std::string& text, double scale) {
    int base = 0;
    return cv::getTextSize(text, font, scale, 1, &base);
  };
  // The left margin holds the widest y tick label and, left of it, the rotated y label.
  int y_label_w = 0;
  for (const std::string& l : y.labels) y_label_w = std::max(y_label_w, text_size(l, tick_scale).width);
  const int left = std::max(100, y_label_w + 16 + 40), right = 200, top = 40, bottom = 90;
  const int width = 800 + left, height = 600;
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar black(0, 0, 0), grey(220, 220, 220), light_grey(240, 240, 240);
  const int x0 = left, x1 = width - right, y0 = height - bottom, y1 = top;
  auto put = [&](const std::string& text, cv::Point at, double scale) {
    cv::putText(img, text, at, font, scale, black, 1, cv::LINE_AA);
  };
  const size_t n_ticks = data.x_ticks.size();
  auto px_category = [&](size_t i) {
    return n_ticks == 1 ? (x0 + x1) / 2 : x0 + 30 + static_cast<int>(i * (x1 - x0 - 60) / (n_ticks - 1));
  };
  auto px_value = [&](double v) { return x0 + static_cast<int>(std::lround(x.Fraction(v) * (x1 - x0))); };
  auto py = [&](double v) { return y0 - static_cast<int>(std::lround(y.Fraction(v) * (y0 - y1))); };
  // A log axis gets unlabelled grid lines at 3, 4, 6, 7, 8, 9 × 10^k between its labelled ticks.
  if (y.log) {
    for (double decade = y.lo; decade < y.hi * (1 - 1e-9); decade *= 10)
      for (int m = 2; m <= 9; ++m) {
        const double v = decade * m;
        if (std::find_if(y.ticks.begin(), y.ticks.end(), [&](double t) { return std::fabs(t - v) < v * 1e-9; }) ==
            y.ticks.end())
          cv::line(img, {x0, py(v)}, {x1, py(v)}, light_grey, 1);
      }
  }
  // Grid and y ticks: marks on both sides of the frame, labels on the left.
  for (size_t i = 0; i < y.ticks.size(); ++i) {
    const int yy = py(y.ticks[i]);
    cv::line(img, {x0, yy}, {x1, yy}, grey, 1);
    cv::line(img, {x0 - 6, yy}, {x0 + 3, yy}, black, 1);
    cv::line(img, {x1 - 3, yy}, {x1, yy}, black, 1);
    const cv::Size sz = text_size(y.labels[i], tick_scale);
    put(y.labels[i], {x0 - 10 - sz.width, yy + sz.height / 2}, tick_scale);
  }
  // X ticks; a label that would touch the previous one is left out (its mark stays).
  int last_label_right = -1000000;
  auto x_tick = [&](int xx, const std::string& label) {
    cv::line(img, {xx, y0 - 3}, {xx, y0 + 6}, black, 1);
    cv::line(img, {xx, y1}, {xx, y1 + 3}, black, 1);
    const int w = text_size(label, tick_scale).width;
    if (xx - w / 2 < last_label_right + 8) return;
    put(label, {xx - w / 2, y0 + 26}, tick_scale);
    last_label_right = xx - w / 2 + w;
  };
  if (categorical) {
    for (size_t i = 0; i < n_ticks; ++i) x_tick(px_category(i), data.x_ticks[i]);
  } else {
    for (size_t i = 0; i < x.ticks.size(); ++i) {
      cv::line(img, {px_value(x.ticks[i]), y1}, {px_value(x.ticks[i]), y0}, light_grey, 1);
      x_tick(px_value(x.ticks[i]), x.labels[i]);
    }
  }
  cv::rectangle(img, {x0, y1}, {x1, y0}, black, 1);
  // Title and axis labels.
  if (!data.title.empty()) put(data.title, {(x0 + x1 - text_size(data.title, 0.6).width) / 2, 25}, 0.6);
  put(data.x_label, {(x0 + x1 - text_size(data.x_label, 0.55).width) / 2, height - 30}, 0.55);
  {
    // The y label, drawn horizontally then rotated into place.
    const std::string y_label = y.log ? data.y_label + " (log scale)" : data.y_label;
    int base = 0;
    const cv::Size ys = cv::getTextSize(y_label, font, 0.55, 1, &base);
    cv::Mat label(ys.height + base + 6, ys.width + 6, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(label, y_label, {3, ys.height + 3}, font, 0.55, black, 1, cv::LINE_AA);
    cv::Mat rotated;
    cv::rotate(label, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int ry = std::max(0, (y0 + y1 - rotated.rows) / 2);
    const int rx = std::max(0, x0 - 16 - y_label_w - rotated.cols - 8);  // clear of the tick labels
    if (rotated.rows + ry <= height && rx + rotated.cols <= left) {
      rotated.copyTo(img(cv::Rect(rx, ry, rotated.cols, rotated.rows)));
    }
  }
  // Series; default colours: matplotlib's tab10 cycle.
  static const int kColours[] = {0x1f77b4, 0xff7f0e, 0x2ca02c, 0xd62728, 0x9467bd, 0x8c564b, 0xe377c2, 0x7f7f7f};
  int next_colour = 0, legend_row = 0;
  for (const LinePlotSeries& series : data.series) {
    const cv::Scalar colour = Bgr(series.rgb >= 0 ? series.rgb : kColours[next_colour++ % 8]);
    auto point = [&](size_t i) {
      return cv::Point(categorical ? px_category(i) : px_value(series.x[i]), py(series.values[i]));
    };
    auto finite = [&](size_t i) {  // a value <= 0 has no place on a log axis: a gap, like NaN
      return std::isfinite(y.Fraction(series.values[i])) && (categorical || std::isfinite(series.x[i]));
    };
    for (size_t i = 0; i < series.values.size(); ++i) {
      if (!finite(i)) continue;
      if (series.marker_radius > 0) cv::circle(img, point(i), series.marker_radius, colour, cv::FILLED, cv::LINE_AA);
      if (series.line_width > 0 && i + 1 < series.values.size() && finite(i + 1)) {
        cv::line(img, point(i), point(i + 1), colour, series.line_width, cv::LINE_AA);
      }
    }
    if (series.name.empty()) continue;
    const int ly = y1 + 20 + legend_row++ * 24;
    cv::line(img, {x1 + 15, ly}, {x1 + 45, ly}, colour, std::max(series.line_width, 2), cv::LINE_AA);
    if (series.marker_radius > 0) cv::circle(img, {x1 + 30, ly}, series.marker_radius, colour, cv::FILLED, cv::LINE_AA);
    put(series.name, {x1 + 52, ly + 5}, 0.5);
  }
  std::vector<uchar> png;
  SPADE_CHECK(cv::imencode(".png", img, png), png_path, ": PNG encoding failed");
  WriteBytesAtomically(png_path, std::string(png.begin(), png.end()));
}

}  // namespace spade
