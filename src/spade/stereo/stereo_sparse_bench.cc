// The stereo step (SIFT on both images, matching, filters) on a 968x608 pair: the Middlebury Motorcycle pair of
// python3-skimage resized to FLSea's frame size when installed, else a synthetic textured plane.
#include <benchmark/benchmark.h>

#include <opencv2/imgproc.hpp>

#include "spade/io/image_io.h"
#include "spade/stereo/opencv_internal.h"
#include "spade/stereo/stereo_sparse.h"
#include "spade/stereo/test_helpers.h"
#include "spade/util/atomic_file.h"

namespace spade {
namespace {

constexpr int kHeight = 608, kWidth = 968;

ImageU8 Resized(const ImageU8& image) {
  cv::Mat out;
  cv::resize(stereo_internal::MatView(image), out, cv::Size(kWidth, kHeight), 0, 0, cv::INTER_AREA);
  return stereo_internal::FromMat(out);
}

struct Pair {
  ImageU8 left, right;
  StereoCalibration calibration;
};

const Pair& TestPair() {
  static const Pair pair = [] {
    Pair p;
    const std::string dir = "/usr/lib/python3/dist-packages/skimage/data/";
    if (FileExists(dir + "motorcycle_left.png") && FileExists(dir + "motorcycle_right.png")) {
      const ImageU8 l = ReadRgbImage(dir + "motorcycle_left.png");
      p.left = Resized(l);
      p.right = Resized(ReadRgbImage(dir + "motorcycle_right.png"));
      p.calibration = StereoCalibration::FromRectified(l.size, 994.978, 0.193001, 311.193, 254.877, 31.086)
                          .ScaledTo({kHeight, kWidth});
    } else {
      const cv::Mat tex = stereo_testing::RandomTexture(kHeight, kWidth + 64, 5);
      p.left = stereo_testing::ToRgb(stereo_testing::WarpAffine(tex, {kWidth, kHeight}, 1, 0, 32, 0, 1, 0));
      p.right = stereo_testing::ToRgb(stereo_testing::WarpAffine(tex, {kWidth, kHeight}, 1, 0, 32 + 25.3, 0, 1, 0));
      p.calibration = StereoCalibration::FromRectified({kHeight, kWidth}, 700, 0.1);
    }
    return p;
  }();
  return pair;
}

void BM_StereoSparse(benchmark::State& state) {
  const Pair& p = TestPair();
  const StereoRectifier rig(p.calibration);
  StereoSparseOptions o;
  o.sift.max_features = static_cast<int>(state.range(0));
  o.subpixel = state.range(1) != 0;
  long long points = 0;
  for (auto _ : state) {
    const StereoSparseResult r = ComputeStereoSparse(p.left, p.right, rig, o);
    points = r.counts.depth_range;
    benchmark::DoNotOptimize(r.points.points.data());
  }
  state.counters["points"] = static_cast<double>(points);
}
BENCHMARK(BM_StereoSparse)->Args({2000, 0})->Args({2000, 1})->Args({1000, 0})->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace spade

BENCHMARK_MAIN();
