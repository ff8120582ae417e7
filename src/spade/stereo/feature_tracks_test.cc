#include "spade/stereo/feature_tracks.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <vector>

#include "spade/stereo/test_helpers.h"

namespace spade {
namespace {

// Frame k of a textured plane translated by k·(dx, dy) texture pixels: image(x, y) = tex(x + ox + k·dx, y + oy + k·dy),
// so every feature moves by (−dx, −dy) image pixels per frame.
ImageU8 Frame(const cv::Mat& tex, int k, double dx, double dy, int h, int w) {
  return stereo_testing::ToRgb(stereo_testing::WarpAffine(tex, {w, h}, 1, 0, 40 + k * dx, 0, 1, 40 + k * dy));
}

TEST(FeatureTracks, TracksFollowAKnownShift) {
  const int h = 360, w = 480, frames = 5;
  const double dx = 3.5, dy = -2.25;
  const cv::Mat tex = stereo_testing::RandomTexture(h + 80, w + 80, 11);
  DepthMap depth(ImageSize{h, w});
  for (int r = 0; r < h; ++r)
    for (int c = w / 2; c < w; ++c) depth.Set(r, c, 2.5f);  // ground truth only on the right half
  FeatureTracker tracker;
  std::map<long long, std::pair<float, float>> last;  // track id → (u, v) in the previous frame
  std::vector<double> err;
  int longest = 0;
  for (int k = 0; k < frames; ++k) {
    const TrackedFrame f = tracker.Track(Frame(tex, k, dx, dy, h, w), depth);
    std::printf("frame %d: %s\n", k, f.Summary().c_str());
    ASSERT_EQ(f.points.size(), f.track_ids.size());
    if (k == 0) { EXPECT_EQ(f.tracked, 0); }
    if (k > 0) { EXPECT_GT(f.tracked, f.features / 2); }
    EXPECT_GT(f.points.size(), 50u);
    EXPECT_GT(f.without_depth, 0);  // the left half has no ground truth
    std::map<long long, std::pair<float, float>> now;
    for (size_t i = 0; i < f.points.size(); ++i) {
      const SparsePoint& p = f.points.points[i];
      EXPECT_GE(p.u, w / 2.0f);
      EXPECT_FLOAT_EQ(p.depth_m, 2.5f);
      now[f.track_ids[i]] = {p.u, p.v};
      longest = std::max(longest, f.track_lengths[i]);
      auto it = last.find(f.track_ids[i]);
      if (it != last.end()) {
        err.push_back(std::hypot(p.u - it->second.first + dx, p.v - it->second.second + dy));
        EXPECT_GE(f.track_lengths[i], 2);
      }
    }
    last.swap(now);
  }
  ASSERT_GT(err.size(), 200u);
  std::sort(err.begin(), err.end());
  const double median = err[err.size() / 2], p99 = err[err.size() * 99 / 100];
  std::printf("%zu frame-to-frame displacements: error vs the true shift median %.4f px, p99 %.4f px, max %.4f px; "
              "longest track %d frames\n",
              err.size(), median, p99, err.back(), longest);
  EXPECT_LT(median, 0.1);  // SIFT keypoint localisation on a smooth texture
  EXPECT_LT(p99, 1.0);     // RANSAC (1 px) and the ratio test leave no gross mismatch
  EXPECT_EQ(longest, frames);
}

TEST(FeatureTracks, StereoDepthAndReset) {
  const int h = 360, w = 480;
  const cv::Mat tex = stereo_testing::RandomTexture(h + 80, w + 80, 12);
  const double disparity = 20.0;  // plane at f·B/d = 400·0.1/20 = 2 m
  const StereoCalibration cal = StereoCalibration::FromRectified({h, w}, 400.0, 0.1);
  const StereoRectifier rig(cal);
  FeatureTracker tracker;
  for (int k = 0; k < 2; ++k) {
    const ImageU8 left = Frame(tex, k, 2.0, 0.0, h, w);
    const ImageU8 right = stereo_testing::ToRgb(
        stereo_testing::WarpAffine(tex, {w, h}, 1, 0, 40 + 2.0 * k + disparity, 0, 1, 40));
    const TrackedFrame f = tracker.TrackStereo(left, right, rig, {});
    std::printf("stereo frame %d: %s\n", k, f.Summary().c_str());
    EXPECT_FALSE(f.stereo_too_few);
    ASSERT_GT(f.points.size(), 50u);
    for (const SparsePoint& p : f.points.points) EXPECT_NEAR(p.depth_m, 2.0, 0.05);
    if (k == 1) { EXPECT_GT(f.tracked, f.features / 2); }
  }
  tracker.Reset();
  const TrackedFrame f = tracker.Track(Frame(tex, 0, 0, 0, h, w), DepthMap(ImageSize{h, w}));
  EXPECT_EQ(f.tracked, 0);
  EXPECT_TRUE(f.points.points.empty());  // no valid ground truth at all
}

TEST(FeatureTracks, BadInput) {
  FeatureTracker tracker;
  const ImageU8 img(ImageSize{100, 120}, 3, 50);
  EXPECT_THROW(tracker.Track(img, DepthMap(ImageSize{100, 121})), Error);
  tracker.Track(img, DepthMap(ImageSize{100, 120}));
  const ImageU8 other(ImageSize{90, 120}, 3, 50);
  EXPECT_THROW(tracker.Track(other, DepthMap(ImageSize{90, 120})), Error);  // size change within a sequence
  TrackingOptions o;
  o.max_motion_px = 0;
  EXPECT_THROW(FeatureTracker{o}, Error);
}

}  // namespace
}  // namespace spade
