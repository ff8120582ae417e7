// The Middlebury 2014 "Motorcycle" stereo pair that python3-skimage ships (skimage.data.stereo_motorcycle):
// rectified left/right PNGs (741x500, 4x down-sampled) and the left ground-truth disparity (.npz, float32 px,
// non-finite = unknown). Used by the stereo tests and `spade demo` as a real scene with dense ground truth.
//
// Ground-truth depth from disparity (Middlebury's convention, doffs = cx_right − cx_left):
//   Z = B·f / (d + doffs)   (metres; non-finite or d + doffs <= 0 → no ground truth).
#pragma once

#include <string>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/stereo/stereo_calibration.h"

namespace spade {

// Calibration of skimage's 4x down-sampled Motorcycle pair (its docstring; Middlebury calib.txt / 4).
struct MotorcycleCalibration {
  double focal_px = 994.978;    // f, pixels
  double baseline_m = 0.193001;  // B, metres (193.001 mm)
  double cx = 311.193;          // left principal point, pixels
  double cy = 254.877;
  double doffs_px = 31.086;     // cx_right − cx_left, pixels
};

// Where Debian's python3-skimage installs its data files.
inline const char* kSkimageDataDir = "/usr/lib/python3/dist-packages/skimage/data";

struct MiddleburyPair {
  ImageU8 left;                      // RGB, rectified
  ImageU8 right;                     // RGB, rectified
  StereoCalibration calibration;     // rectified rig of the pair
  std::vector<float> disparity_px;   // left ground-truth disparity, row-major, NaN/inf = unknown
  DepthMap gt_depth;                 // Z = B·f/(d + doffs), metres; invalid where the disparity is unknown
};

// Depth from disparity, Z = B·f/(d + doffs) (metres); pixels with a non-finite disparity or d + doffs <= 0 are
// invalid. Throws when disparity_px.size() != size.NumPixels().
DepthMap DisparityToDepth(const std::vector<float>& disparity_px, ImageSize size, double focal_px,
                          double baseline_m, double doffs_px);

// The skimage Motorcycle pair from `data_dir` (motorcycle_left.png, motorcycle_right.png, motorcycle_disp.npz).
// Throws naming the missing file and the fix ("install python3-skimage") when a file is absent.
MiddleburyPair ReadSkimageMotorcycle(const std::string& data_dir = kSkimageDataDir,
                                     const MotorcycleCalibration& calibration = {});

}  // namespace spade
