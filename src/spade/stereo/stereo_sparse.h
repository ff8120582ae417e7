// Single-shot sparse stereo depth (SPEC §8): features (SIFT by default) on both rectified images, matched with
// Lowe's ratio test and a cross-check, the epipolar constraint |y_left − y_right| <= tol, disparity > 0,
// optional sub-pixel refinement and RANSAC, then
//   Z = f·B / (d + doffs),   d = x_left − x_right (px)
// kept when min_depth_m <= Z <= max_depth_m. A frame with fewer than min_matches points is reported as too few
// (a co-author's Jetson pipeline skips such frames) and returns no points.
//
// Row-band matching (the default, StereoMatcher::kBand; docs/stereo.md): on a rectified pair a correspondence lies
// on the same row (± epipolar_px) and within the disparity range the depth range implies,
//   d_lo = max(min_disparity_px, f·B/max_depth_m − doffs) − m,   d_hi = min(W, f·B/min_depth_m − doffs) + m
// (W the image width; m = 1 px, plus subpixel_search_px when the sub-pixel refinement is on, so refined
// disparities are judged by the exact filters afterwards). Rules, with the features bucketed by row:
//  * candidates of a left feature: every right feature with |y_r − y_l| <= epipolar_px (any x);
//  * ratio test: best descriptor distance < band_ratio · second best, the second best taken among candidates at
//    another position than the best (SIFT repeats a keypoint once per orientation: not an ambiguity); a feature
//    without a second candidate position fails;
//  * disparity band: the best candidate must have d = x_l − x_r in [d_lo, d_hi]. (Measured: comparing only the
//    candidates inside the disparity range lets a feature whose true partner lies outside it, e.g. a swapped
//    pair, pass the ratio test against wrong ones);
//  * cross-check: the right feature's best candidate among the left features of its rows is at the query's
//    position.
// StereoMatcher::kGlobal is the former whole-image brute-force matcher (ratio, then the epipolar filter).
//
// Output frame: the left rectified image (stereo_calibration.h). A left keypoint at OpenCV position (x, y)
// (pixel centres at integers) becomes the sparse point u = x + 0.5, v = y + 0.5 (core/sparse_points.h).
#pragma once

#include <string>
#include <vector>

#include "spade/core/image.h"
#include "spade/core/sparse_points.h"
#include "spade/stereo/stereo_calibration.h"

namespace spade {

// SIFT detector settings (cv::SIFT::create).
struct SiftOptions {
  int max_features = 2000;          // keep the strongest N keypoints per image (0 = all)
  int octave_layers = 3;            // Lowe's 3 scales per octave
  double contrast_threshold = 0.04;  // DoG contrast threshold (OpenCV default, Lowe's 0.03 on [0, 1] / layers)
  double edge_threshold = 10;       // Lowe's principal-curvature ratio r
  double sigma = 1.6;               // Gaussian at octave 0, pixels
  // Upper bounds: past them OpenCV builds pyramids / kernels sized by the value (100000 layers took 20 GB).
  static constexpr int kMaxOctaveLayers = 16;
  static constexpr double kMaxSigmaPx = 16;
  void Check() const;
};

// Feature detector and descriptor (OpenCV features2d). SIFT: float descriptors, L2 distance; the others binary,
// Hamming distance.
enum class StereoDetector { kSift, kOrb, kAkaze, kBrisk };
// "sift", "orb", "akaze", "brisk".
const char* StereoDetectorName(StereoDetector detector);
// Inverse of StereoDetectorName; throws spade::Error naming the accepted values.
StereoDetector ParseStereoDetector(const std::string& name);

// How left and right features are paired (see the top of this file).
enum class StereoMatcher { kBand, kGlobal };
const char* StereoMatcherName(StereoMatcher matcher);  // "band", "global"
StereoMatcher ParseStereoMatcher(const std::string& name);

struct StereoSparseOptions {
  // SIFT by default (SPEC §8): ORB is 5-10x faster with as many points of the same disparity accuracy, but its
  // corners cover less of the image, and the depth completed from them was worse (docs/stereo.md: on Motorcycle
  // the edge-aware completion's MAE 0.209 m from ORB's 1273 points, 0.121 m from SIFT's 1749). ORB + subpixel is
  // the real-time option. The paper's exact setting: matcher kGlobal, sift.max_features 2000, contrast 0.04.
  StereoDetector detector = StereoDetector::kSift;
  // Every SIFT feature (max_features 0): the band matcher's cost grows with the features of a few rows, not with
  // the product of both images' counts, so the cap is no longer needed for speed. Contrast threshold 0.01 (OpenCV's
  // 0.04 / 4): the ratio test, cross-check and band carry the precision, so low-contrast features add points
  // without adding outliers (Motorcycle: 1749 points, 97.2 % within 2 px, vs 903 and 96.1 %), which suits hazy
  // underwater images; the downstream depth improves with them (see above).
  SiftOptions sift{/*max_features=*/0, /*octave_layers=*/3, /*contrast_threshold=*/0.01};
  // ORB / AKAZE / BRISK: keep the strongest N keypoints per image (ORB's nfeatures; 0 = all for AKAZE / BRISK).
  int binary_max_features = 5000;
  // ORB's pyramid (scale factor 1.2). Both views of a rectified pair see the scene at one scale, so 3 levels (a
  // 1.44x range) suffice; against OpenCV's 8, measured on Motorcycle at 968x608: 28 vs 38 ms, 1321 vs 1178 points,
  // 94.9 vs 91.1 % within 2 px of the ground truth.
  int orb_pyramid_levels = 3;
  StereoMatcher matcher = StereoMatcher::kBand;
  double ratio = 0.75;         // Lowe's ratio test (global matcher): best descriptor distance < ratio · second best
  // The band matcher's ratio: its second best comes from the feature's rows only, a far smaller set than the whole
  // image, so the test is stricter (on Motorcycle 0.6 keeps the global matcher's p95 depth error, 0.75 doubles it).
  double band_ratio = 0.6;
  bool cross_check = true;     // keep a match only when it is also the right keypoint's best match
  // Grid bucketing (spread): the points are binned in grid_cell_px × grid_cell_px cells of the left image and at
  // most grid_max_per_cell are kept per cell, the lowest descriptor distances first (0 = off).
  int grid_cell_px = 0;
  int grid_max_per_cell = 4;
  double epipolar_px = 1.0;    // |y_left − y_right| <= this, pixels (rectified rows)
  double min_disparity_px = 0;  // keep d = x_left − x_right > this, pixels (SPEC: d > 0)
  // Sub-pixel disparity: ZNCC of a (2·subpixel_radius+1)² patch along the row for integer shifts around the
  // match, then a 1-D parabola through the best cost and its two neighbours. Off in SPEC's pipeline; binary
  // detectors need it (their keypoints sit near integer pixels, at 1.2^k steps on ORB's coarser levels).
  bool subpixel = false;
  int subpixel_radius = 5;        // patch half-size, pixels
  int subpixel_search_px = 2;     // integer shifts searched on either side of the keypoints' disparity
  double subpixel_min_zncc = 0.7;  // below this the refinement is not trusted and the keypoints' disparity is kept
  // RANSAC on the essential matrix of the rectified rig (cv::findEssentialMat on normalised coordinates).
  bool ransac = false;
  double ransac_confidence = 0.999;  // p
  double ransac_threshold_px = 1.0;  // inlier distance to the epipolar line, pixels
  double min_depth_m = 0.1;   // Z range kept, metres
  double max_depth_m = 12.0;
  int min_matches = 10;       // fewer surviving points: the frame is reported as too few and returns none
  // SIFT on a coarser pyramid level, refined at full resolution (speed; the binary detectors build their own
  // pyramid from the input size in a few ms and ignore this). When an image has more than this many pixels, SIFT
  // features are detected and described on a copy halved k times (area interpolation; the smallest
  // k that brings it to at most this many pixels, sides kept >= 64), the keypoints are mapped to the full image,
  //   x = (x_k + 0.5) / s_x − 0.5,  y = (y_k + 0.5) / s_y − 0.5   (s = level size / full size, per axis),
  // matching runs on those positions with epipolar_px taken at the level's precision (epipolar_px / s_y full
  // pixels), and each match's disparity is then refined at full resolution as with `subpixel` (ZNCC along the
  // row, ±subpixel_search_px around the mapped disparity); a match whose refinement fails (peak on the border
  // of the search, not a maximum, or below subpixel_min_zncc) is dropped rather than kept at the level's
  // precision. SIFT's cost grows with the pixels of its first octave (OpenCV doubles the image for it), so each
  // level is about 3.5x less time and 4x fewer points. 0.5 MP puts FLSea's 968x608 frames on level 1: measured on
  // Motorcycle at that size, 116 ms and 732 points against 408 ms and 2906 at full resolution (the former default:
  // 293 ms, 616 points), and the edge-aware completion's MAE 0.142 m against 0.116 (former: 0.221). 0 = always
  // detect at full resolution (SPEC §8).
  long long sift_detection_max_pixels = 500'000;
  // Working-size limit (pixels of one image; 0 = none). A rectified pair above it is detected and matched on a
  // copy downscaled (area interpolation, aspect kept) to at most this many pixels, with the rig scaled alike
  // (StereoCalibration::ScaledTo); points and disparities are mapped back to the input frame (u / sx, v / sy,
  // d / sx), so Z = f·B/(d + doffs) holds there with the input calibration. SIFT's cost and memory grow with the
  // pixels (tens of seconds and gigabytes at 50 MP), and its precision is not the limit at this size. On the
  // downscaled copy epipolar_px, ransac_threshold_px and the sub-pixel patch are in its pixels; min_disparity_px
  // stays in input pixels. ComputeStereoSparse applies it (the feature tracker works at the input size).
  // 6 MP keeps a full-size Middlebury 2014 pair (2964x1988) at its own resolution.
  long long max_working_pixels = 6'000'000;
  // Throws naming the bad field.
  void Check() const;
};

// How many candidates were left after each step, in order.
struct StereoFilterCounts {
  long long keypoints_left = 0;
  long long keypoints_right = 0;
  long long ratio_test = 0;          // left keypoints whose best right match passed the ratio test
  long long cross_check = 0;         // ... and the cross-check (equal to ratio_test when it is off)
  long long epipolar = 0;            // ... and |Δy| <= epipolar_px (one match per left keypoint position)
  long long positive_disparity = 0;  // ... and d > min_disparity_px (after sub-pixel refinement when on)
  long long ransac = 0;              // ... and RANSAC inliers (equal to positive_disparity when off)
  long long depth_range = 0;         // ... and min_depth_m <= Z <= max_depth_m
  long long grid = 0;                // ... and the grid bucketing: the points returned (= depth_range when off)
  long long subpixel_refined = 0;    // of the epipolar survivors, disparities moved by the refinement
  int detection_level = 0;           // pyramid level the features were detected on (0 = full resolution)
  // "kp 1874/1902, ratio 612, cross 580, epipolar 551, d>0 551, ransac 551, depth 540" (", grid 320" when on;
  // " at level 1" after the keypoints when detected on a coarser level)
  std::string Summary() const;
};

struct StereoTimings {  // wall-clock milliseconds
  double rectify_ms = 0;  // rectification, and the downscale to the working size when above it
  double detect_ms = 0;   // feature detection and description, both images
  double match_ms = 0;    // descriptor matching, ratio test, cross-check
  double filter_ms = 0;   // epipolar, disparity, sub-pixel, RANSAC, depth
  double total_ms = 0;
};

struct StereoSparseResult {
  SparsePoints points;               // left rectified frame, depth in metres; empty when too_few_matches
  std::vector<float> disparity_px;   // d of each point (before adding doffs)
  StereoFilterCounts counts;
  StereoTimings timings;
  // counts.grid < min_matches, or a pair that cannot give depth: the same image twice (identical, or most
  // epipolar matches at zero disparity: 80 %), whose points would all sit at f·B/doffs.
  bool too_few_matches = false;
  // "" or "only 7 matches (< 10): frame skipped", with a hint when the counts show the likely cause: every
  // match had a negative disparity (the images are swapped), or the depths lie beyond max_depth_m and would fit
  // with the baseline divided by 1000 (a baseline given in millimetres). With the band matcher these hints come
  // from a second search over every disparity of the row band (|d| <= image width), run only for such a frame.
  // The same image twice: "the left and right images are identical ..." / "3950 of 4016 epipolar matches have
  // zero disparity ...".
  std::string message;
  // "" or, when the pair was above max_working_pixels, what was done ("stereo: the pair is 2000x3000 (6.0 MP),
  // above the working size 4.0 MP (max_working_pixels): detecting on a 1633x2449 copy ...") for the caller to log.
  std::string notice;
  double working_scale = 1;          // working width / input width (1 = detected at the input size)
};

// Sparse stereo depth of one pair. Both images must have the calibration's size (1 or 3 channels, RGB);
// they are rectified first when the calibration is raw, then downscaled when above options.max_working_pixels
// (the result's points stay in the input's left rectified frame; result.notice says so). Throws spade::Error on
// bad options or images of the wrong or different sizes; too few matches is not an error (see
// StereoSparseResult::too_few_matches).
StereoSparseResult ComputeStereoSparse(const ImageU8& left, const ImageU8& right, const StereoRectifier& rig,
                                       const StereoSparseOptions& options = {});
// Convenience: builds the rectifier for this one pair (prefer the overload above for sequences).
StereoSparseResult ComputeStereoSparse(const ImageU8& left, const ImageU8& right,
                                       const StereoCalibration& calibration, const StereoSparseOptions& options = {});

}  // namespace spade
