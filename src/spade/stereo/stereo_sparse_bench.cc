// The stereo step (detection on both images, matching, filters) on the Middlebury Motorcycle pair of
// python3-skimage (741x500, resized; a synthetic textured plane when absent), at FLSea's frame size 968x608 and at
// 1482x1000 (1.5 MP, 2x upscaled: the largest real textured pair here). Args: width, features per image
// (SIFT max_features or binary_max_features; 0 = all), matcher (0 band, 1 global), detector (StereoDetector),
// sub-pixel (0/1). Counters: points, and against the GT disparity the median |d − d_gt| (px), the share within 2 px
// and the median relative depth error.
#include <benchmark/benchmark.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include "spade/io/image_io.h"
#include "spade/io/npz.h"
#include "spade/stereo/opencv_internal.h"
#include "spade/stereo/stereo_sparse.h"
#include "spade/stereo/test_helpers.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"

namespace spade {
namespace {

const char* const kDir = "/usr/lib/python3/dist-packages/skimage/data/";

ImageU8 Resized(const ImageU8& image, ImageSize size) {
  cv::Mat out;
  cv::resize(stereo_internal::MatView(image), out, cv::Size(size.width, size.height), 0, 0,
             size.width < image.size.width ? cv::INTER_AREA : cv::INTER_CUBIC);
  return stereo_internal::FromMat(out);
}

struct Pair {
  ImageU8 left, right;
  StereoCalibration calibration;
  std::vector<float> gt_disparity;  // at 741x500 (empty: synthetic, constant disparity below)
  double synthetic_disparity = 0;
};

const Pair& TestPair(int width) {
  static std::map<int, Pair> pairs;
  auto it = pairs.find(width);
  if (it != pairs.end()) return it->second;
  Pair p;
  const std::string dir = kDir;
  // 968 wide: FLSea's 968x608 (as before); otherwise Motorcycle's aspect (1482 -> 1482x1000).
  const ImageSize size{width == 968 ? 608 : width * 500 / 741, width};
  if (FileExists(dir + "motorcycle_left.png") && FileExists(dir + "motorcycle_right.png")) {
    const ImageU8 l = ReadRgbImage(dir + "motorcycle_left.png");
    p.left = Resized(l, size);
    p.right = Resized(ReadRgbImage(dir + "motorcycle_right.png"), size);
    p.calibration =
        StereoCalibration::FromRectified(l.size, 994.978, 0.193001, 311.193, 254.877, 31.086).ScaledTo(size);
    if (FileExists(dir + "motorcycle_disp.npz") && NpzDeflateSupported())
      p.gt_disparity = ReadNpzArray(dir + "motorcycle_disp.npz", "arr_0.npy").ToFloat32();
  } else {
    const cv::Mat tex = stereo_testing::RandomTexture(size.height, size.width + 64, 5);
    p.synthetic_disparity = 25.3;
    p.left = stereo_testing::ToRgb(stereo_testing::WarpAffine(tex, {size.width, size.height}, 1, 0, 32, 0, 1, 0));
    p.right = stereo_testing::ToRgb(
        stereo_testing::WarpAffine(tex, {size.width, size.height}, 1, 0, 32 + p.synthetic_disparity, 0, 1, 0));
    p.calibration = StereoCalibration::FromRectified(size, 700, 0.1);
  }
  return pairs.emplace(width, std::move(p)).first->second;
}

void BM_StereoSparse(benchmark::State& state) {
  const Pair& p = TestPair(static_cast<int>(state.range(0)));
  const StereoRectifier rig(p.calibration);
  StereoSparseOptions o;
  o.sift.max_features = static_cast<int>(state.range(1));
  o.binary_max_features = static_cast<int>(state.range(1));
  o.matcher = state.range(2) == 0 ? StereoMatcher::kBand : StereoMatcher::kGlobal;
  o.detector = static_cast<StereoDetector>(state.range(3));
  o.subpixel = state.range(4) != 0;
  StereoSparseResult r;
  for (auto _ : state) {
    r = ComputeStereoSparse(p.left, p.right, rig, o);
    benchmark::DoNotOptimize(r.points.points.data());
  }
  state.SetLabel(StrCat(StereoDetectorName(o.detector), " ", StereoMatcherName(o.matcher)));
  state.counters["points"] = static_cast<double>(r.points.size());
  // Against the ground truth: the GT disparity at 741x500 scaled to this width (d_gt · W / 741).
  const double sx = static_cast<double>(p.calibration.size.width) / 741,
               sy = static_cast<double>(p.calibration.size.height) / 500;
  std::vector<double> dd, rel;
  for (size_t i = 0; i < r.points.size(); ++i) {
    const SparsePoint& q = r.points.points[i];
    double d_gt = p.synthetic_disparity;
    if (!p.gt_disparity.empty()) {
      const size_t row = std::min<size_t>(499, static_cast<size_t>(q.v / sy)),
                   col = std::min<size_t>(740, static_cast<size_t>(q.u / sx));
      d_gt = p.gt_disparity[row * 741 + col] * sx;
    }
    if (!std::isfinite(d_gt)) continue;
    dd.push_back(std::abs(r.disparity_px[i] - d_gt));
    const double c = p.calibration.focal_px * p.calibration.baseline_m;
    const double z_gt = c / (d_gt + p.calibration.doffs_px);
    rel.push_back(std::abs(q.depth_m - z_gt) / z_gt);
  }
  if (!dd.empty()) {
    std::sort(dd.begin(), dd.end());
    std::sort(rel.begin(), rel.end());
    state.counters["disp_err_med_px"] = dd[dd.size() / 2];
    state.counters["within_2px"] =
        static_cast<double>(std::count_if(dd.begin(), dd.end(), [](double e) { return e <= 2; })) / dd.size();
    state.counters["rel_err_med"] = rel[rel.size() / 2];
  }
}
// Today's default (2000 SIFT, global) against the band matcher and the detectors, at 968x608 and 1482x1000.
BENCHMARK(BM_StereoSparse)
    ->ArgNames({"w", "feat", "global", "det", "subpx"})
    ->Args({968, 2000, 1, 0, 0})
    ->Args({968, 2000, 0, 0, 0})
    ->Args({968, 0, 0, 0, 0})
    ->Args({968, 0, 1, 0, 0})
    ->Args({968, 5000, 0, 1, 1})
    ->Args({968, 5000, 0, 2, 1})
    ->Args({968, 5000, 0, 3, 1})
    ->Args({1482, 2000, 1, 0, 0})
    ->Args({1482, 0, 0, 0, 0})
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace spade

BENCHMARK_MAIN();
