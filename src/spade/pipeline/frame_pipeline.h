// One frame from files to files: the job `spade infer` runs per frame.
//
//   read image → read sparse points (in their declared frame) → DepthEstimator::Estimate → write metric depth
//   (+ optional network-size map, colour view, point cloud), every output written atomically.
#pragma once

#include <string>
#include <vector>

#include "spade/core/image.h"
#include "spade/core/intrinsics.h"
#include "spade/core/sparse_points.h"
#include "spade/io/sparse_io.h"
#include "spade/pipeline/depth_estimator.h"

namespace spade {

// Inputs and outputs of one frame.
struct FrameJob {
  std::string image_path;      // RGB image (PNG, JPEG, TIFF)
  std::string sparse_path;     // sparse points: CSV/TXT `row,column,depth` or a sparse depth image
  ImageSize sparse_frame;      // frame of the text point coordinates (e.g. 240x320 for FLSea); 0x0 (the default
                               // of every command) = the image's size. Not for sparse depth images (own frame).
  SparseReadOptions sparse_read;  // unit conventions of the sparse file (and sparse_read.image.max_pixels)
  ImageReadOptions image_read;    // size limit of the RGB image (--max-image-pixels), checked before decoding
  std::string depth_out;       // metric depth at the image resolution: .npy / .tif(f) float32 m / .png uint16
  DepthEncoding png_encoding = DepthEncoding::kMillimetresU16;  // unit of a .png depth output: mm or kitti (m x 256)
  std::string network_out;     // optional .npy: metric depth at the network size (336x448), metres
  std::string color_out;       // optional colour view PNG (turbo, fixed range, colour bar in metres)
  std::string confidence_out;  // optional σ per pixel (DepthEstimate::sigma): .npy / .tif(f) float32 metres, at the
                               // depth's size, plus its colour view <stem>_color.png (ConfidenceColorPath)
  std::string ply_out;         // optional PLY point cloud (needs intrinsics_path)
  std::string intrinsics_path; // camera intrinsics for the PLY (OpenCV YAML/XML, ROS camera_info, K.txt)
  double color_min_m = 0.0;    // colour range, metres: both 0 = the 2..98 % percentiles of the frame, else
  double color_max_m = 0.0;    //   0 <= min < max (finite)

  // Throws naming the bad option or path: Check covers everything, CheckOptions what does not depend on the
  // frame's paths (for a list of frames, checked once).
  void Check() const;
  void CheckOptions() const;
  // The outputs' formats by extension (--out, --color, --net-out, --confidence, --ply), those that are given.
  void CheckOutputFormats() const;
  // No two outputs on one file (ConfidenceColorPath included), and no output on an input (same file through
  // another spelling or a symbolic link too).
  void CheckDistinctPaths() const;
};

// The colour view written beside a confidence file: "sigma.tiff" → "sigma_color.png".
std::string ConfidenceColorPath(const std::string& confidence_out);

// Something about the frame's inputs that is probably wrong but did not stop it.
struct FrameWarning {
  std::string kind;     // "sparse-frame" (coordinates that do not fit the frame), "sparse-range" (units),
                        // "intrinsics" (a stretched calibration, distortion not applied)
  std::string message;  // names the sparse file, what was seen and the likely fix
};

// One output file and what it holds: "uint16, millimetres", "float32, metres", ...
struct WrittenOutput {
  std::string path;
  std::string contents;
};

struct FrameResult {
  DepthEstimate estimate;
  SparseReadReport sparse_report;
  SparseRejections sparse_rejections;
  std::vector<FrameWarning> warnings;
  std::vector<WrittenOutput> written;  // in the order written
};

// A frame's inputs, read and checked.
struct FrameInputs {
  ImageU8 rgb;
  SparsePoints sparse;
  SparseReadReport sparse_report;
  SparseRejections sparse_rejections;
  Intrinsics intrinsics;  // when job.ply_out is set
  std::vector<FrameWarning> warnings;
};

// Reads the image, the sparse points and the intrinsics of `job`. Throws, naming the sparse file, when no sparse
// depth lies inside the alignment's valid range (GlobalAlignmentOptions: e.g. a CSV in millimetres); sparse
// coordinates that do not fit the frame and depths mostly out of range become warnings.
FrameInputs ReadFrameInputs(const FrameJob& job);

// Reads (ReadFrameInputs), estimates and writes one frame; nothing is written when reading or estimating fails.
FrameResult ProcessFrame(const FrameJob& job, DepthEstimator& estimator);
// The same with inputs read beforehand (e.g. checked before the weights are loaded).
FrameResult ProcessFrame(const FrameJob& job, DepthEstimator& estimator, FrameInputs inputs);

// "uint16, millimetres" / "uint16, metres x 256" for a .png, "float32, metres" otherwise: what WriteDepth stores
// for `path` with ProcessFrame's encoding rule.
std::string DepthOutputContents(const std::string& path, DepthEncoding png_encoding);

}  // namespace spade
