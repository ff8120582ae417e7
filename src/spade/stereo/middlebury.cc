#include "spade/stereo/middlebury.h"

#include <cmath>

#include "spade/io/image_io.h"
#include "spade/io/npz.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"

namespace spade {

DepthMap DisparityToDepth(const std::vector<float>& disparity_px, ImageSize size, double focal_px,
                          double baseline_m, double doffs_px) {
  SPADE_CHECK(static_cast<long long>(disparity_px.size()) == size.NumPixels(), "DisparityToDepth: ",
              disparity_px.size(), " disparities for a ", size.ToString(), " image");
  DepthMap depth(size);
  for (int r = 0; r < size.height; ++r)
    for (int c = 0; c < size.width; ++c) {
      const double d = disparity_px[static_cast<size_t>(r) * size.width + c];
      if (!std::isfinite(d) || d + doffs_px <= 0) continue;
      depth.Set(r, c, static_cast<float>(baseline_m * focal_px / (d + doffs_px)));
    }
  return depth;
}

MiddleburyPair ReadSkimageMotorcycle(const std::string& data_dir, const MotorcycleCalibration& cal) {
  const std::string left = data_dir + "/motorcycle_left.png", right = data_dir + "/motorcycle_right.png",
                    disp = data_dir + "/motorcycle_disp.npz";
  for (const std::string& f : {left, right, disp})
    SPADE_CHECK(FileExists(f), f, ": missing; the Middlebury Motorcycle pair comes with python3-skimage "
                                   "(apt-get install python3-skimage, or bash scripts/setup.sh)");
  MiddleburyPair p;
  p.left = ReadRgbImage(left);
  p.right = ReadRgbImage(right);
  SPADE_CHECK(p.left.size == p.right.size, right, ": size ", p.right.size.ToString(), " differs from the left ",
              p.left.size.ToString());
  const NpyArray a = ReadNpzArray(disp);
  SPADE_CHECK(a.shape.size() == 2 && a.shape[0] == p.left.size.height && a.shape[1] == p.left.size.width, disp,
              ": disparity shape does not match the ", p.left.size.ToString(), " images");
  p.disparity_px = a.ToFloat32();
  p.calibration =
      StereoCalibration::FromRectified(p.left.size, cal.focal_px, cal.baseline_m, cal.cx, cal.cy, cal.doffs_px);
  p.gt_depth = DisparityToDepth(p.disparity_px, p.left.size, cal.focal_px, cal.baseline_m, cal.doffs_px);
  return p;
}

}  // namespace spade
