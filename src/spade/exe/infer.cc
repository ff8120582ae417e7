// `spade infer`: metric depth from an image and sparse points, for one frame or a list of frames.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>

#include "spade/exe/run_functions.h"
#include "spade/geometry/alignment_options.h"
#include "spade/io/depth_io.h"
#include "spade/io/frame_list.h"
#include "spade/pipeline/frame_pipeline.h"
#include "spade/util/atomic_file.h"
#include "spade/util/logging.h"
#include "spade/util/progress.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

// `frame`: the pixel frame the text points were checked against (named when points fell outside it).
void PrintFrameSummary(const std::string& name, const FrameResult& r, ImageSize frame) {
  const auto& a = r.estimate.alignment;
  std::printf("%s: %lld sparse points read (%s), %lld used by alignment, mode %s (scale %.5g, shift %.5g 1/m)%s%s\n",
              name.c_str(), r.sparse_report.kept, r.sparse_rejections.Summary(frame).c_str(), a.points_used,
              AlignmentModeName(a.mode), a.scale, a.shift, a.reason.empty() ? "" : ": ", a.reason.c_str());
}

}  // namespace

int RunInfer(int argc, char** argv) {
  CLI::App app{
      "Metric depth (metres) from one RGB image and sparse metric depth points (SPADE).\n"
      "Stage 1: Depth Anything V2 Small + least-squares global alignment; stage 2: the refinement network, or\n"
      "without refinement weights the weight-free 'GA + filtered scale map'. Output at the image's resolution."};
  FrameJob job;
  DepthEstimatorOptions est;
  std::string sparse_frame, precision = "fp32", list, root, out_dir, depth_ext = ".npy", sparse_encoding;
  app.add_option("--image", job.image_path, "RGB image (PNG, JPEG, TIFF)");
  app.add_option("--sparse", job.sparse_path,
                 "sparse points: CSV/TXT 'row,column,depth' (depth in metres) or a sparse depth image (0 = empty)");
  app.add_option("--sparse-frame", sparse_frame,
                 "HEIGHTxWIDTH of the frame the point coordinates refer to (FLSea CSVs: 240x320); default: the "
                 "image's size");
  app.add_option("--sparse-encoding", sparse_encoding,
                 "unit of a 16-bit sparse depth PNG: mm (millimetres) or kitti (metres x 256)");
  app.add_option("--weights", est.weights_path,
                 "SPADE checkpoint (.pt/.pth/.safetensors; full or refinement-only); omit for the weight-free "
                 "stage 2");
  app.add_option("--backbone", est.backbone_path,
                 "Depth Anything V2 Small checkpoint, when --weights lacks it (depth_anything_v2_vits.pth or the "
                 "Hugging Face model.safetensors)");
  app.add_option("--out", job.depth_out,
                 "output metric depth, metres, format from the extension: .npy / .tif(f) float32, .png uint16 (--png-unit)");
  std::string png_unit = "mm";
  app.add_option("--png-unit", png_unit, "unit of a .png depth output: mm (millimetres) or kitti (metres x 256)")
      ->capture_default_str();
  app.add_option("--net-out", job.network_out, "also write metric depth at the network size (336x448), .npy, m");
  app.add_option("--color", job.color_out, "also write a colour view (PNG, turbo, colour bar in metres)");
  app.add_option("--color-min", job.color_min_m, "colour range minimum, metres (with --color-max)");
  app.add_option("--color-max", job.color_max_m, "colour range maximum, metres; default: 2..98 % percentiles");
  app.add_option("--ply", job.ply_out, "also write a PLY point cloud (x y z metres, camera frame, + RGB)");
  app.add_option("--intrinsics", job.intrinsics_path,
                 "camera intrinsics for --ply: OpenCV YAML/XML, ROS camera_info YAML or K.txt (pixels)");
  app.add_option("--list", list, "instead of --image/--sparse: a list file, one frame a line 'rgb gt sparse'");
  app.add_option("--root", root, "folder the list's paths are relative to (default: the list's folder)");
  app.add_option("--out-dir", out_dir, "with --list: folder for <id>_depth<ext> (and _color.png with --color)");
  app.add_option("--out-ext", depth_ext, "with --list: depth file extension (.npy, .tiff, .png)")->capture_default_str();
  app.add_option("--device", est.device, "cpu, cuda or cuda:N")->capture_default_str();
  app.add_option("--precision", precision, "network precision: fp32, bf16 (CPU and CUDA), fp16 (CUDA)")
      ->capture_default_str();
  app.add_option("--threads", est.num_threads, "CPU threads (0 = LibTorch default)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  est.precision = ParsePrecision(precision);
  SPADE_CHECK(png_unit == "mm" || png_unit == "kitti", "--png-unit: expected mm or kitti, got '", png_unit, "'");
  job.png_encoding = ParseDepthEncoding(png_unit);
  if (!sparse_frame.empty()) {
    const auto hw = ParseHeightWidth(sparse_frame, "--sparse-frame");
    job.sparse_frame = {hw.first, hw.second};
  }
  if (!sparse_encoding.empty()) job.sparse_read.image.encoding = ParseDepthEncoding(sparse_encoding);
  SPADE_CHECK(!est.weights_path.empty() || !est.backbone_path.empty(),
              "no weights: give --weights SPADE.pt (full checkpoint) or at least --backbone "
              "depth_anything_v2_vits.pth (see `spade models`)");

  DepthEstimator estimator(est);
  LogInfo(estimator.WeightsSummary());
  if (list.empty()) {
    const FrameResult r = ProcessFrame(job, estimator);
    PrintFrameSummary(job.image_path, r, job.sparse_frame.Empty() ? r.estimate.depth.size : job.sparse_frame);
    std::printf("stage 2: %s; %.1f ms\n", r.estimate.stage2.c_str(), r.estimate.timings.total_ms);
    for (const auto& path : r.written) std::printf("wrote %s\n", path.c_str());
    return 0;
  }
  SPADE_CHECK(!out_dir.empty(), "--list needs --out-dir");
  CreateDirectories(out_dir);
  const auto frames = ReadFrameList(list, root);
  ProgressBar progress("infer", static_cast<long long>(frames.size()), "frame");
  int failed = 0;
  for (const auto& frame : frames) {
    FrameJob f = job;
    f.image_path = frame.rgb;
    f.sparse_path = frame.sparse;
    f.depth_out = out_dir + "/" + frame.id + "_depth" + depth_ext;
    if (!job.color_out.empty()) f.color_out = out_dir + "/" + frame.id + "_color.png";
    f.network_out.clear();
    f.ply_out.clear();
    try {
      const FrameResult r = ProcessFrame(f, estimator);
      progress.SetSuffix(std::string(AlignmentModeName(r.estimate.alignment.mode)) + ", " +
                         std::to_string(r.estimate.alignment.points_used) + " pts");
    } catch (const Error& e) {
      ++failed;
      LogError(frame.id, ": ", e.what());
    }
    progress.Advance();
  }
  progress.Finish();
  std::printf("%zu frames, %d failed; outputs in %s\n", frames.size(), failed, out_dir.c_str());
  return failed == 0 ? 0 : 3;
}

}  // namespace spade
