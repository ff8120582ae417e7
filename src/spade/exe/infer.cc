// `spade infer`: metric depth from an image and sparse points, for one frame or a list of frames.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>
#include <map>

#include "spade/app/models.h"
#include "spade/exe/cli.h"
#include "spade/exe/run_functions.h"
#include "spade/geometry/alignment_options.h"
#include "spade/io/depth_io.h"
#include "spade/io/frame_list.h"
#include "spade/io/sparse_io.h"
#include "spade/pipeline/frame_pipeline.h"
#include "spade/util/atomic_file.h"
#include "spade/util/batch.h"
#include "spade/util/logging.h"
#include "spade/util/progress.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

// The encodings --sparse-encoding takes (io/sparse_io.h: text files and sparse depth images).
constexpr char kSparseEncodings[] = "m (metres), mm (millimetres), kitti (metres x 256) or m16 (whole metres)";
// A list run stops when this many frames have failed in the same way before any frame succeeded.
constexpr long long kStopAfterIdenticalFailures = 3;

void PrintFrameSummary(const std::string& name, const FrameResult& r) {
  const auto& a = r.estimate.alignment;
  if (r.estimate.stage2 == Stage2Method::kEdgeAwareCompletion) {  // no alignment ran
    const GlobalAlignmentOptions range;
    const std::string rejected = a.rejected_range == 0 ? "" : StrCat(" (", a.rejected_range, " outside (",
                                                                     range.min_depth_m, ", ", range.max_depth_m,
                                                                     ") m, not used)");
    std::printf("%s: %s, %lld sparse pixels at the working size%s\n", name.c_str(),
                SparseReadSummary(r.sparse_report, r.sparse_rejections).c_str(), r.estimate.sparse_pixels,
                rejected.c_str());
    return;
  }
  std::printf("%s: %s, %lld used by alignment, mode %s (scale %.5g, shift %.5g 1/m)%s%s\n", name.c_str(),
              SparseReadSummary(r.sparse_report, r.sparse_rejections).c_str(), a.points_used,
              AlignmentModeName(a.mode), a.scale, a.shift, a.reason.empty() ? "" : ": ", a.reason.c_str());
}

// A frame's error with the frame's own paths and id blanked, so that one failure on several frames compares equal.
std::string FailurePattern(std::string message, const FrameJob& f, const std::string& id) {
  for (const std::string* s : {&f.image_path, &f.sparse_path, &f.depth_out, &f.color_out, &id}) {
    if (s->empty()) continue;
    for (size_t at = message.find(*s); at != std::string::npos; at = message.find(*s, at + 1)) {
      message.replace(at, s->size(), "*");
    }
  }
  return message;
}

// Throws naming the path unless it exists; a folder too unless `folder_ok` (a checkpoint: its loader says what to
// give instead).
void CheckInputFile(const std::string& path, const char* what, bool folder_ok = false) {
  SPADE_CHECK(folder_ok || !IsDirectory(path), path, ": the ", what, " is a folder, not a file");
  SPADE_CHECK(FileExists(path), path, ": cannot open the ", what, " (no such file)");
}

}  // namespace

int RunInfer(int argc, char** argv) {
  CLI::App app{
      "Metric depth (metres) from one RGB image and sparse metric depth points (SPADE).\n"
      "Stage 1: Depth Anything V2 Small + least-squares global alignment; stage 2: the refinement network, or\n"
      "without refinement weights the weight-free 'GA + filtered scale map'. With no weights at all (or\n"
      "--weight-free): the edge-aware completion of the points, no network. Output at the image's resolution."};
  FrameJob job;
  DepthEstimatorOptions est;
  std::string sparse_frame, precision = "fp32", list, root, out_dir, depth_ext = ".npy", sparse_encoding, models_dir;
  app.add_option("--image", job.image_path, "RGB image (PNG, JPEG, TIFF)");
  app.add_option("--sparse", job.sparse_path,
                 "sparse points: CSV/TXT 'row,column,depth' (depth in metres unless --sparse-encoding) or a sparse "
                 "depth image (0 = empty)");
  app.add_option("--sparse-frame", sparse_frame,
                 "HEIGHTxWIDTH of the frame text point coordinates refer to (FLSea CSVs: 240x320); default: each "
                 "image's size (in every command, --list included); not for sparse depth images (own frame)");
  app.add_option("--sparse-encoding", sparse_encoding,
                 std::string("unit of the sparse depths: ") + kSparseEncodings +
                     "; default: metres (text files, float images); 16-bit depth images need mm, kitti or m16");
  app.add_option("--weights", est.weights_path,
                 "SPADE checkpoint (.pt/.pth/.safetensors; full or refinement-only); default: "
                 "underwater_depth_pipeline.pt (or weights_final.pt) from the models folders, else the weight-free "
                 "stage 2");
  app.add_option("--backbone", est.backbone_path,
                 "Depth Anything V2 Small checkpoint, when --weights lacks it (depth_anything_v2_vits.pth or the "
                 "Hugging Face model.safetensors); default: from the models folders");
  app.add_option("--models-dir", models_dir,
                 "folder searched for the weights not given, before $SPADE_MODELS_DIR and ./models");
  app.add_option("--out", job.depth_out,
                 "output metric depth, metres, format from the extension: .npy / .tif(f) / .pfm / .exr float32, .png "
                 "uint16 (--png-unit)");
  std::string png_unit = "mm";
  app.add_option("--png-unit", png_unit, "unit of a .png depth output: mm (millimetres) or kitti (metres x 256)")
      ->capture_default_str();
  app.add_option("--net-out", job.network_out, "also write metric depth at the network size (336x448), .npy, m; "
                 "with --list give any name: each frame's is <id>_net.npy in --out-dir");
  app.add_option("--color", job.color_out,
                 "also write a colour view (PNG, turbo, colour bar in metres); with --list give any name (e.g. "
                 "--color color.png): each frame's is <id>_color.png in --out-dir");
  auto* color_min = app.add_option("--color-min", job.color_min_m, "colour range minimum, metres");
  auto* color_max = app.add_option("--color-max", job.color_max_m,
                                   "colour range maximum, metres; default (neither given): the 2..98 % percentiles "
                                   "of the frame");
  color_min->needs(color_max);
  color_max->needs(color_min);
  app.add_option("--confidence", job.confidence_out,
                 "also write sigma, the per-pixel standard deviation of the depth (float32 metres, .npy or .tif(f)), "
                 "and its colour view <stem>_color.png; with --list: <id>_sigma<its extension> in --out-dir");
  app.add_option("--ply", job.ply_out, "also write a PLY point cloud (x y z metres, camera frame, + RGB); with "
                 "--list give any name: each frame's is <id>_points.ply in --out-dir");
  app.add_option("--intrinsics", job.intrinsics_path,
                 "camera intrinsics for --ply: OpenCV YAML/XML, ROS camera_info YAML, K.txt or Middlebury calib.txt (pixels)");
  app.add_option("--list", list, "instead of --image/--sparse: a list file, one frame a line 'rgb gt sparse'");
  app.add_option("--root", root, "folder the list's paths are relative to (default: the list's folder)");
  app.add_option("--out-dir", out_dir, "with --list: folder for <id>_depth<ext> (and _color.png with --color)");
  app.add_option("--out-ext", depth_ext, "with --list: depth file extension (.npy, .tif/.tiff, .png, .pfm, .exr)")->capture_default_str();
  app.add_option("--device", est.device, "cpu, cuda or cuda:N")->capture_default_str();
  app.add_option("--precision", precision, "network precision: fp32, bf16 (CPU and CUDA), fp16 (CUDA)")
      ->capture_default_str();
  app.add_option("--threads", est.num_threads,
                 "CPU threads for LibTorch, at most 1024 (0 = OMP_NUM_THREADS or all cores)")
      ->check(CpuThreadCount())
      ->capture_default_str();
  bool weight_free = false;
  app.add_flag("--weight-free", weight_free,
               "no networks: the sparse points completed with the image as guide (edge-aware, docs/weight-free.md); "
               "also what runs when no weights are found");
  app.add_flag("--cuda-graphs", est.cuda_graphs,
               "CUDA: replay both networks from CUDA graphs captured at the first frame (same results as the eager "
               "path; pays off over a --list of frames of one size)");
  AddMaxImagePixelsOption(app, &job.image_read.max_pixels);
  SPADE_PARSE_COMMAND_LINE(app, argc, argv);
  job.sparse_read.image.max_pixels = job.image_read.max_pixels;

  est.precision = ParsePrecision(precision);
  SPADE_CHECK(png_unit == "mm" || png_unit == "kitti", "--png-unit: expected mm or kitti, got '", png_unit, "'");
  job.png_encoding = ParseDepthEncoding(png_unit);
  if (!sparse_frame.empty()) {
    const auto hw = ParseHeightWidth(sparse_frame, "--sparse-frame");
    job.sparse_frame = {hw.first, hw.second};
  }
  if (!sparse_encoding.empty()) {
    try {
      job.sparse_read.image.encoding = ParseDepthEncoding(sparse_encoding);
    } catch (const Error&) {
      SPADE_THROW("--sparse-encoding: unknown encoding '", sparse_encoding, "'; choose ", kSparseEncodings);
    }
  }

  // Every input and output path is checked before the weights are loaded (a typo must not cost a model load).
  std::vector<FrameEntry> frames;
  FrameInputs inputs;  // one frame: read and checked (units, frame) before the weights are loaded
  if (list.empty()) {
    job.Check();
    CheckInputFile(job.image_path, "image (--image)");
    CheckInputFile(job.sparse_path, "sparse points (--sparse)");
    if (!job.ply_out.empty()) CheckInputFile(job.intrinsics_path, "intrinsics (--intrinsics)");
    for (const std::string* out : {&job.depth_out, &job.network_out, &job.color_out, &job.ply_out, &job.confidence_out}) {
      if (!out->empty()) CheckOutputFile(*out);
    }
    if (!job.confidence_out.empty()) CheckOutputFile(ConfidenceColorPath(job.confidence_out));
    inputs = ReadFrameInputs(job);
  } else {
    SPADE_CHECK(job.image_path.empty() && job.sparse_path.empty(), "--list reads each frame's image and points from ",
                "the list: drop --image/--sparse (or --list)");
    SPADE_CHECK(!out_dir.empty(), "--list needs --out-dir");
    SPADE_CHECK(IsDepthFileExtension(depth_ext), "--out-ext '", depth_ext,
                "': use .npy, .tiff, .tif, .png, .pfm or .exr (with the dot)");
    SPADE_CHECK(job.depth_out.empty(), "--out names one frame's depth file; with --list each frame's is <id>_depth",
                depth_ext, " in --out-dir (--out-ext chooses the format)");
    job.CheckOptions();
    job.CheckOutputFormats();  // the other outputs: any name, but the format is the extension's
    frames = ReadFrameList(list, root);
    const MissingListFiles missing = FindMissingListFiles(frames, list, root, ListField::kUnused, ListField::kRequired);
    SPADE_CHECK(!missing.All(), missing.message);
    if (missing.frames > 0) LogWarning(missing.message, "; those frames fail");
    // Outputs are named by id (<id>_depth<ext>): two different images with one file name (left/0001.png,
    // right/0001.png) would overwrite each other's outputs, and so would one image listed with two point files
    // (the second result replaced the first). The same line twice is harmless.
    std::map<std::string, const FrameEntry*> by_id;
    for (const FrameEntry& e : frames) {
      const auto [it, inserted] = by_id.emplace(e.id, &e);
      if (inserted) continue;
      const FrameEntry& first = *it->second;
      SPADE_CHECK(first.rgb == e.rgb, list, ": lines ", first.line, " and ", e.line, " are different images with one ",
                  "name (", first.rgb, ", ", e.rgb, "): their outputs in ", out_dir, " would both be ", e.id,
                  "_depth", depth_ext, "; rename one");
      SPADE_CHECK(first.sparse == e.sparse, list, ": lines ", first.line, " and ", e.line, " give the image ", e.rgb,
                  " with two point files (", first.sparse, ", ", e.sparse, "): both results would be ", out_dir, "/",
                  e.id, "_depth", depth_ext, ", the second replacing the first; use one list per point source "
                  "(and --out-dir)");
    }
    if (!job.sparse_frame.Empty()) {
      for (const FrameEntry& e : frames) {
        SPADE_CHECK(!IsSparseDepthImagePath(e.sparse), list, ": line ", e.line, ": ", e.sparse,
                    " is a sparse depth image, which holds its points in its own frame; --sparse-frame ",
                    job.sparse_frame.ToString(), " applies to text point files only: drop it");
      }
    }
    if (!job.ply_out.empty()) {
      SPADE_CHECK(!job.intrinsics_path.empty(), "--ply needs --intrinsics (fx, fy, cx, cy)");
      CheckInputFile(job.intrinsics_path, "intrinsics (--intrinsics)");
    }
    CreateDirectories(out_dir);
    CheckWritableFolder(out_dir, out_dir);
  }
  if (!est.weights_path.empty()) CheckInputFile(est.weights_path, "weights (--weights)", /*folder_ok=*/true);
  if (!est.backbone_path.empty()) CheckInputFile(est.backbone_path, "backbone (--backbone)", /*folder_ok=*/true);
  // The weights not given come from the models folders (--models-dir, $SPADE_MODELS_DIR, ./models).
  const ResolvedWeights weights = ResolveWeights(est.weights_path, est.backbone_path, models_dir);
  if (weight_free) {
    SPADE_CHECK(est.weights_path.empty() && est.backbone_path.empty(), "--weight-free runs no network: drop --weights / --backbone");
  } else if (!weights.HasBackbone()) {
    // Weights named on the command line must exist (checked above); found none at all: the weight-free method.
    SPADE_CHECK(est.weights_path.empty() && est.backbone_path.empty(), MissingWeightsMessage(weights));
    LogWarning("no network weights found (", weights.Describe(), "); writing the weight-free edge-aware completion "
               "(docs/weight-free.md). For the networks: spade models download all");
    weight_free = true;
  }
  est.weight_free = weight_free;
  if (!weight_free) {
    est.weights_path = weights.weights_path;
    est.backbone_path = weights.backbone_path;
  }

  DepthEstimator estimator(est);
  if (!weight_free) LogInfo("models: ", weights.Describe());
  LogInfo(estimator.WeightsSummary());
  if (list.empty()) {
    const FrameResult r = ProcessFrame(job, estimator, std::move(inputs));
    PrintFrameSummary(job.sparse_path, r);
    std::printf("stage 2: %s; %.1f ms\n", Stage2Description(r.estimate.stage2), r.estimate.timings.total_ms);
    std::fflush(stdout);
    for (const FrameWarning& w : r.warnings) LogWarning(w.message);
    for (const WrittenOutput& out : r.written) std::printf("wrote %s (%s)\n", out.path.c_str(), out.contents.c_str());
    return 0;
  }
  ProgressBar progress("infer", static_cast<long long>(frames.size()), "frame");
  long long failed = 0, succeeded = 0, same_failures = 0;
  std::string first_failure;  // FailurePattern of the first failure
  std::map<std::string, long long> warnings;  // kind -> frames with it (the first frame's is shown)
  size_t tried = 0;
  for (const auto& frame : frames) {
    ++tried;
    FrameJob f = job;
    f.image_path = frame.rgb;
    f.sparse_path = frame.sparse;
    f.depth_out = out_dir + "/" + frame.id + "_depth" + depth_ext;
    if (!job.color_out.empty()) f.color_out = out_dir + "/" + frame.id + "_color.png";
    if (!job.confidence_out.empty()) f.confidence_out = out_dir + "/" + frame.id + "_sigma" + FileExtension(job.confidence_out);
    if (!job.network_out.empty()) f.network_out = out_dir + "/" + frame.id + "_net.npy";
    if (!job.ply_out.empty()) f.ply_out = out_dir + "/" + frame.id + "_points.ply";
    // Any exception (spade::Error, c10::Error, std::bad_alloc, ...) fails this frame only, named in the log.
    std::string error;
    const bool ok = RunBatchItem(
        frame.id,
        [&] {
          const FrameResult r = ProcessFrame(f, estimator);
          for (const FrameWarning& w : r.warnings) {
            if (warnings[w.kind]++ == 0) LogWarning(w.message);  // once per kind; the count comes at the end
          }
          progress.SetSuffix((r.estimate.stage2 == Stage2Method::kEdgeAwareCompletion
                                  ? std::string("edge-aware")
                                  : std::string(AlignmentModeName(r.estimate.alignment.mode))) +
                             ", " + std::to_string(r.estimate.alignment.points_used) + " pts");
        },
        [&error](const std::string& message) {
          error = message;
          LogError(message);
        });
    if (ok) {
      ++succeeded;
      progress.Advance();
      continue;
    }
    ++failed;
    progress.AdvanceFailed();
    const std::string pattern = FailurePattern(error, f, frame.id);
    if (failed == 1) first_failure = pattern;
    if (pattern == first_failure) ++same_failures;
    // Nothing has worked and every failure so far is the same one: the rest would fail the same way.
    if (succeeded == 0 && same_failures == failed && failed >= kStopAfterIdenticalFailures && tried < frames.size()) {
      progress.Finish();
      std::fprintf(stderr,
                   "spade infer: the first %lld frames all failed the same way (above); stopping, %zu frames not "
                   "tried. Relative list paths are resolved against %s\n",
                   failed, frames.size() - tried, DescribeFrameListBase(list, root).c_str());
      return 3;
    }
  }
  progress.Finish();
  for (const auto& [kind, count] : warnings) {
    if (count > 1) LogWarning("the same ", kind, " warning on ", count - 1, " more frames");
  }
  std::printf("%zu frames, %lld failed; outputs in %s\n", frames.size(), failed, out_dir.c_str());
  return failed == 0 ? 0 : 3;
}

}  // namespace spade
