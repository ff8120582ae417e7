// `spade bench`: per-stage speed of the SPADE pipeline (pipeline/benchmark.h) and the agreement of reduced
// precision with float32.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <string>
#include <thread>

#include "spade/app/models.h"
#include "spade/config.h"
#include "spade/exe/cli.h"
#include "spade/exe/run_functions.h"
#include "spade/io/image_header.h"
#include "spade/nn/device.h"
#include "spade/pipeline/benchmark.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

#ifdef SPADE_HAVE_OPENCV
#include <memory>

#include "spade/io/image_io.h"
#include "spade/stereo/middlebury.h"
#include "spade/stereo/stereo_calibration.h"
#include "spade/stereo/stereo_sparse.h"
#endif

namespace spade {

int RunBench(int argc, char** argv) {
  CLI::App app{
      "Speed of the SPADE pipeline, stage by stage, after warm-up: median, p10, p90 and MAD over --runs runs\n"
      "(milliseconds, wall clock, device synchronised at every stage boundary). The frame is the Middlebury\n"
      "Motorcycle pair of python3-skimage resized to --frame (or --left/--right), its stereo points feed the\n"
      "estimator; without a pair: a synthetic image and points. Without checkpoint files the networks run on\n"
      "random (or --hashinit) weights of the right shapes: timings are valid, depth values are not. With a\n"
      "precision other than fp32 a float32 model of the same weights also runs, and the metric-depth agreement\n"
      "(median |d - d_fp32| / d_fp32) is reported."};
  BenchmarkOptions o;
  auto& est = o.estimator;
  est.num_threads = std::min(static_cast<int>(std::thread::hardware_concurrency()), kMaxCpuThreads);
  std::string precision = "fp32", size = "336x448", frame = "608x968", json_out, left, right, models_dir;
  double focal = 0, baseline = 0;
  bool no_stereo = false, no_compare = false;
  app.add_option("--weights", est.weights_path,
                 "SPADE checkpoint (full or refinement-only); default: from the models folders");
  app.add_option("--backbone", est.backbone_path, "Depth Anything V2 Small checkpoint; default: from the models folders");
  app.add_option("--models-dir", models_dir,
                 "folder searched for the weights not given, before $SPADE_MODELS_DIR and ./models");
  app.add_option("--hashinit", est.hashinit_table,
                 "instead of checkpoints: hashinit weights from a key table (shared/fixtures/spade_keys.tsv); "
                 "default with no checkpoint given or found: random weights");
  app.add_option("--device", est.device, "cpu, cuda or cuda:N")->capture_default_str();
  app.add_option("--precision", precision, "network precision: fp32, bf16 (CPU and CUDA), fp16 (CUDA only)")
      ->capture_default_str();
  app.add_option("--threads", est.num_threads,
                 "CPU threads for LibTorch, at most 1024 (default: all cores; 0 = OMP_NUM_THREADS or all cores)")
      ->check(CpuThreadCount())
      ->capture_default_str();
  app.add_option("--size", size, "network input HEIGHTxWIDTH, pixels")->capture_default_str();
  app.add_option("--frame", frame, "camera frame HEIGHTxWIDTH the images are resized to, pixels")
      ->capture_default_str();
  app.add_option("--batch", o.batch, "frames per network call")->capture_default_str();
  app.add_option("--runs", o.runs, "timed runs")->capture_default_str();
  app.add_option("--warmup", o.warmup, "untimed warm-up runs")->capture_default_str();
  auto* left_option = app.add_option("--left", left, "left rectified image (default: skimage's motorcycle_left.png)");
  app.add_option("--right", right, "right rectified image (with --left, --focal and --baseline)");
  app.add_option("--focal", focal, "rectified focal length at the given images' size, pixels");
  app.add_option("--baseline", baseline, "stereo baseline, metres");
  double cx = -1, cy = -1, doffs = 0;
  app.add_option("--cx", cx, "principal point x of --left, pixels (default image centre)")->needs(left_option);
  app.add_option("--cy", cy, "principal point y of --left, pixels (default image centre)")->needs(left_option);
  app.add_option("--doffs", doffs, "cx_right - cx_left, pixels")->capture_default_str()->needs(left_option);
  app.add_flag("--no-stereo", no_stereo, "skip the stereo stage (synthetic sparse points)");
#ifdef SPADE_HAVE_OPENCV
  std::string stereo_detector = StereoDetectorName(StereoSparseOptions{}.detector);
#else
  std::string stereo_detector;  // no stereo stage without OpenCV
#endif
  app.add_option("--stereo-detector", stereo_detector,
                 "stereo stage features: sift, orb, akaze or brisk (binary ones with the sub-pixel refinement)")
      ->capture_default_str();
  app.add_flag("--no-compare", no_compare, "skip the float32 agreement run");
  app.add_flag("--cuda-graphs", est.cuda_graphs,
               "CUDA: replay both networks from CUDA graphs captured at the first call (same results as the eager "
               "path, fewer kernel launches); also times the eager path and compares the depth");
  bool weight_free = false;
  app.add_flag("--weight-free", weight_free,
               "time the network-free path instead: the edge-aware completion at --size, upsampled to --frame");
  app.add_option("--json", json_out, "also write the report as JSON (written atomically)");
  ImageReadOptions image_read;
  AddMaxImagePixelsOption(app, &image_read.max_pixels);
  SPADE_PARSE_COMMAND_LINE(app, argc, argv);

  est.precision = ParsePrecision(precision);
  const auto net = ParseHeightWidth(size, "--size");
  est.preprocess.fixed_size = {net.first, net.second};
  const auto fr = ParseHeightWidth(frame, "--frame");
  const ImageSize frame_size{fr.first, fr.second};
  SPADE_CHECK(!weight_free || (est.weights_path.empty() && est.backbone_path.empty() && est.hashinit_table.empty()),
              "--weight-free runs no network: drop --weights / --backbone / --hashinit");
  est.weight_free = weight_free;
  if (weight_free) {
    std::printf("models: none (--weight-free: %s)\n", Stage2Description(Stage2Method::kEdgeAwareCompletion));
  } else if (est.hashinit_table.empty()) {  // the weights not given come from the models folders, as in every command
    const ResolvedWeights w = ResolveWeights(est.weights_path, est.backbone_path, models_dir);
    SPADE_CHECK(w.HasBackbone() || (w.weights_path.empty() && w.backbone_path.empty()), MissingWeightsMessage(w));
    est.weights_path = w.weights_path;
    est.backbone_path = w.backbone_path;
    std::printf("models: %s%s\n", w.Describe().c_str(),
                w.HasBackbone() ? "" : ": random weights (timings valid, depth values not)");
  }
  est.random_weights =
      !weight_free && est.weights_path.empty() && est.backbone_path.empty() && est.hashinit_table.empty();
  o.compare_fp32 = !no_compare;
  SPADE_CHECK(left.empty() == right.empty(), "give both --left and --right, or neither");
  SPADE_CHECK(left.empty() || (focal > 0 && baseline > 0), "--left/--right need --focal and --baseline");
  o.Check();

  BenchmarkInput input = SyntheticBenchmarkInput(frame_size, 200, 1);
  StereoSparseFunction stereo;
#ifdef SPADE_HAVE_OPENCV
  if (!no_stereo) {
    std::string lp = left, rp = right;
#ifdef SPADE_HAVE_OPENCV_IMGCODECS  // else PNG is not read: give the pair as PPM with --left/--right
    const std::string skimage_left = std::string(kSkimageDataDir) + "/motorcycle_left.png";
    if (lp.empty() && FileExists(skimage_left)) {
      lp = skimage_left;
      rp = std::string(kSkimageDataDir) + "/motorcycle_right.png";
    }
#endif
    if (!lp.empty()) {
      const ImageU8 l = ReadRgbImage(lp, image_read), r = ReadRgbImage(rp, image_read);
      const bool motorcycle = left.empty();
      const MotorcycleCalibration m;
      const StereoCalibration cal =
          motorcycle ? StereoCalibration::FromRectified(l.size, m.focal_px, m.baseline_m, m.cx, m.cy, m.doffs_px)
                     : StereoCalibration::FromRectified(l.size, focal, baseline, cx, cy, doffs);
      auto rig = std::make_shared<StereoRectifier>(cal.ScaledTo(frame_size));
      input.left = ResizeImage(l, frame_size);
      input.right = ResizeImage(r, frame_size);
      input.description = (motorcycle ? std::string("Middlebury Motorcycle (skimage)") : lp + " + " + rp) +
                          " resized to " + frame_size.ToString();
      StereoSparseOptions so;
      so.detector = ParseStereoDetector(stereo_detector);
      so.subpixel = so.detector != StereoDetector::kSift;  // binary detectors' integer keypoints need it
      input.description += StrCat("; stereo: ", StereoDetectorName(so.detector), " + ", StereoMatcherName(so.matcher),
                                  " matcher", so.subpixel ? " + sub-pixel" : "");
      stereo = [rig, so](const ImageU8& a, const ImageU8& b) { return ComputeStereoSparse(a, b, *rig, so).points; };
    }
  }
#else
  SPADE_CHECK(left.empty(), "--left/--right need OpenCV (this build has SPADE_WITH_OPENCV=OFF)");
#endif

  const BenchmarkReport report = RunBenchmark(o, input, stereo);
  std::fputs(FormatBenchmarkTable(report).c_str(), stdout);
  if (!json_out.empty()) {
    WriteBytesAtomically(json_out, BenchmarkJson(report));
    std::printf("wrote %s\n", json_out.c_str());
  }
  return 0;
}

}  // namespace spade
