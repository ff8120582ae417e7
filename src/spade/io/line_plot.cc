#include "spade/io/line_plot.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "spade/util/atomic_file.h"
#include "spade/util/check.h"

namespace spade {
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
  s << (std::abs(v) < step * 1e-9 ? 0.0 : v);  // no "-0.0"
  return s.str();
}

// Axis range [lo, hi] on multiples of its tick step.
struct Axis {
  double lo = 0, hi = 1, step = 1;
};

Axis NiceAxis(double lo, double hi, bool from_zero) {
  if (!std::isfinite(lo)) lo = 0, hi = 1;
  if (from_zero) lo = std::min(lo, 0.0);
  if (hi <= lo) hi = lo + 1;
  Axis a;
  a.step = NiceStep(hi - lo, 5);
  a.lo = from_zero && lo == 0 ? 0 : std::floor(lo / a.step) * a.step;
  a.hi = std::ceil(hi / a.step) * a.step;
  if (a.hi <= a.lo) a.hi = a.lo + a.step;
  return a;
}

cv::Scalar Bgr(int rgb) { return cv::Scalar(rgb & 0xff, (rgb >> 8) & 0xff, (rgb >> 16) & 0xff); }

}  // namespace

bool LinePlotAvailable() { return true; }

void DrawLinePlot(const std::string& png_path, const LinePlotData& data) {
  const bool categorical = !data.x_ticks.empty();
  double ylo = INFINITY, yhi = -INFINITY, xlo = INFINITY, xhi = -INFINITY;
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
      if (!categorical) xlo = std::min(xlo, s.x[i]), xhi = std::max(xhi, s.x[i]);
    }
  }
  const Axis y = NiceAxis(ylo, yhi, data.y_from_zero);
  const Axis x = categorical ? Axis{} : NiceAxis(xlo, xhi, /*from_zero=*/false);

  const int width = 900, height = 600, left = 100, right = 200, top = 40, bottom = 90;
  cv::Mat img(height, width, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar black(0, 0, 0), grey(220, 220, 220);
  const int x0 = left, x1 = width - right, y0 = height - bottom, y1 = top;
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  auto put = [&](const std::string& text, cv::Point at, double scale) {
    cv::putText(img, text, at, font, scale, black, 1, cv::LINE_AA);
  };
  auto text_size = [&](const std::string& text, double scale) {
    int base = 0;
    return cv::getTextSize(text, font, scale, 1, &base);
  };
  const size_t n_ticks = data.x_ticks.size();
  auto px_category = [&](size_t i) {
    return n_ticks == 1 ? (x0 + x1) / 2 : x0 + 30 + static_cast<int>(i * (x1 - x0 - 60) / (n_ticks - 1));
  };
  auto px_value = [&](double v) { return x0 + static_cast<int>(std::lround((v - x.lo) / (x.hi - x.lo) * (x1 - x0))); };
  auto py = [&](double v) { return y0 - static_cast<int>(std::lround((v - y.lo) / (y.hi - y.lo) * (y0 - y1))); };
  // Grid and y ticks.
  for (double v = y.lo; v <= y.hi + y.step * 1e-6; v += y.step) {
    const int yy = py(v);
    cv::line(img, {x0, yy}, {x1, yy}, grey, 1);
    cv::line(img, {x0 - 5, yy}, {x0, yy}, black, 1);
    const std::string t = TickText(v, y.step);
    const cv::Size sz = text_size(t, 0.45);
    put(t, {x0 - 10 - sz.width, yy + sz.height / 2}, 0.45);
  }
  // X ticks.
  auto x_tick = [&](int xx, const std::string& label) {
    cv::line(img, {xx, y0}, {xx, y0 + 5}, black, 1);
    put(label, {xx - text_size(label, 0.5).width / 2, y0 + 25}, 0.5);
  };
  if (categorical) {
    for (size_t i = 0; i < n_ticks; ++i) x_tick(px_category(i), data.x_ticks[i]);
  } else {
    for (double v = x.lo; v <= x.hi + x.step * 1e-6; v += x.step) x_tick(px_value(v), TickText(v, x.step));
  }
  cv::rectangle(img, {x0, y1}, {x1, y0}, black, 1);
  // Title and axis labels.
  if (!data.title.empty()) put(data.title, {(x0 + x1 - text_size(data.title, 0.6).width) / 2, 25}, 0.6);
  put(data.x_label, {(x0 + x1 - text_size(data.x_label, 0.55).width) / 2, height - 30}, 0.55);
  {
    // The y label, drawn horizontally then rotated into place.
    int base = 0;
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
  // Series; default colours: matplotlib's tab10 cycle.
  static const int kColours[] = {0x1f77b4, 0xff7f0e, 0x2ca02c, 0xd62728, 0x9467bd, 0x8c564b, 0xe377c2, 0x7f7f7f};
  int next_colour = 0, legend_row = 0;
  for (const LinePlotSeries& series : data.series) {
    const cv::Scalar colour = Bgr(series.rgb >= 0 ? series.rgb : kColours[next_colour++ % 8]);
    auto point = [&](size_t i) {
      return cv::Point(categorical ? px_category(i) : px_value(series.x[i]), py(series.values[i]));
    };
    auto finite = [&](size_t i) {
      return std::isfinite(series.values[i]) && (categorical || std::isfinite(series.x[i]));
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
