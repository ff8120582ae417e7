// Stereo rig calibration and rectification for sparse stereo depth (SPEC §8).
//
// Two ways to describe a rig:
//   * an already rectified pair (Middlebury, most stereo cameras' rectified output): one focal length f (px), the
//     baseline B (m), the left principal point (cx, cy) and doffs = cx_right − cx_left (px, Middlebury's "doffs";
//     0 when both principal points coincide);
//   * a raw OpenCV stereo calibration (stereoCalibrate output): K1, D1, K2, D2, R, T with
//     X_right = R·X_left + T (OpenCV's convention), and the image size; the pair is rectified with
//     cv::stereoRectify + cv::initUndistortRectifyMap (CALIB_ZERO_DISPARITY, so doffs = 0).
//
// Output frame: the LEFT RECTIFIED image. Every sparse point of this module is in the left rectified image's
// pixel frame (core/sparse_points.h: u = column, v = row, corner origin), and its depth is along the left
// rectified camera's optical axis. For an already rectified pair that is simply the left input image.
//
// Depth from disparity d = x_left − x_right (px, rows equal after rectification):
//   Z = f·B / (d + doffs)   (metres).
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "spade/core/image.h"
#include "spade/core/intrinsics.h"

namespace spade {

struct StereoCalibration {
  ImageSize size;  // size of both input images, pixels

  // true: the input pair is already rectified and only the fields below `Rectified pair` are used.
  bool rectified = true;

  // Rectified pair (also the result of rectifying a raw calibration, see StereoRectifier).
  double focal_px = 0;    // f, pixels (fx = fy after rectification)
  double baseline_m = 0;  // B, metres (> 0)
  double cx = 0;          // left principal point, pixels, OpenCV centre convention (pixel centres at integers)
  double cy = 0;
  double doffs_px = 0;    // cx_right − cx_left, pixels

  // Raw calibration (rectified == false), OpenCV conventions, row-major 3x3 matrices.
  std::array<double, 9> k_left{};      // K1 = [fx 0 cx; 0 fy cy; 0 0 1], pixels
  std::vector<double> d_left;          // D1, OpenCV distortion (k1, k2, p1, p2[, k3, ...]); empty = none
  std::array<double, 9> k_right{};     // K2
  std::vector<double> d_right;         // D2
  std::array<double, 9> right_from_left_rotation{1, 0, 0, 0, 1, 0, 0, 0, 1};  // R: X_right = R·X_left + T
  std::array<double, 3> right_from_left_translation_m{};                      // T, metres
  double rectify_alpha = 0;  // cv::stereoRectify alpha: 0 = only valid pixels, 1 = keep all, -1 = OpenCV default

  // A rectified pair. cx, cy default to the image centre ((W − 1)/2, (H − 1)/2) when negative.
  static StereoCalibration FromRectified(ImageSize size, double focal_px, double baseline_m, double cx = -1,
                                         double cy = -1, double doffs_px = 0);

  // Throws spade::Error naming the bad field (size, focal_px, baseline_m, cx, cy, doffs_px; for a raw calibration
  // K1/K2 not [fx 0 cx; 0 fy cy; 0 0 1] with fx, fy > 0, D1/D2 not 0/4/5/8/12/14 finite values, R not a rotation,
  // T zero or not finite, rectify_alpha outside [-1, 1]).
  void Check() const;
  // The left rectified camera as Intrinsics (fx = fy = focal_px, no distortion, size).
  Intrinsics LeftIntrinsics() const;
  // The same rectified rig for images resized to `target` (f and B·f scale with the width; rows with the
  // height): f' = f·sx, cx' = (cx + 0.5)·sx − 0.5, cy' = (cy + 0.5)·sy − 0.5, doffs' = doffs·sx. Requires rectified.
  StereoCalibration ScaledTo(ImageSize target) const;
  // "rectified 741x500 f 994.978 px B 0.193 m c (311.193, 254.877) doffs 31.086 px" or "raw ...".
  std::string Summary() const;
};

struct StereoCalibrationReadOptions {
  double translation_unit_m = 1.0;  // metres per unit of T (0.001 when the calibration was done in mm)
  double rectify_alpha = 0;         // copied to StereoCalibration::rectify_alpha
  void Check() const;
};

// Reads a stereo calibration. Formats:
//   .yaml/.yml/.xml (io/intrinsics_io.h's ReadCalibrationFields): a raw calibration with K1 (or M1), D1, K2 (or M2), D2, R, T and the image
//     size as image_width + image_height, width + height, or image_size / size = [width, height]; or a rectified
//     pair with focal (or f), baseline (metres), optional cx, cy, doffs, and the size.
//   .txt: Middlebury calib.txt (cam0=[f 0 cx; 0 f cy; 0 0 1], cam1=[...], doffs, baseline in mm, width, height).
// Throws spade::Error naming the file and the field when the file is missing, unreadable or a field is absent
// or bad (the result passes Check()).
StereoCalibration ReadStereoCalibration(const std::string& path, const StereoCalibrationReadOptions& options = {});

// Rectifies pairs of one rig. For a rectified calibration it is the identity (no maps, no copies of the maths);
// for a raw one it computes the maps once (cv::stereoRectify + cv::initUndistortRectifyMap, bilinear remap).
class StereoRectifier {
 public:
  explicit StereoRectifier(const StereoCalibration& calibration);
  ~StereoRectifier();
  StereoRectifier(StereoRectifier&&) noexcept;
  StereoRectifier& operator=(StereoRectifier&&) noexcept;

  // The rectified rig (rectified == true): f, B, cx, cy, doffs of the output frame.
  const StereoCalibration& rectified() const { return rectified_; }
  bool needs_remap() const { return maps_ != nullptr; }
  // Rectified copies of the pair (the inputs themselves when no remap is needed). Throws when an image's size
  // differs from the calibration's.
  void Rectify(const ImageU8& left, const ImageU8& right, ImageU8* left_out, ImageU8* right_out) const;

  struct Maps;  // OpenCV maps (opencv_internal.h); null when no remap is needed
  const Maps* maps() const { return maps_.get(); }

 private:
  StereoCalibration rectified_;
  std::unique_ptr<Maps> maps_;
};

}  // namespace spade
