#include "spade/eval/confidence_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <cstring>
#include <random>
#include <utility>

#include "spade/eval/resize.h"
#include "spade/util/check.h"

namespace spade {

void ConfidenceOptions::Check() const {
  SPADE_CHECK(num_fractions >= 2, "ConfidenceOptions.num_fractions must be >= 2, got ", num_fractions);
}

std::vector<double> ConfidenceOptions::Fractions() const {
  std::vector<double> f(static_cast<size_t>(std::max(num_fractions, 0)));
  for (size_t k = 0; k < f.size(); ++k) f[k] = static_cast<double>(k) / num_fractions;
  return f;
}

namespace {

bool ValidSigma(double s) { return std::isfinite(s) && s >= 0; }

// In-place Fisher–Yates shuffle with a platform-independent index rule (std::shuffle's is implementation-defined).
template <typename T>
void SeededShuffle(std::vector<T>* v, std::uint32_t seed) {
  std::mt19937 rng(seed);
  for (size_t i = v->size(); i > 1; --i) {
    const size_t j = static_cast<size_t>((static_cast<std::uint64_t>(rng()) * i) >> 32);
    std::swap((*v)[i - 1], (*v)[j]);
  }
}

// Pixels kept at each fraction: K_k = N − floor(k·N / n) (>= 1: k < n).
std::vector<size_t> KeptCounts(size_t n_pixels, int num_fractions) {
  std::vector<size_t> kept(static_cast<size_t>(num_fractions));
  for (size_t k = 0; k < kept.size(); ++k) {
    kept[k] = n_pixels - static_cast<size_t>((static_cast<unsigned long long>(k) * n_pixels) /
                                             static_cast<unsigned long long>(num_fractions));
  }
  return kept;
}

// A sparsification curve from one pass over the errors, most confident first: Add(e, key) each in order, then
// Finish. MAE and RMSE of the first K_k errors for every k, without storing the errors. With keys (ascending), a
// cut inside a run of equal keys keeps that run's share of its sums (a run's bounds are known when it ends).
class CurveAccumulator {
 public:
  CurveAccumulator(const std::vector<size_t>& kept, bool use_keys) : kept_(kept), use_keys_(use_keys) {
    cuts_ = kept;
    std::sort(cuts_.begin(), cuts_.end());
    s1_at_cut_.assign(cuts_.size(), 0.0);
    s2_at_cut_.assign(cuts_.size(), 0.0);
  }
  void Add(double e, double key) {
    if (!use_keys_ || i_ == 0 || key != key_) Boundary();
    key_ = key;
    s1_ += e;
    s2_ += e * e;
    ++i_;
  }
  void Finish(std::vector<double>* mae, std::vector<double>* rmse) {
    Boundary();
    mae->assign(kept_.size(), 0.0);
    rmse->assign(kept_.size(), 0.0);
    for (size_t k = 0; k < kept_.size(); ++k) {
      const size_t c = static_cast<size_t>(std::lower_bound(cuts_.begin(), cuts_.end(), kept_[k]) - cuts_.begin());
      const double K = static_cast<double>(kept_[k]);
      (*mae)[k] = s1_at_cut_[c] / K;
      (*rmse)[k] = std::sqrt(std::max(s2_at_cut_[c], 0.0) / K);
    }
  }

 private:
  // Position i_ starts a new run (or ends the sequence): resolve the cuts up to it.
  void Boundary() {
    while (next_ < cuts_.size() && cuts_[next_] <= i_) {
      const size_t K = cuts_[next_];
      if (K == i_) {
        s1_at_cut_[next_] = s1_;
        s2_at_cut_[next_] = s2_;
      } else {  // inside the run [a_, i_)
        const double share = static_cast<double>(K - a_) / static_cast<double>(i_ - a_);
        s1_at_cut_[next_] = a1_ + share * (s1_ - a1_);
        s2_at_cut_[next_] = a2_ + share * (s2_ - a2_);
      }
      ++next_;
    }
    a_ = i_;
    a1_ = s1_;
    a2_ = s2_;
  }

  const std::vector<size_t>& kept_;
  const bool use_keys_;
  std::vector<size_t> cuts_;  // kept counts, ascending
  std::vector<double> s1_at_cut_, s2_at_cut_;
  size_t next_ = 0;                // next cut to resolve
  size_t i_ = 0;                   // errors added
  double s1_ = 0, s2_ = 0;         // their sum and sum of squares
  size_t a_ = 0;                   // start of the current run of equal keys
  double a1_ = 0, a2_ = 0;         // sums before it
  double key_ = 0;
};

// Stable LSD radix sort on a 32-bit key (three passes of 11 bits; a pass where every key shares the digit is
// skipped).
template <typename T, typename KeyFn>
void RadixSort(std::vector<T>* v, KeyFn key) {
  std::vector<T> tmp(v->size());
  constexpr int kBits = 11;
  constexpr size_t kBuckets = size_t{1} << kBits;
  std::vector<size_t> count(kBuckets);
  for (int shift = 0; shift < 32; shift += kBits) {
    std::fill(count.begin(), count.end(), 0);
    for (const T& x : *v) ++count[(key(x) >> shift) & (kBuckets - 1)];
    if (std::find(count.begin(), count.end(), v->size()) != count.end()) continue;
    size_t sum = 0;
    for (size_t& c : count) {
      const size_t here = c;
      c = sum;
      sum += here;
    }
    for (const T& x : *v) tmp[count[(key(x) >> shift) & (kBuckets - 1)]++] = x;
    v->swap(tmp);
  }
}

// The bits of a float >= 0 (−0 as +0): ordered as the values.
std::uint32_t OrderedBits(float x) {
  if (x == 0) x = 0;
  std::uint32_t bits;
  std::memcpy(&bits, &x, sizeof bits);
  return bits;
}

double Area(const std::vector<double>& f, const std::vector<double>& curve, const std::vector<double>& oracle) {
  double area = 0;
  for (size_t k = 0; k + 1 < f.size(); ++k) {
    area += (f[k + 1] - f[k]) * ((curve[k] - oracle[k]) + (curve[k + 1] - oracle[k + 1])) / 2;
  }
  return area;
}

// The scores from the three curves (accumulated over the same n pixels) and the coverage counts.
ConfidenceMetrics Score(size_t n, CurveAccumulator* by_sigma, CurveAccumulator* oracle, CurveAccumulator* random,
                        long long within_1, long long within_2, long long invalid, const ConfidenceOptions& options) {
  ConfidenceMetrics m;
  m.num_pixels = static_cast<long long>(n);
  m.invalid_sigma_pixels = invalid;
  m.coverage_1sigma = static_cast<double>(within_1) / static_cast<double>(n);
  m.coverage_2sigma = static_cast<double>(within_2) / static_cast<double>(n);
  m.fractions = options.Fractions();
  by_sigma->Finish(&m.curve_mae, &m.curve_rmse);
  oracle->Finish(&m.oracle_mae, &m.oracle_rmse);
  random->Finish(&m.random_mae, &m.random_rmse);
  m.ause_mae = Area(m.fractions, m.curve_mae, m.oracle_mae);
  m.ause_rmse = Area(m.fractions, m.curve_rmse, m.oracle_rmse);
  m.ause_random_mae = Area(m.fractions, m.random_mae, m.oracle_mae);
  m.ause_random_rmse = Area(m.fractions, m.random_rmse, m.oracle_rmse);
  return m;
}

}  // namespace

ConfidenceMetrics ComputeConfidenceMetrics(const std::vector<double>& abs_error_m, const std::vector<double>& sigma_m,
                                           const ConfidenceOptions& options) {
  options.Check();
  SPADE_CHECK(abs_error_m.size() == sigma_m.size(), "confidence metrics: ", abs_error_m.size(), " errors but ",
              sigma_m.size(), " σ values");
  std::vector<std::pair<double, double>> by_sigma;  // (σ, error)
  by_sigma.reserve(abs_error_m.size());
  long long invalid = 0, within_1 = 0, within_2 = 0;
  for (size_t i = 0; i < abs_error_m.size(); ++i) {
    const double e = abs_error_m[i], s = sigma_m[i];
    SPADE_CHECK(std::isfinite(e) && e >= 0, "confidence metrics: error ", i, " is ", e, ", need a finite value >= 0");
    if (!ValidSigma(s)) {
      ++invalid;
      continue;
    }
    by_sigma.emplace_back(s, e);
    within_1 += e <= s;
    within_2 += e <= 2 * s;
  }
  SPADE_CHECK(!by_sigma.empty(), "confidence metrics: no pixel with a valid σ (", invalid, " invalid)");
  std::vector<double> random_err(by_sigma.size());
  for (size_t i = 0; i < by_sigma.size(); ++i) random_err[i] = by_sigma[i].second;
  std::vector<double> oracle_err = random_err;
  SeededShuffle(&random_err, options.random_seed);
  std::sort(oracle_err.begin(), oracle_err.end());
  std::sort(by_sigma.begin(), by_sigma.end());
  const std::vector<size_t> kept = KeptCounts(by_sigma.size(), options.num_fractions);
  CurveAccumulator sigma_curve(kept, true), oracle_curve(kept, false), random_curve(kept, false);
  for (const auto& p : by_sigma) sigma_curve.Add(p.second, p.first);
  for (double e : oracle_err) oracle_curve.Add(e, 0);
  for (double e : random_err) random_curve.Add(e, 0);
  return Score(by_sigma.size(), &sigma_curve, &oracle_curve, &random_curve, within_1, within_2, invalid, options);
}

namespace {

struct Candidate {
  float sigma;
  float gt;
  float pred;  // raw prediction (NaN / ±inf allowed)
};

// The prediction as the depth metrics clamp it for cap r (metrics.cc's order: floor, +inf → r, NaN → floor).
double Clamped(float raw, double floor_m, double r) {
  double pv = raw;
  if (pv < floor_m) pv = floor_m;
  if (std::isinf(pv)) pv = r;
  if (std::isnan(pv)) pv = floor_m;
  return pv;
}

}  // namespace

FrameConfidence ComputeFrameConfidence(const DepthMap& gt, const ImageF& prediction_m, const ImageF& sigma_m,
                                       const MetricsOptions& metrics, const ConfidenceOptions& options,
                                       const std::string& id) {
  metrics.Check();
  options.Check();
  const std::string where = id.empty() ? std::string() : " (frame " + id + ")";
  const size_t n = static_cast<size_t>(gt.size.NumPixels());
  SPADE_CHECK(!gt.size.Empty() && gt.depth_m.size() == n && gt.valid.size() == n, "confidence metrics", where,
              ": ground truth of size ", gt.size.ToString(), " holds ", gt.depth_m.size(), " values");
  SPADE_CHECK(prediction_m.size == gt.size && prediction_m.channels == 1 && prediction_m.data.size() == n,
              "confidence metrics", where, ": the prediction must be single-channel at the ground truth's size ",
              gt.size.ToString(), ", got ", prediction_m.size.ToString(), "x", prediction_m.channels);
  SPADE_CHECK(sigma_m.size == gt.size && sigma_m.channels == 1 && sigma_m.data.size() == n, "confidence metrics",
              where, ": σ must be single-channel at the ground truth's size ", gt.size.ToString(), ", got ",
              sigma_m.size.ToString(), "x", sigma_m.channels);
  const double floor_m = metrics.min_depth_m;
  const double r_max = *std::max_element(metrics.ranges_m.begin(), metrics.ranges_m.end());
  const size_t num_ranges = metrics.ranges_m.size();

  // Every pixel any range selects, with a valid σ; pixels with an invalid σ only counted. Per range: counts.
  std::vector<Candidate> candidates;
  candidates.reserve(n);
  std::vector<long long> invalid(num_ranges, 0), selected(num_ranges, 0);
  for (size_t i = 0; i < n; ++i) {
    if (!gt.valid[i]) continue;
    const float g = gt.depth_m[i];
    if (!(g > floor_m && g < r_max)) continue;
    const float s = sigma_m.data[i];
    const bool valid = ValidSigma(s);
    for (size_t r = 0; r < num_ranges; ++r) {
      const bool in = g < metrics.ranges_m[r];
      invalid[r] += in && !valid;
      selected[r] += in && valid;
    }
    if (valid) candidates.push_back({s == 0 ? 0.0f : s, g, prediction_m.data[i]});
  }

  // Orderings, once per frame (stable radix sorts: O(N)); each range takes its pixels from them in order.
  std::vector<Candidate> random_order = candidates;
  SeededShuffle(&random_order, options.random_seed);
  std::vector<Candidate> sigma_order = std::move(candidates);
  RadixSort(&sigma_order, [](const Candidate& c) { return OrderedBits(c.sigma); });
  // Oracle: the error is the same in every range except for a +inf prediction (→ r), ranked per range apart.
  // Ranked by the error rounded to float32 (monotone, so only errors within one float32 step may swap: their
  // sums are exact).
  struct Oracle {
    float gt;
    float pred;
  };
  auto oracle_error = [floor_m, r_max](const Oracle& o) { return std::fabs(Clamped(o.pred, floor_m, r_max) - o.gt); };
  std::vector<Oracle> oracle_order;
  std::vector<float> far_gt;  // ground truth of +inf predictions, descending
  oracle_order.reserve(sigma_order.size());
  for (const Candidate& c : sigma_order) {
    if (std::isinf(c.pred) && c.pred > 0) {
      far_gt.push_back(c.gt);
    } else {
      oracle_order.push_back({c.gt, c.pred});
    }
  }
  RadixSort(&oracle_order, [&](const Oracle& o) { return OrderedBits(static_cast<float>(oracle_error(o))); });
  std::sort(far_gt.begin(), far_gt.end(), [](float a, float b) { return a > b; });

  FrameConfidence result;
  result.id = id;
  for (size_t ri = 0; ri < num_ranges; ++ri) {
    const double r = metrics.ranges_m[ri];
    RangeConfidence rc;
    rc.range_m = r;
    rc.evaluated = selected[ri] > 0;
    rc.metrics.invalid_sigma_pixels = invalid[ri];
    if (rc.evaluated) {
      const size_t count = static_cast<size_t>(selected[ri]);
      const std::vector<size_t> kept = KeptCounts(count, options.num_fractions);
      CurveAccumulator sigma_curve(kept, true), oracle_curve(kept, false), random_curve(kept, false);
      long long within_1 = 0, within_2 = 0;
      for (const Candidate& c : sigma_order) {
        if (!(c.gt < r)) continue;
        const double e = std::fabs(Clamped(c.pred, floor_m, r) - c.gt);
        sigma_curve.Add(e, c.sigma);
        within_1 += e <= c.sigma;
        within_2 += e <= 2.0 * c.sigma;
      }
      for (const Candidate& c : random_order) {
        if (c.gt < r) random_curve.Add(std::fabs(Clamped(c.pred, floor_m, r) - c.gt), 0);
      }
      // Merge the range's +inf predictions (error r − g, ascending as g descends) into the oracle order.
      auto far = far_gt.begin();
      auto next_far = [&] {
        while (far != far_gt.end() && !(*far < r)) ++far;
      };
      next_far();
      for (const Oracle& o : oracle_order) {
        if (!(o.gt < r)) continue;
        const double e = oracle_error(o);  // the same in every range: not +inf
        while (far != far_gt.end() && r - *far < e) {
          oracle_curve.Add(r - *far, 0);
          ++far;
          next_far();
        }
        oracle_curve.Add(e, 0);
      }
      for (; far != far_gt.end(); ++far) {
        if (*far < r) oracle_curve.Add(r - *far, 0);
      }
      rc.metrics = Score(count, &sigma_curve, &oracle_curve, &random_curve, within_1, within_2, invalid[ri], options);
    }
    result.ranges.push_back(std::move(rc));
  }
  return result;
}

ImageF ScoredPrediction(const DepthMap& prediction, ImageSize target) {
  ImageF raw(prediction.size, 1);
  SPADE_CHECK(!prediction.size.Empty() && prediction.depth_m.size() == raw.data.size() &&
                  prediction.valid.size() == raw.data.size(),
              "prediction of size ", prediction.size.ToString(), " holds ", prediction.depth_m.size(), " values");
  for (size_t i = 0; i < raw.data.size(); ++i) {
    // As ComputeFrameMetrics(DepthMap): invalid → NaN, except an invalid +inf ("beyond range" → the cap r).
    const float d = prediction.depth_m[i];
    const bool far = !prediction.valid[i] && std::isinf(d) && d > 0;
    raw.data[i] = prediction.valid[i] || far ? d : std::numeric_limits<float>::quiet_NaN();
  }
  if (raw.size == target) return raw;
  return ResizeBilinearAlignCorners(raw, target);
}

ImageF SigmaAtSize(const DepthMap& sigma_m, ImageSize target) {
  ImageF raw(sigma_m.size, 1);
  SPADE_CHECK(!sigma_m.size.Empty() && sigma_m.depth_m.size() == raw.data.size() &&
                  sigma_m.valid.size() == raw.data.size(),
              "σ map of size ", sigma_m.size.ToString(), " holds ", sigma_m.depth_m.size(), " values");
  for (size_t i = 0; i < raw.data.size(); ++i) {
    raw.data[i] = sigma_m.valid[i] ? sigma_m.depth_m[i] : std::numeric_limits<float>::quiet_NaN();
  }
  if (raw.size == target) return raw;
  return ResizeBilinearAlignCorners(raw, target);
}

std::vector<ConfidenceSummary> AverageConfidenceOverFrames(const std::vector<FrameConfidence>& frames,
                                                           const MetricsOptions& metrics,
                                                           const ConfidenceOptions& options) {
  metrics.Check();
  options.Check();
  const size_t num_fractions = static_cast<size_t>(options.num_fractions);
  std::vector<ConfidenceSummary> out(metrics.ranges_m.size());
  for (size_t r = 0; r < out.size(); ++r) {
    out[r].range_m = metrics.ranges_m[r];
    ConfidenceMetrics& m = out[r].mean;
    m.fractions = options.Fractions();
    for (std::vector<double>* c :
         {&m.curve_mae, &m.oracle_mae, &m.random_mae, &m.curve_rmse, &m.oracle_rmse, &m.random_rmse}) {
      c->assign(num_fractions, 0.0);
    }
  }
  using Curve = std::vector<double> ConfidenceMetrics::*;
  static const Curve kCurves[] = {&ConfidenceMetrics::curve_mae,  &ConfidenceMetrics::oracle_mae,
                                  &ConfidenceMetrics::random_mae, &ConfidenceMetrics::curve_rmse,
                                  &ConfidenceMetrics::oracle_rmse, &ConfidenceMetrics::random_rmse};
  using Value = double ConfidenceMetrics::*;
  static const Value kValues[] = {&ConfidenceMetrics::coverage_1sigma, &ConfidenceMetrics::coverage_2sigma,
                                  &ConfidenceMetrics::ause_mae,        &ConfidenceMetrics::ause_rmse,
                                  &ConfidenceMetrics::ause_random_mae, &ConfidenceMetrics::ause_random_rmse};
  for (const FrameConfidence& f : frames) {
    if (f.ranges.empty()) continue;
    SPADE_CHECK(f.ranges.size() == out.size(), "frame ", f.id, " has confidence in ", f.ranges.size(),
                " ranges, expected ", out.size());
    for (size_t r = 0; r < out.size(); ++r) {
      const RangeConfidence& fr = f.ranges[r];
      SPADE_CHECK(fr.range_m == out[r].range_m, "frame ", f.id, ": confidence range ", r, " is ", fr.range_m,
                  " m, expected ", out[r].range_m, " m");
      ConfidenceMetrics& m = out[r].mean;
      m.invalid_sigma_pixels += fr.metrics.invalid_sigma_pixels;
      if (!fr.evaluated) continue;
      ++out[r].frames;
      m.num_pixels += fr.metrics.num_pixels;
      for (Value v : kValues) m.*v += fr.metrics.*v;
      for (Curve c : kCurves) {
        SPADE_CHECK((fr.metrics.*c).size() == num_fractions, "frame ", f.id, ": a sparsification curve has ",
                    (fr.metrics.*c).size(), " points, expected ", num_fractions);
        for (size_t k = 0; k < num_fractions; ++k) (m.*c)[k] += (fr.metrics.*c)[k];
      }
    }
  }
  for (ConfidenceSummary& s : out) {
    if (s.frames == 0) {
      for (Curve c : kCurves) (s.mean.*c).clear();
      s.mean.fractions.clear();
      continue;
    }
    const double nf = static_cast<double>(s.frames);
    for (Value v : kValues) s.mean.*v /= nf;
    for (Curve c : kCurves) {
      for (double& x : s.mean.*c) x /= nf;
    }
  }
  return out;
}

}  // namespace spade
