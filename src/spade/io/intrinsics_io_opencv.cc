// OpenCV FileStorage XML intrinsics (YAML goes through yaml-cpp in intrinsics_io.cc).
#include <opencv2/core.hpp>

#include "spade/core/intrinsics.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade::internal {

Intrinsics ReadIntrinsicsOpenCvXml(const std::string& path) {
  SPADE_CHECK(!Trim(ReadFileToString(path)).empty(), path, ": empty file, no intrinsics");
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_XML);
  } catch (const cv::Exception& e) {
    SPADE_THROW(path, ": malformed XML (", e.what(), ")");
  }
  SPADE_CHECK(fs.isOpened(), path, ": cannot parse as OpenCV FileStorage XML");
  Intrinsics k;
  cv::Mat K, D;
  std::string field = "camera_matrix";
  try {
    fs["camera_matrix"] >> K;
    if (K.empty()) { field = "K"; fs["K"] >> K; }
    SPADE_CHECK(!K.empty(), path, ": no camera_matrix or K field");
    SPADE_CHECK(K.total() == 9, path, ": field '", field, "' must be 3x3, got ", K.rows, "x", K.cols);
    K.convertTo(K, CV_64F);
    K = K.reshape(1, 1);
    const double* m = K.ptr<double>();
    SPADE_CHECK(m[1] == 0 && m[3] == 0 && m[6] == 0 && m[7] == 0 && m[8] == 1, path, ": field '", field,
                "' must be [fx 0 cx; 0 fy cy; 0 0 1]");
    k.fx = m[0];
    k.cx = m[2];
    k.fy = m[4];
    k.cy = m[5];
    field = "distortion_coefficients";
    fs["distortion_coefficients"] >> D;
    if (D.empty()) { field = "D"; fs["D"] >> D; }
    if (!D.empty()) {
      D.convertTo(D, CV_64F);
      D = D.reshape(1, 1);
      k.distortion.assign(D.ptr<double>(), D.ptr<double>() + D.total());
    }
    field = "image_width";
    int w = 0, h = 0;
    if (!fs["image_width"].empty()) fs["image_width"] >> w;
    if (!fs["image_height"].empty()) fs["image_height"] >> h;
    k.size = {h, w};
  } catch (const cv::Exception& e) {
    SPADE_THROW(path, ": field '", field, "' is malformed (", e.what(), ")");
  }
  return k;
}

}  // namespace spade::internal
