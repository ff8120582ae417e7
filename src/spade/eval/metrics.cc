#include "spade/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "spade/eval/resize.h"
#include "spade/util/check.h"
#include "spade/util/statistics.h"

namespace spade {

void MetricsOptions::Check() const {
  SPADE_CHECK(std::isfinite(min_depth_m) && min_depth_m > 0, "MetricsOptions.min_depth_m must be > 0, got ",
              min_depth_m);
  SPADE_CHECK(!ranges_m.empty(), "MetricsOptions.ranges_m (--ranges) is empty: give at least one range cap (m)");
  for (double r : ranges_m) {
    SPADE_CHECK(std::isfinite(r) && r > min_depth_m, "MetricsOptions.ranges_m (--ranges): each cap must be finite and > ",
                min_depth_m, " m, got ", r);
  }
}

const std::vector<MetricInfo>& AllMetrics() {
  static const std::vector<MetricInfo> metrics = {
      {"mae", "MAE", "m", &DepthErrors::mae, false},
      {"rmse", "RMSE", "m", &DepthErrors::rmse, false},
      {"abs_rel", "AbsRel", "", &DepthErrors::abs_rel, false},
      {"sq_rel", "SqRel", "m", &DepthErrors::sq_rel, false},
      {"rmse_log", "RMSE_log", "", &DepthErrors::rmse_log, false},
      {"log10", "log10", "", &DepthErrors::log10, false},
      {"silog", "SILog", "", &DepthErrors::silog, false},
      {"imae", "iMAE", "1/m", &DepthErrors::imae, false},
      {"irmse", "iRMSE", "1/m", &DepthErrors::irmse, false},
      {"iabs_rel", "iAbsRel", "", &DepthErrors::iabs_rel, false},
      {"delta1", "δ<1.25", "", &DepthErrors::delta1, true},
      {"delta2", "δ<1.25²", "", &DepthErrors::delta2, true},
      {"delta3", "δ<1.25³", "", &DepthErrors::delta3, true},
      {"mdae", "MdAE", "m", &DepthErrors::mdae, false},
      {"p90", "P90", "m", &DepthErrors::p90, false},
  };
  return metrics;
}

const MetricInfo& FindMetric(const std::string& key) {
  std::string keys;
  for (const MetricInfo& m : AllMetrics()) {
    if (key == m.key) return m;
    keys += keys.empty() ? "" : ", ";
    keys += m.key;
  }
  SPADE_THROW("unknown metric '", key, "'; known: ", keys);
}

DepthErrors ComputeDepthErrors(const std::vector<double>& gt_m, const std::vector<double>& pred_m) {
  SPADE_CHECK(gt_m.size() == pred_m.size(), "metrics: ", gt_m.size(), " ground-truth values but ", pred_m.size(),
              " predictions");
  SPADE_CHECK(!gt_m.empty(), "metrics: no valid pixel");
  const size_t n = gt_m.size();
  constexpr double kLogFloor = 1e-8;  // the reference clamps log arguments (SILog) at this value
  double sum_abs = 0, sum_sq = 0, sum_abs_rel = 0, sum_sq_rel = 0, sum_log_sq = 0, sum_log10 = 0;
  double sum_log_ratio = 0, sum_iabs = 0, sum_isq = 0, sum_iabs_rel = 0;
  long long d1 = 0, d2 = 0, d3 = 0;
  std::vector<double> abs_err(n);
  for (size_t i = 0; i < n; ++i) {
    const double g = gt_m[i], p = pred_m[i];
    const double diff = p - g;
    const double ad = std::fabs(diff);
    abs_err[i] = ad;
    sum_abs += ad;
    sum_sq += diff * diff;
    sum_abs_rel += ad / g;
    sum_sq_rel += diff * diff / g;
    const double lg = std::log(std::max(g, kLogFloor)), lp = std::log(std::max(p, kLogFloor));
    sum_log_sq += (lg - lp) * (lg - lp);
    sum_log_ratio += lg - lp;
    sum_log10 += std::fabs(std::log10(g) - std::log10(p));
    const double ig = 1.0 / g, ip = 1.0 / p;
    const double idiff = std::fabs(ig - ip);
    sum_iabs += idiff;
    sum_isq += idiff * idiff;
    sum_iabs_rel += idiff / ig;
    const double ratio = std::max(g / p, p / g);
    d1 += ratio < 1.25;
    d2 += ratio < 1.25 * 1.25;
    d3 += ratio < 1.25 * 1.25 * 1.25;
  }
  const double nd = static_cast<double>(n);
  DepthErrors e;
  e.num_pixels = static_cast<long long>(n);
  e.mae = sum_abs / nd;
  e.rmse = std::sqrt(sum_sq / nd);
  e.abs_rel = sum_abs_rel / nd;
  e.sq_rel = sum_sq_rel / nd;
  e.rmse_log = std::sqrt(sum_log_sq / nd);
  e.log10 = sum_log10 / nd;
  e.imae = sum_iabs / nd;
  e.irmse = std::sqrt(sum_isq / nd);
  e.iabs_rel = sum_iabs_rel / nd;
  e.delta1 = static_cast<double>(d1) / nd;
  e.delta2 = static_cast<double>(d2) / nd;
  e.delta3 = static_cast<double>(d3) / nd;
  // SILog needs α first: a second pass, as the reference does, rather than the cancellation-prone
  // mean(x²) − mean(x)² form.
  const double alpha = sum_log_ratio / nd;
  double sum_silog = 0;
  for (size_t i = 0; i < n; ++i) {
    const double x = std::log(std::max(pred_m[i], kLogFloor)) - std::log(std::max(gt_m[i], kLogFloor)) + alpha;
    sum_silog += x * x;
  }
  e.silog = std::sqrt(sum_silog / nd);
  // Order statistics, bit-identical to np.median and np.percentile (util/statistics.h).
  e.mdae = Median(abs_err);
  e.p90 = Percentile(std::move(abs_err), 90);
  return e;
}

namespace {

FrameMetrics MetricsOnSameSize(const DepthMap& gt, const std::vector<float>& pred, const MetricsOptions& options,
                               const std::string& id) {
  FrameMetrics result;
  result.id = id;
  const size_t n = gt.depth_m.size();
  const double floor_m = options.min_depth_m;
  std::vector<double> g, p;
  g.reserve(n);
  p.reserve(n);
  for (double r : options.ranges_m) {
    g.clear();
    p.clear();
    for (size_t i = 0; i < n; ++i) {
      if (!gt.valid[i]) continue;
      const double gv = gt.depth_m[i];
      if (!(gv > floor_m && gv < r)) continue;
      double pv = pred[i];
      // The reference's order: below the floor (including −inf) first, then +inf → r, then NaN.
      if (pv < floor_m) pv = floor_m;
      if (std::isinf(pv)) pv = r;
      if (std::isnan(pv)) pv = floor_m;
      g.push_back(gv);
      p.push_back(pv);
    }
    RangeErrors range;
    range.range_m = r;
    range.evaluated = !g.empty();
    if (range.evaluated) range.errors = ComputeDepthErrors(g, p);
    result.ranges.push_back(range);
  }
  return result;
}

}  // namespace

FrameMetrics ComputeFrameMetrics(const DepthMap& gt, const ImageF& prediction_m, const MetricsOptions& options,
                                 const std::string& id) {
  options.Check();
  SPADE_CHECK(!gt.size.Empty(), "metrics", id.empty() ? "" : " (frame " + id + ")", ": ground truth is empty");
  SPADE_CHECK(gt.depth_m.size() == static_cast<size_t>(gt.size.NumPixels()) && gt.valid.size() == gt.depth_m.size(),
              "metrics: ground truth of size ", gt.size.ToString(), " holds ", gt.depth_m.size(), " values");
  SPADE_CHECK(!prediction_m.size.Empty() && prediction_m.channels == 1,
              "metrics", id.empty() ? "" : " (frame " + id + ")",
              ": the prediction must be a non-empty single-channel map, got ", prediction_m.size.ToString(), "x",
              prediction_m.channels);
  if (prediction_m.size == gt.size) return MetricsOnSameSize(gt, prediction_m.data, options, id);
  const ImageF resized = ResizeBilinearAlignCorners(prediction_m, gt.size);
  return MetricsOnSameSize(gt, resized.data, options, id);
}

FrameMetrics ComputeFrameMetrics(const DepthMap& gt, const DepthMap& prediction, const MetricsOptions& options,
                                 const std::string& id) {
  ImageF raw(prediction.size, 1);
  SPADE_CHECK(prediction.depth_m.size() == raw.data.size() && prediction.valid.size() == raw.data.size(),
              "metrics: prediction of size ", prediction.size.ToString(), " holds ", prediction.depth_m.size(),
              " values");
  for (size_t i = 0; i < raw.data.size(); ++i) {
    // An invalid pixel is NaN (→ min_depth_m) unless it holds +inf, a prediction "beyond range" (→ the cap r);
    // see DepthMap and DepthReadOptions::keep_positive_infinity.
    const float d = prediction.depth_m[i];
    const bool far = !prediction.valid[i] && std::isinf(d) && d > 0;
    raw.data[i] = prediction.valid[i] || far ? d : std::numeric_limits<float>::quiet_NaN();
  }
  return ComputeFrameMetrics(gt, raw, options, id);
}

std::vector<RangeSummary> AverageOverFrames(const std::vector<FrameMetrics>& frames, const MetricsOptions& options) {
  options.Check();
  std::vector<RangeSummary> out(options.ranges_m.size());
  for (size_t r = 0; r < out.size(); ++r) out[r].range_m = options.ranges_m[r];
  const auto& metrics = AllMetrics();
  for (const FrameMetrics& f : frames) {
    SPADE_CHECK(f.ranges.size() == out.size(), "frame ", f.id, " has ", f.ranges.size(), " ranges, expected ",
                out.size());
    for (size_t r = 0; r < out.size(); ++r) {
      SPADE_CHECK(f.ranges[r].range_m == out[r].range_m, "frame ", f.id, ": range ", r, " is ",
                  f.ranges[r].range_m, " m, expected ", out[r].range_m, " m");
      if (!f.ranges[r].evaluated) continue;
      ++out[r].frames;
      out[r].mean.num_pixels += f.ranges[r].errors.num_pixels;
      for (const MetricInfo& m : metrics) out[r].mean.*(m.field) += f.ranges[r].errors.*(m.field);
    }
  }
  for (RangeSummary& s : out) {
    if (s.frames == 0) continue;
    for (const MetricInfo& m : metrics) s.mean.*(m.field) /= static_cast<double>(s.frames);
  }
  return out;
}

}  // namespace spade
