// `spade infer`: metric depth from an image and sparse points, for one frame or a list of frames.
#include <CLI/CLI.hpp>
#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include "spade/exe/run_functions.h"
#include "spade/geometry/alignment_options.h"
#include "spade/io/depth_io.h"
#include "spade/io/frame_list.h"
#include "spade/pipeline/frame_pipeline.h"
#include "spade/util/atomic_file.h"
#include "spade/util/batch.h"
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

// Throws naming the path unless it is an existing file (not a folder).
void CheckInputFile(const std::string& path, const char* what) {
  SPADE_CHECK(!IsDirectory(path), path, ": the ", what, " is a folder, not a file");
  SPADE_CHECK(FileExists(path), path, ": cannot open the ", what, " (no such file)");
}

// Throws naming `output` unless `folder` is an existing, writable folder.
void CheckWritableFolder(const std::string& folder, const std::string& output) {
  SPADE_CHECK(IsDirectory(folder), output, ": cannot write, '", folder, "' is not an existing folder");
  SPADE_CHECK(::access(folder.c_str(), W_OK | X_OK) == 0, output, ": cannot write, folder '", folder,
              "' is not writable");
}

// Throws naming the output file unless it can be created: its folder exists and is writable, and the path is
// not a folder itself.
void CheckOutputFile(const std::string& path) {
  SPADE_CHECK(!IsDirectory(path), path, ": is a folder; give an output file name");
  const std::string folder = std::filesystem::path(path).parent_path().string();
  CheckWritableFolder(folder.empty() ? "." : folder, path);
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

  // Every input and output path is checked before the weights are loaded (a typo must not cost a model load).
  std::vector<FrameEntry> frames;
  if (list.empty()) {
    job.Check();
    CheckInputFile(job.image_path, "image (--image)");
    CheckInputFile(job.sparse_path, "sparse points (--sparse)");
    if (!job.ply_out.empty()) CheckInputFile(job.intrinsics_path, "intrinsics (--intrinsics)");
    for (const std::string* out : {&job.depth_out, &job.network_out, &job.color_out, &job.ply_out}) {
      if (!out->empty()) CheckOutputFile(*out);
    }
  } else {
    SPADE_CHECK(!out_dir.empty(), "--list needs --out-dir");
    frames = ReadFrameList(list, root);
    CreateDirectories(out_dir);
    CheckWritableFolder(out_dir, out_dir);
  }
  if (!est.weights_path.empty()) CheckInputFile(est.weights_path, "weights (--weights)");
  if (!est.backbone_path.empty()) CheckInputFile(est.backbone_path, "backbone (--backbone)");

  DepthEstimator estimator(est);
  LogInfo(estimator.WeightsSummary());
  if (list.empty()) {
    const FrameResult r = ProcessFrame(job, estimator);
    PrintFrameSummary(job.image_path, r, job.sparse_frame.Empty() ? r.estimate.depth.size : job.sparse_frame);
    std::printf("stage 2: %s; %.1f ms\n", Stage2Description(r.estimate.stage2), r.estimate.timings.total_ms);
    for (const auto& path : r.written) std::printf("wrote %s\n", path.c_str());
    return 0;
  }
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
    // Any exception (spade::Error, c10::Error, std::bad_alloc, ...) fails this frame only, named in the log.
    const bool ok = RunBatchItem(
        frame.id,
        [&] {
          const FrameResult r = ProcessFrame(f, estimator);
          progress.SetSuffix(std::string(AlignmentModeName(r.estimate.alignment.mode)) + ", " +
                             std::to_string(r.estimate.alignment.points_used) + " pts");
        },
        [](const std::string& message) { LogError(message); });
    if (!ok) ++failed;
    progress.Advance();
  }
  progress.Finish();
  std::printf("%zu frames, %d failed; outputs in %s\n", frames.size(), failed, out_dir.c_str());
  return failed == 0 ? 0 : 3;
}

}  // namespace spade
