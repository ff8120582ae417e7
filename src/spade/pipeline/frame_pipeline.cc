#include "spade/pipeline/frame_pipeline.h"

#include "spade/io/colorize.h"
#include "spade/io/depth_io.h"
#include "spade/io/image_io.h"
#include "spade/io/intrinsics_io.h"
#include "spade/io/ply.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {

void FrameJob::Check() const {
  SPADE_CHECK(!image_path.empty(), "no input image given (--image)");
  SPADE_CHECK(!sparse_path.empty(), "no sparse points given (--sparse)");
  SPADE_CHECK(!depth_out.empty(), "no output path given (--out)");
  SPADE_CHECK(ply_out.empty() || !intrinsics_path.empty(), "--ply needs --intrinsics (fx, fy, cx, cy)");
  SPADE_CHECK(network_out.empty() || FileExtension(network_out) == ".npy", network_out,
              ": the network-size output is written as .npy");
  SPADE_CHECK(png_encoding == DepthEncoding::kMillimetresU16 || png_encoding == DepthEncoding::kKittiU16,
              "FrameJob.png_encoding must be mm or kitti");
  sparse_read.Check();
}

FrameResult ProcessFrame(const FrameJob& job, DepthEstimator& estimator) {
  job.Check();
  FrameResult result;

  // 1. Read the image and the sparse points (in the frame they are expressed in).
  const ImageU8 rgb = ReadRgbImage(job.image_path);
  const ImageSize frame = job.sparse_frame.Empty() ? rgb.size : job.sparse_frame;
  const SparsePoints sparse =
      ReadSparsePoints(job.sparse_path, frame, job.sparse_read, &result.sparse_rejections, &result.sparse_report);
  const Intrinsics intrinsics = job.ply_out.empty() ? Intrinsics() : ReadIntrinsics(job.intrinsics_path);

  // 2. Metric depth.
  result.estimate = estimator.Estimate(rgb, sparse);
  const DepthEstimate& estimate = result.estimate;

  // 3. Write the outputs.
  WriteDepth(job.depth_out, estimate.depth,
             FileExtension(job.depth_out) == ".png" ? job.png_encoding : DepthEncoding::kAuto);
  result.written.push_back(job.depth_out);
  if (!job.network_out.empty()) {
    WriteDepth(job.network_out, InverseToDepth(estimate.network_inverse));
    result.written.push_back(job.network_out);
  }
  if (!job.color_out.empty()) {
    ColorizeOptions color;
    color.colour_bar = true;
    color.min_value = static_cast<float>(job.color_min_m);
    color.max_value = static_cast<float>(job.color_max_m);
    WriteRgbImage(job.color_out, ColorizeDepth(estimate.depth, color));
    result.written.push_back(job.color_out);
  }
  if (!job.ply_out.empty()) {
    WritePointCloudPly(job.ply_out, estimate.depth, intrinsics, &rgb);
    result.written.push_back(job.ply_out);
  }
  return result;
}

}  // namespace spade
