#include "spade/stereo/stereo_calibration.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <sstream>

#include "spade/geometry/rotation.h"
#include "spade/io/intrinsics_io.h"
#include "spade/stereo/opencv_internal.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

bool Finite(double x) { return std::isfinite(x); }

void CheckCameraMatrix(const std::array<double, 9>& k, const char* name) {
  for (double x : k) SPADE_CHECK(Finite(x), "stereo calibration: ", name, " has a non-finite entry");
  SPADE_CHECK(k[0] > 0 && k[4] > 0, "stereo calibration: ", name, " must have fx, fy > 0, got fx ", k[0], " fy ",
              k[4]);
  SPADE_CHECK(k[1] == 0 && k[3] == 0 && k[6] == 0 && k[7] == 0 && k[8] == 1, "stereo calibration: ", name,
              " must be [fx 0 cx; 0 fy cy; 0 0 1]");
}

void CheckDistortion(const std::vector<double>& d, const char* name) {
  const size_t n = d.size();
  SPADE_CHECK(n == 0 || n == 4 || n == 5 || n == 8 || n == 12 || n == 14, "stereo calibration: ", name,
              " must have 0, 4, 5, 8, 12 or 14 coefficients, got ", n);
  for (double x : d) SPADE_CHECK(Finite(x), "stereo calibration: ", name, " has a non-finite coefficient");
}

cv::Mat ToMat3x3(const std::array<double, 9>& a) { return cv::Mat(3, 3, CV_64F, const_cast<double*>(a.data())).clone(); }

using Fields = std::map<std::string, CalibrationField>;

std::array<double, 9> To3x3(const CalibrationField& m, const std::string& file, const std::string& key) {
  SPADE_CHECK(m.rows == 3 && m.cols == 3, file, ": ", key, " must be a 3x3 matrix, got ", m.rows, "x", m.cols);
  std::array<double, 9> out{};
  std::copy(m.values.begin(), m.values.end(), out.begin());
  return out;
}

// The first of `keys` with values, or nullptr.
const CalibrationField* FindMatrix(const Fields& fields, std::initializer_list<const char*> keys, std::string* used) {
  for (const char* k : keys) {
    auto it = fields.find(k);
    if (it != fields.end() && !it->second.values.empty()) {
      *used = k;
      return &it->second;
    }
  }
  return nullptr;
}

bool ReadNumber(const Fields& fields, std::initializer_list<const char*> keys, double* out) {
  for (const char* k : keys) {
    auto it = fields.find(k);
    if (it != fields.end() && it->second.scalar) {
      *out = it->second.values[0];
      return true;
    }
  }
  return false;
}

ImageSize ReadSize(const Fields& fields, const std::string& path) {
  double w = 0, h = 0;
  if (ReadNumber(fields, {"image_width", "width"}, &w) && ReadNumber(fields, {"image_height", "height"}, &h))
    return {static_cast<int>(h), static_cast<int>(w)};
  for (const char* k : {"image_size", "size", "imageSize"}) {
    auto it = fields.find(k);
    if (it != fields.end() && !it->second.scalar && it->second.values.size() == 2)
      return {static_cast<int>(it->second.values[1]), static_cast<int>(it->second.values[0])};
  }
  SPADE_THROW(path, ": missing the image size (image_width + image_height, width + height, or image_size: [w, h])");
}

StereoCalibration ReadCalibrationFile(const std::string& path, const StereoCalibrationReadOptions& options) {
  const Fields fields = ReadCalibrationFields(path);
  StereoCalibration c;
  c.size = ReadSize(fields, path);
  c.rectify_alpha = options.rectify_alpha;
  double f = 0;
  if (ReadNumber(fields, {"focal", "f", "focal_px"}, &f)) {
    double b = 0;
    SPADE_CHECK(ReadNumber(fields, {"baseline", "baseline_m"}, &b), path,
                ": a rectified calibration needs `baseline` (m)");
    double cx = -1, cy = -1, doffs = 0;
    ReadNumber(fields, {"cx"}, &cx);
    ReadNumber(fields, {"cy"}, &cy);
    ReadNumber(fields, {"doffs", "doffs_px"}, &doffs);
    c = StereoCalibration::FromRectified(c.size, f, b, cx, cy, doffs);
  } else {
    std::string used;
    const CalibrationField* k1 = FindMatrix(fields, {"K1", "M1", "camera_matrix_left"}, &used);
    SPADE_CHECK(k1, path, ": missing K1 (or M1), or `focal` for a rectified pair");
    c.k_left = To3x3(*k1, path, used);
    const CalibrationField* k2 = FindMatrix(fields, {"K2", "M2", "camera_matrix_right"}, &used);
    SPADE_CHECK(k2, path, ": missing K2 (or M2)");
    c.k_right = To3x3(*k2, path, used);
    if (const CalibrationField* d1 = FindMatrix(fields, {"D1", "distortion_left"}, &used)) c.d_left = d1->values;
    if (const CalibrationField* d2 = FindMatrix(fields, {"D2", "distortion_right"}, &used)) c.d_right = d2->values;
    const CalibrationField* r = FindMatrix(fields, {"R"}, &used);
    SPADE_CHECK(r, path, ": missing R (rotation, X_right = R·X_left + T)");
    if (r->values.size() == 3) {  // a rotation vector (cv::Rodrigues form)
      c.right_from_left_rotation = RotationFromVector({r->values[0], r->values[1], r->values[2]});
    } else {
      c.right_from_left_rotation = To3x3(*r, path, "R");
    }
    const CalibrationField* t = FindMatrix(fields, {"T"}, &used);
    const size_t nt = t ? t->values.size() : 0;
    SPADE_CHECK(nt == 3, path, ": T must have 3 values, got ", nt);
    for (int i = 0; i < 3; ++i) c.right_from_left_translation_m[i] = t->values[i] * options.translation_unit_m;
    c.rectified = false;
  }
  try {
    c.Check();
  } catch (const Error& e) {
    SPADE_THROW(path, ": ", e.what());
  }
  return c;
}

// Middlebury 2014 calib.txt (io/intrinsics_io.h's parser): a rectified pair, baseline in mm.
StereoCalibration ReadMiddlebury(const std::string& path) {
  const MiddleburyCalibration m = ReadMiddleburyCalibration(path);
  StereoCalibration c = StereoCalibration::FromRectified(m.size, m.cam0[0], m.baseline_mm * 1e-3, m.cam0[2],
                                                         m.cam0[5], m.doffs_px);
  try {
    c.Check();
  } catch (const Error& e) {
    SPADE_THROW(path, ": ", e.what());
  }
  return c;
}

}  // namespace

StereoCalibration StereoCalibration::FromRectified(ImageSize size, double focal_px, double baseline_m, double cx,
                                                   double cy, double doffs_px) {
  StereoCalibration c;
  c.size = size;
  c.rectified = true;
  c.focal_px = focal_px;
  c.baseline_m = baseline_m;
  c.cx = cx < 0 ? (size.width - 1) * 0.5 : cx;
  c.cy = cy < 0 ? (size.height - 1) * 0.5 : cy;
  c.doffs_px = doffs_px;
  return c;
}

void StereoCalibration::Check() const {
  SPADE_CHECK(!size.Empty(), "stereo calibration: size must be positive, got ", size.ToString());
  SPADE_CHECK(Finite(rectify_alpha) && rectify_alpha >= -1 && rectify_alpha <= 1,
              "stereo calibration: rectify_alpha must be in [-1, 1], got ", rectify_alpha);
  if (rectified) {
    SPADE_CHECK(Finite(focal_px) && focal_px > 0, "stereo calibration: focal_px must be > 0 pixels, got ", focal_px);
    SPADE_CHECK(Finite(baseline_m) && baseline_m > 0, "stereo calibration: baseline_m must be > 0 metres, got ",
                baseline_m);
    SPADE_CHECK(Finite(cx), "stereo calibration: cx is not finite");
    SPADE_CHECK(Finite(cy), "stereo calibration: cy is not finite");
    SPADE_CHECK(Finite(doffs_px), "stereo calibration: doffs_px is not finite");
    return;
  }
  CheckCameraMatrix(k_left, "K1 (k_left)");
  CheckCameraMatrix(k_right, "K2 (k_right)");
  CheckDistortion(d_left, "D1 (d_left)");
  CheckDistortion(d_right, "D2 (d_right)");
  for (double x : right_from_left_rotation) SPADE_CHECK(Finite(x), "stereo calibration: R has a non-finite entry");
  const RotationDeviation rd = MeasureRotation(right_from_left_rotation);
  SPADE_CHECK(rd.orthonormality < 1e-3 && rd.determinant > 0, "stereo calibration: R is not a rotation (|RᵀR − I| = ",
              rd.orthonormality, ", det ", rd.determinant, ")");
  const auto& t = right_from_left_translation_m;
  SPADE_CHECK(Finite(t[0]) && Finite(t[1]) && Finite(t[2]), "stereo calibration: T is not finite");
  SPADE_CHECK(std::hypot(t[0], t[1], t[2]) > 0, "stereo calibration: T (baseline) is zero");
}

Intrinsics StereoCalibration::LeftIntrinsics() const {
  SPADE_CHECK(rectified, "stereo calibration: LeftIntrinsics needs the rectified rig (use StereoRectifier)");
  Intrinsics k;
  k.fx = k.fy = focal_px;
  k.cx = cx;
  k.cy = cy;
  k.size = size;
  return k;
}

StereoCalibration StereoCalibration::ScaledTo(ImageSize target) const {
  SPADE_CHECK(rectified, "stereo calibration: ScaledTo needs a rectified rig");
  SPADE_CHECK(!target.Empty(), "stereo calibration: target size ", target.ToString(), " is empty");
  const double sx = static_cast<double>(target.width) / size.width;
  const double sy = static_cast<double>(target.height) / size.height;
  StereoCalibration out = *this;
  out.size = target;
  out.focal_px = focal_px * sx;
  out.cx = (cx + 0.5) * sx - 0.5;
  out.cy = (cy + 0.5) * sy - 0.5;
  out.doffs_px = doffs_px * sx;
  return out;
}

std::string StereoCalibration::Summary() const {
  std::ostringstream s;
  if (rectified) {
    s << "rectified " << size.ToString() << " f " << focal_px << " px B " << baseline_m << " m c (" << cx << ", "
      << cy << ") doffs " << doffs_px << " px";
  } else {
    const auto& t = right_from_left_translation_m;
    s << "raw " << size.ToString() << " fx1 " << k_left[0] << " fx2 " << k_right[0] << " px |T| "
      << std::hypot(t[0], t[1], t[2]) << " m";
  }
  return s.str();
}

void StereoCalibrationReadOptions::Check() const {
  SPADE_CHECK(std::isfinite(translation_unit_m) && translation_unit_m > 0,
              "stereo calibration read options: translation_unit_m must be > 0, got ", translation_unit_m);
  SPADE_CHECK(std::isfinite(rectify_alpha) && rectify_alpha >= -1 && rectify_alpha <= 1,
              "stereo calibration read options: rectify_alpha must be in [-1, 1], got ", rectify_alpha);
}

StereoCalibration ReadStereoCalibration(const std::string& path, const StereoCalibrationReadOptions& options) {
  options.Check();
  SPADE_CHECK(FileExists(path), path, ": stereo calibration file not found");
  const std::string ext = FileExtension(path);
  if (ext == ".txt") return ReadMiddlebury(path);
  SPADE_CHECK(ext == ".yaml" || ext == ".yml" || ext == ".xml", path,
              ": unknown stereo calibration format (expected .yaml, .yml, .xml or Middlebury .txt)");
  return ReadCalibrationFile(path, options);
}

StereoRectifier::StereoRectifier(const StereoCalibration& calibration) {
  calibration.Check();
  if (calibration.rectified) {
    rectified_ = calibration;
    return;
  }
  const cv::Size size(calibration.size.width, calibration.size.height);
  cv::Mat k1 = ToMat3x3(calibration.k_left), k2 = ToMat3x3(calibration.k_right);
  cv::Mat d1(calibration.d_left, true), d2(calibration.d_right, true);
  cv::Mat r = ToMat3x3(calibration.right_from_left_rotation);
  cv::Mat t(3, 1, CV_64F);
  for (int i = 0; i < 3; ++i) t.at<double>(i) = calibration.right_from_left_translation_m[i];
  cv::Mat r1, r2, p1, p2, q;
  cv::stereoRectify(k1, d1, k2, d2, size, r, t, r1, r2, p1, p2, q, cv::CALIB_ZERO_DISPARITY,
                    calibration.rectify_alpha, size);
  const double f = p1.at<double>(0, 0);
  // Horizontal rig: P2 = [f 0 cx2 −f·B; 0 f cy 0; 0 0 1 0]. A vertical rig puts the baseline in P2(1, 3).
  SPADE_CHECK(std::abs(p2.at<double>(1, 3)) <= 1e-6 * std::abs(p2.at<double>(0, 3)),
              "stereo calibration: vertical stereo rigs are not supported (T is mostly along y)");
  const double baseline = -p2.at<double>(0, 3) / p2.at<double>(0, 0);
  SPADE_CHECK(baseline > 0, "stereo calibration: T puts the right camera to the left of the left camera (Tx = ",
              calibration.right_from_left_translation_m[0], " m); swap the images");
  rectified_ = StereoCalibration::FromRectified(calibration.size, f, baseline, p1.at<double>(0, 2),
                                                p1.at<double>(1, 2), p2.at<double>(0, 2) - p1.at<double>(0, 2));
  maps_ = std::make_unique<Maps>();
  cv::initUndistortRectifyMap(k1, d1, r1, p1, size, CV_32FC1, maps_->left_x, maps_->left_y);
  cv::initUndistortRectifyMap(k2, d2, r2, p2, size, CV_32FC1, maps_->right_x, maps_->right_y);
}

StereoRectifier::~StereoRectifier() = default;
StereoRectifier::StereoRectifier(StereoRectifier&&) noexcept = default;
StereoRectifier& StereoRectifier::operator=(StereoRectifier&&) noexcept = default;

void StereoRectifier::Rectify(const ImageU8& left, const ImageU8& right, ImageU8* left_out, ImageU8* right_out) const {
  SPADE_CHECK(left.size == rectified_.size, "stereo rectify: left image is ", left.size.ToString(),
              ", the calibration is for ", rectified_.size.ToString());
  SPADE_CHECK(right.size == rectified_.size, "stereo rectify: right image is ", right.size.ToString(),
              ", the calibration is for ", rectified_.size.ToString());
  if (!maps_) {
    *left_out = left;
    *right_out = right;
    return;
  }
  cv::Mat l, r;
  cv::remap(stereo_internal::MatView(left), l, maps_->left_x, maps_->left_y, cv::INTER_LINEAR);
  cv::remap(stereo_internal::MatView(right), r, maps_->right_x, maps_->right_y, cv::INTER_LINEAR);
  *left_out = stereo_internal::FromMat(l);
  *right_out = stereo_internal::FromMat(r);
}

namespace stereo_internal {

cv::Mat MatView(const ImageU8& image) {
  SPADE_CHECK(!image.Empty(), "stereo: empty image");
  SPADE_CHECK(image.channels == 1 || image.channels == 3, "stereo: images must have 1 or 3 channels, got ",
              image.channels);
  return cv::Mat(image.size.height, image.size.width, image.channels == 1 ? CV_8UC1 : CV_8UC3,
                 const_cast<std::uint8_t*>(image.data.data()));
}

cv::Mat ToGrey(const ImageU8& image) {
  cv::Mat view = MatView(image);
  if (image.channels == 1) return view.clone();
  cv::Mat grey;
  cv::cvtColor(view, grey, cv::COLOR_RGB2GRAY);
  return grey;
}

ImageU8 FromMat(const cv::Mat& mat) {
  SPADE_CHECK(mat.type() == CV_8UC1 || mat.type() == CV_8UC3, "stereo: expected an 8-bit 1- or 3-channel Mat");
  ImageU8 out(ImageSize{mat.rows, mat.cols}, mat.channels());
  const size_t row_bytes = static_cast<size_t>(mat.cols) * mat.channels();
  for (int r = 0; r < mat.rows; ++r) std::copy(mat.ptr<std::uint8_t>(r), mat.ptr<std::uint8_t>(r) + row_bytes,
                                               out.data.data() + r * row_bytes);
  return out;
}

void RectifyGrey(const StereoRectifier& rectifier, const cv::Mat& left, const cv::Mat& right, cv::Mat* left_out,
                 cv::Mat* right_out) {
  const StereoRectifier::Maps* maps = rectifier.maps();
  if (!maps) {
    *left_out = left;
    *right_out = right;
    return;
  }
  cv::remap(left, *left_out, maps->left_x, maps->left_y, cv::INTER_LINEAR);
  cv::remap(right, *right_out, maps->right_x, maps->right_y, cv::INTER_LINEAR);
}

}  // namespace stereo_internal
}  // namespace spade
