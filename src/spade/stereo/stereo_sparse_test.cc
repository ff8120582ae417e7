#include "spade/stereo/stereo_sparse.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "spade/io/image_io.h"
#include "spade/io/npy.h"
#include "spade/io/npz.h"
#include "spade/stereo/middlebury.h"
#include "spade/stereo/sparse_overlay.h"
#include "spade/stereo/test_helpers.h"
#include "spade/testing/testing.h"
#include "spade/util/atomic_file.h"
#include "spade/util/string_util.h"


namespace spade {
namespace {

const std::string kSkimage = "/usr/lib/python3/dist-packages/skimage/data/";

struct ErrorStats {
  long long n = 0;
  double median = 0, p95 = 0, within5 = 0;
};

ErrorStats Stats(std::vector<double> rel) {
  ErrorStats s;
  s.n = static_cast<long long>(rel.size());
  if (rel.empty()) return s;
  std::sort(rel.begin(), rel.end());
  s.median = rel[rel.size() / 2];
  s.p95 = rel[std::min(rel.size() - 1, static_cast<size_t>(0.95 * rel.size()))];
  s.within5 = static_cast<double>(std::count_if(rel.begin(), rel.end(), [](double e) { return e <= 0.05; })) /
              rel.size();
  return s;
}

// A slanted textured plane seen by a rectified rig: the left view is the texture, the right view the same plane
// with disparity d(x) = a + b·x (x = left OpenCV column), i.e. x_right = x − d(x). Returns the GT depth of a
// sparse point.
struct SyntheticPair {
  ImageU8 left, right;
  StereoCalibration calibration;
  double a = 0, b = 0;
  double Depth(float u) const {
    return calibration.focal_px * calibration.baseline_m / (a + b * (u - 0.5) + calibration.doffs_px);
  }
};

SyntheticPair MakeSlantedPair(double a, double b, double doffs) {
  const int h = 480, w = 640, margin = 48;
  const cv::Mat tex = stereo_testing::RandomTexture(h, w + 2 * margin, 7);
  SyntheticPair p;
  p.a = a;
  p.b = b;
  p.left = stereo_testing::ToRgb(stereo_testing::WarpAffine(tex, {w, h}, 1, 0, margin, 0, 1, 0));
  // Right pixel x_r shows the left point x with x − (a + b·x) = x_r: x = (x_r + a) / (1 − b).
  p.right = stereo_testing::ToRgb(
      stereo_testing::WarpAffine(tex, {w, h}, 1 / (1 - b), 0, a / (1 - b) + margin, 0, 1, 0));
  p.calibration = StereoCalibration::FromRectified({h, w}, 500.0, 0.12, -1, -1, doffs);
  return p;
}

std::vector<double> RelativeErrors(const StereoSparseResult& r, const SyntheticPair& p) {
  std::vector<double> rel;
  for (const SparsePoint& q : r.points.points) rel.push_back(std::abs(q.depth_m - p.Depth(q.u)) / p.Depth(q.u));
  return rel;
}

TEST(StereoSparse, SyntheticSlantedPlaneSubpixel) {
  // d from 21.3 to 29.3 px with doffs 3 px: depths 2.07..1.85 m (f·B = 60 px·m).
  const SyntheticPair p = MakeSlantedPair(21.3, 0.0125, 3.0);
  StereoSparseOptions o;
  o.subpixel = true;
  const StereoSparseResult r = ComputeStereoSparse(p.left, p.right, p.calibration, o);
  ASSERT_FALSE(r.too_few_matches) << r.message;
  const ErrorStats s = Stats(RelativeErrors(r, p));
  std::printf("synthetic, sub-pixel on: %s; %lld points, median rel err %.5f, p95 %.5f, within 5%% %.4f\n",
              r.counts.Summary().c_str(), s.n, s.median, s.p95, s.within5);
  EXPECT_GE(s.n, 200);
  EXPECT_GT(r.counts.subpixel_refined, r.counts.epipolar / 2);
  // Sub-pixel disparities are good to ~0.1 px of ~25 px: 1 % at the 95th percentile is generous.
  EXPECT_LT(s.median, 0.003);
  EXPECT_LT(s.p95, 0.01);
  EXPECT_EQ(r.points.frame, p.calibration.size);
  for (const SparsePoint& q : r.points.points) {
    EXPECT_GE(q.u, 0);
    EXPECT_LT(q.u, 640);
    EXPECT_GE(q.v, 0);
    EXPECT_LT(q.v, 480);
  }
  // The per-filter counts never grow.
  const StereoFilterCounts& c = r.counts;
  EXPECT_GE(c.ratio_test, c.cross_check);
  EXPECT_GE(c.cross_check, c.epipolar);
  EXPECT_GE(c.epipolar, c.positive_disparity);
  EXPECT_GE(c.positive_disparity, c.ransac);
  EXPECT_GE(c.ransac, c.depth_range);
  EXPECT_EQ(c.depth_range, static_cast<long long>(r.points.size()));
}

TEST(StereoSparse, SyntheticWithoutSubpixelAndWithRansac) {
  const SyntheticPair p = MakeSlantedPair(21.3, 0.0125, 3.0);
  StereoSparseOptions o;
  o.ransac = true;
  const StereoSparseResult r = ComputeStereoSparse(p.left, p.right, p.calibration, o);
  ASSERT_FALSE(r.too_few_matches) << r.message;
  const ErrorStats s = Stats(RelativeErrors(r, p));
  std::printf("synthetic, SIFT positions only, RANSAC: %s; median %.5f, p95 %.5f, within 5%% %.4f\n",
              r.counts.Summary().c_str(), s.median, s.p95, s.within5);
  EXPECT_EQ(r.counts.subpixel_refined, 0);
  // Independent SIFT positions in both views: a few tenths of a pixel of ~25 px.
  EXPECT_LT(s.median, 0.01);
  EXPECT_GT(s.within5, 0.95);
  EXPECT_GE(r.counts.ransac, r.counts.positive_disparity * 8 / 10);
}

TEST(StereoSparse, DepthRangeFilters) {
  const SyntheticPair p = MakeSlantedPair(21.3, 0.0125, 3.0);
  StereoSparseOptions o;
  o.max_depth_m = 1.95;  // the plane spans 1.85..2.07 m: only part of it is kept
  const StereoSparseResult r = ComputeStereoSparse(p.left, p.right, p.calibration, o);
  ASSERT_FALSE(r.too_few_matches);
  EXPECT_LT(r.counts.depth_range, r.counts.ransac);
  for (const SparsePoint& q : r.points.points) EXPECT_LE(q.depth_m, 1.95f);
}


TEST(StereoSparse, MiddleburyMotorcycleAgainstGroundTruth) {
  const std::string left_path = kSkimage + "motorcycle_left.png", right_path = kSkimage + "motorcycle_right.png",
                    disp_path = kSkimage + "motorcycle_disp.npz";
  if (!FileExists(left_path) || !FileExists(right_path) || !FileExists(disp_path))
    GTEST_SKIP() << "skipped: the Middlebury Motorcycle pair of python3-skimage is not installed (" << kSkimage << ")";
  if (!NpzDeflateSupported()) GTEST_SKIP() << "skipped: built without zlib, cannot inflate " << disp_path;
  const ImageU8 left = ReadRgbImage(left_path), right = ReadRgbImage(right_path);
  const NpyArray disp = ReadNpzArray(disp_path, "arr_0.npy");
  ASSERT_EQ(disp.shape, (std::vector<int64_t>{500, 741}));
  const std::vector<float> gt_disp = disp.ToFloat32();
  // Calibration of the 4x down-sampled images (skimage.data.stereo_motorcycle docstring).
  const double f = 994.978, doffs = 31.086, baseline = 0.193001;
  const StereoCalibration cal = StereoCalibration::FromRectified(left.size, f, baseline, 311.193, 254.877, doffs);
  for (bool subpixel : {false, true}) {
    StereoSparseOptions o;
    o.subpixel = subpixel;
    o.sift.max_features = 0;
    const StereoSparseResult r = ComputeStereoSparse(left, right, cal, o);
    ASSERT_FALSE(r.too_few_matches) << r.message;
    std::vector<double> rel;
    long long no_gt = 0;
    for (const SparsePoint& q : r.points.points) {
      const float d = gt_disp[static_cast<size_t>(q.v) * 741 + static_cast<size_t>(q.u)];
      if (!std::isfinite(d)) {
        ++no_gt;
        continue;
      }
      const double z_gt = baseline * f / (d + doffs);
      rel.push_back(std::abs(q.depth_m - z_gt) / z_gt);
    }
    const ErrorStats s = Stats(rel);
    std::printf("Motorcycle, sub-pixel %s: %s; %.1f ms; %lld points with GT (%lld without): median rel err %.4f, "
                "p95 %.4f, within 5%% %.4f\n",
                subpixel ? "on" : "off", r.counts.Summary().c_str(), r.timings.total_ms, s.n, no_gt, s.median, s.p95,
                s.within5);
    EXPECT_GE(s.n, 300);
    // Measured (OpenCV 4.6): median 0.0024, p95 0.023, within 5 % 0.97 either way. A 0.25 px disparity error at
    // d + doffs ~ 60 px is 0.4 %; SIFT leaves a few percent of mismatches on repeated structure and occlusion
    // borders, so the tail bounds leave room for another OpenCV's keypoints.
    EXPECT_LT(s.median, 0.005);
    EXPECT_GT(s.within5, 0.93);
    EXPECT_LT(s.p95, 0.05);
  }
}

TEST(StereoSparse, DifferentImageSizesThrow) {
  const ImageU8 a(ImageSize{100, 120}, 3, 128), b(ImageSize{100, 121}, 3, 128);
  const StereoCalibration cal = StereoCalibration::FromRectified({100, 120}, 100, 0.1);
  try {
    ComputeStereoSparse(a, b, cal);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("100x121"), std::string::npos) << e.what();
  }
  // Images that do not match the calibration's size.
  const StereoCalibration other = StereoCalibration::FromRectified({200, 120}, 100, 0.1);
  EXPECT_THROW(ComputeStereoSparse(a, a, other), Error);
}

TEST(StereoSparse, TooFewMatchesIsReported) {
  // A flat image has no SIFT keypoints at all.
  const ImageU8 flat(ImageSize{120, 160}, 3, 90);
  const StereoCalibration cal = StereoCalibration::FromRectified({120, 160}, 100, 0.1);
  const StereoSparseResult r = ComputeStereoSparse(flat, flat, cal);
  EXPECT_TRUE(r.too_few_matches);
  EXPECT_TRUE(r.points.points.empty());
  EXPECT_NE(r.message.find("frame skipped"), std::string::npos) << r.message;
  // A real pair with a threshold above what it yields is reported too, with its points withheld.
  const SyntheticPair p = MakeSlantedPair(21.3, 0.0125, 3.0);
  StereoSparseOptions o;
  o.min_matches = 100000;
  const StereoSparseResult r2 = ComputeStereoSparse(p.left, p.right, p.calibration, o);
  EXPECT_TRUE(r2.too_few_matches);
  EXPECT_TRUE(r2.points.points.empty());
  EXPECT_GT(r2.counts.depth_range, 10);
}

TEST(StereoSparse, OverlayColoursTheDotsByDepth) {
  const ImageU8 grey(ImageSize{60, 80}, 1, 128);
  SparsePoints pts;
  pts.frame = {60, 80};
  pts.points = {{20.5f, 30.5f, 1.0f}, {60.5f, 30.5f, 5.0f}};  // near at column 20, far at column 60
  ColorRange used;
  const ImageU8 out = DrawSparseOverlay(grey, pts, {}, &used);
  ASSERT_EQ(out.channels, 3);
  EXPECT_FLOAT_EQ(used.low, 1.08f);  // 2nd and 98th percentiles of {1, 5} (NumPy's linear rule)
  EXPECT_FLOAT_EQ(used.high, 4.92f);
  // Dot centres carry the colour map's value at t = (high − d)/(high − low), clamped to [0, 1]: 1 for the near
  // dot, 0 for the far one; untouched pixels stay grey.
  std::uint8_t near_rgb[3], far_rgb[3];
  ColormapRgb(Colormap::kTurbo, 1.0f, near_rgb);
  ColormapRgb(Colormap::kTurbo, 0.0f, far_rgb);
  for (int ch = 0; ch < 3; ++ch) {
    EXPECT_EQ(out.at(30, 20, ch), near_rgb[ch]);
    EXPECT_EQ(out.at(30, 60, ch), far_rgb[ch]);
  }
  EXPECT_GT(out.at(30, 20, 0), out.at(30, 20, 2));  // near is warm
  EXPECT_EQ(out.at(5, 5, 0), 128);
  EXPECT_EQ(out.at(5, 5, 2), 128);
}

TEST(StereoSparse, BadOptionsNameTheField) {
  StereoSparseOptions o;
  o.ratio = 1.5;
  try {
    o.Check();
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("ratio"), std::string::npos) << e.what();
  }
  o = {};
  o.max_depth_m = 0.05;
  EXPECT_THROW(o.Check(), Error);
  o = {};
  o.sift.sigma = 0;
  EXPECT_THROW(o.Check(), Error);
  o = {};
  o.epipolar_px = -1;
  EXPECT_THROW(o.Check(), Error);
}

}  // namespace
}  // namespace spade
