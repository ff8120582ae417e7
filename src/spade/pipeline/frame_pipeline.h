// One frame from files to files: the job `spade infer` runs per frame.
//
//   read image → read sparse points (in their declared frame) → DepthEstimator::Estimate → write metric depth
//   (+ optional network-size map, colour view, point cloud), every output written atomically.
#pragma once

#include <string>

#include "spade/core/image.h"
#include "spade/core/sparse_points.h"
#include "spade/io/sparse_io.h"
#include "spade/pipeline/depth_estimator.h"

namespace spade {

// Inputs and outputs of one frame.
struct FrameJob {
  std::string image_path;      // RGB image (PNG, JPEG, TIFF)
  std::string sparse_path;     // sparse points: CSV/TXT `row,column,depth` or a sparse depth image
  ImageSize sparse_frame;      // frame of the text point coordinates (e.g. 240x320 for FLSea); 0x0 = the image's
  SparseReadOptions sparse_read;  // unit conventions of the sparse file
  std::string depth_out;       // metric depth at the image resolution: .npy / .tif(f) float32 m / .png uint16
  DepthEncoding png_encoding = DepthEncoding::kMillimetresU16;  // unit of a .png depth output: mm or kitti (m x 256)
  std::string network_out;     // optional .npy: metric depth at the network size (336x448), metres
  std::string color_out;       // optional colour view PNG (turbo, fixed range, colour bar in metres)
  std::string ply_out;         // optional PLY point cloud (needs intrinsics_path)
  std::string intrinsics_path; // camera intrinsics for the PLY (OpenCV YAML/XML, ROS camera_info, K.txt)
  double color_min_m = 0.0;    // colour range, metres; max <= min = the 2..98 % percentiles of the frame
  double color_max_m = 0.0;

  void Check() const;
};

struct FrameResult {
  DepthEstimate estimate;
  SparseReadReport sparse_report;
  SparseRejections sparse_rejections;
  std::vector<std::string> written;  // output paths, in the order written
};

FrameResult ProcessFrame(const FrameJob& job, DepthEstimator& estimator);

}  // namespace spade
