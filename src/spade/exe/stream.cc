// `spade stream`: a folder of stereo pairs through the streaming pipeline (pipeline/streaming.h): stereo
// points on worker threads overlapped with the networks; reports throughput and latency percentiles.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

#include "spade/config.h"
#include "spade/exe/cli.h"
#include "spade/exe/run_functions.h"
#include "spade/util/check.h"
#include "spade/util/error_message.h"

#ifdef SPADE_HAVE_OPENCV
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <vector>

#include "spade/app/models.h"
#include "spade/io/depth_io.h"
#include "spade/io/image_io.h"
#include "spade/io/image_pairs.h"
#include "spade/nn/device.h"
#include "spade/pipeline/benchmark.h"
#include "spade/pipeline/depth_estimator.h"
#include "spade/pipeline/streaming.h"
#include "spade/stereo/stereo_calibration.h"
#include "spade/stereo/stereo_sparse.h"
#include "spade/util/atomic_file.h"
#include "spade/util/statistics.h"
#endif

namespace spade {

#ifndef SPADE_HAVE_OPENCV
int RunStream(int, char**) {
  std::fprintf(stderr, "spade stream: this build has no OpenCV (SPADE_WITH_OPENCV=OFF): no image reading or stereo\n");
  return 1;
}
#else
int RunStream(int argc, char** argv) {
  CLI::App app{
      "Metric depth for a folder of rectified stereo pairs through the streaming pipeline: sparse points from\n"
      "stereo features (depth = f*B/(d + doffs), metres) on --stereo-threads CPU workers, overlapped with Depth\n"
      "Anything V2 + alignment + refinement on the network thread. Pairs are matched by file name; results come\n"
      "out in order. Writes <name>.npy (metric depth, metres, at the image size) and stream_summary.json to\n"
      "--out-dir, and prints throughput (frames/s) and latency percentiles (ms, push to result)."};
  std::string left_dir, right_dir, out_dir, calib, precision = "fp32", policy = "block", models_dir;
  double focal = 0, baseline = 0, cx = -1, cy = -1, doffs = 0, t_unit = 1.0, fps = 0;
  DepthEstimatorOptions est;
  est.num_threads = std::min(static_cast<int>(std::thread::hardware_concurrency()), kMaxCpuThreads);
  StreamingOptions so;
  bool no_write = false;
  app.add_option("--left-dir", left_dir, "folder of left rectified images")->required();
  app.add_option("--right-dir", right_dir, "folder of right images (same file names)")->required();
  app.add_option("--out-dir", out_dir, "output folder")->required();
  app.add_option("--calib", calib, "stereo calibration file (OpenCV YAML/XML or Middlebury calib.txt)");
  app.add_option("--t-unit", t_unit, "metres per unit of T in --calib")->capture_default_str();
  app.add_option("--focal", focal, "rectified focal length, pixels");
  app.add_option("--baseline", baseline, "baseline, metres");
  app.add_option("--cx", cx, "principal point x, pixels (default image centre)");
  app.add_option("--cy", cy, "principal point y, pixels (default image centre)");
  app.add_option("--doffs", doffs, "cx_right - cx_left, pixels")->capture_default_str();
  app.add_option("--weights", est.weights_path,
                 "SPADE checkpoint (full or refinement-only); default: from the models folders");
  app.add_option("--backbone", est.backbone_path, "Depth Anything V2 Small checkpoint; default: from the models folders");
  app.add_option("--models-dir", models_dir,
                 "folder searched for the weights not given, before $SPADE_MODELS_DIR and ./models");
  app.add_option("--hashinit", est.hashinit_table,
                 "instead of checkpoints: hashinit weights (shared/fixtures/spade_keys.tsv; timings only); with no "
                 "weights given or found: the weight-free completion");
  app.add_option("--device", est.device, "cpu, cuda or cuda:N")->capture_default_str();
  app.add_option("--precision", precision, "fp32, bf16, fp16 (CUDA)")->capture_default_str();
  app.add_option("--threads", est.num_threads,
                 "CPU threads for LibTorch, at most 1024 (default: all cores; 0 = OMP_NUM_THREADS or all cores)")
      ->check(CpuThreadCount())
      ->capture_default_str();
  app.add_option("--queue", so.queue_capacity, "frames waiting for the network at most")->capture_default_str();
  app.add_option("--policy", policy, "full queue: block (process every frame) or drop-oldest (real time)")
      ->capture_default_str();
  app.add_option("--stereo-threads", so.stereo_threads, "CPU worker threads for stereo")->capture_default_str();
  app.add_option("--fps", fps, "push pairs at this camera rate, frames/s (0 = as fast as possible)")
      ->capture_default_str();
  app.add_flag("--no-write", no_write, "do not write depth maps (timing only)");
  int warmup = 0;
  app.add_option("--warmup", warmup,
                 "leave the first N results out of frames/s and latency (first-call setup: CUDA kernels, oneDNN "
                 "primitives); they are still computed and written")
      ->check(NonNegativeInt())
      ->capture_default_str();
  bool weight_free = false, random_weights = false;
  app.add_flag("--weight-free", weight_free,
               "no networks: the edge-aware completion of the stereo points (docs/weight-free.md); also what runs "
               "when no weights are found");
  app.add_flag("--random-weights", random_weights, "networks with random weights: timings only, depth values are not");
  app.add_flag("--cuda-graphs", est.cuda_graphs,
               "CUDA: replay both networks from CUDA graphs captured at the first frame (same results as the eager "
               "path, fewer kernel launches)");
  ImageReadOptions image_read;
  AddMaxImagePixelsOption(app, &image_read.max_pixels);
  SPADE_PARSE_COMMAND_LINE(app, argc, argv);

  est.precision = ParsePrecision(precision);
  so.policy = ParseOverflowPolicy(policy);
  so.Check();
  SPADE_CHECK(calib.empty() != (focal == 0 && baseline == 0), "give either --calib or --focal and --baseline");
  SPADE_CHECK(fps >= 0, "--fps must be >= 0");
  std::vector<std::string> unpaired;  // left images without a right one: named, left out, exit 3
  const std::vector<ImagePair> pairs = ListStereoPairs(left_dir, right_dir, &unpaired);
  // <stem>.npy: a.png and a.jpg would overwrite each other's.
  if (!no_write) CheckDistinctOutputNames(pairs, left_dir, ".npy");
  for (const std::string& name : unpaired)
    std::fprintf(stderr, "spade stream: %s: no right image of that name in %s: left out\n", name.c_str(),
                 right_dir.c_str());
  SPADE_CHECK(static_cast<size_t>(warmup) < pairs.size(), "--warmup ", warmup, " leaves none of the ", pairs.size(),
              " pairs to time");
  CreateDirectories(out_dir);

  StereoCalibration calibration;
  if (!calib.empty()) {
    StereoCalibrationReadOptions ro;
    ro.translation_unit_m = t_unit;
    calibration = ReadStereoCalibration(calib, ro);
  } else {
    calibration =
        StereoCalibration::FromRectified(ReadRgbImage(pairs.front().left_path, image_read).size, focal, baseline, cx, cy, doffs);
  }
  calibration.Check();
  auto rig = std::make_shared<StereoRectifier>(calibration);
  SPADE_CHECK(int{weight_free} + int{random_weights} + int{!est.hashinit_table.empty()} <= 1,
              "give at most one of --weight-free, --random-weights and --hashinit");
  SPADE_CHECK(!(weight_free || random_weights) || (est.weights_path.empty() && est.backbone_path.empty()),
              weight_free ? "--weight-free" : "--random-weights", " runs without weight files: drop --weights / --backbone");
  if (!weight_free && !random_weights && est.hashinit_table.empty()) {
    // The weights not given come from the models folders, as in every command; none at all: weight-free.
    const ResolvedWeights w = ResolveWeights(est.weights_path, est.backbone_path, models_dir);
    SPADE_CHECK(w.HasBackbone() || (w.weights_path.empty() && w.backbone_path.empty()), MissingWeightsMessage(w));
    est.weights_path = w.weights_path;
    est.backbone_path = w.backbone_path;
    std::printf("models: %s\n", w.Describe().c_str());
    if (!w.HasBackbone()) {
      std::printf("note: no weights given or found: the weight-free edge-aware completion (spade models download all "
                  "for the networks; --random-weights for network timings)\n");
      weight_free = true;
    }
  }
  est.weight_free = weight_free;
  est.random_weights = random_weights;
  DepthEstimator estimator(est);
  std::printf("%s; %s %s, %d threads; %zu pairs; queue %d, %s, %d stereo threads\n",
              estimator.WeightsSummary().c_str(), est.device.c_str(), PrecisionName(est.precision), est.num_threads,
              pairs.size(), so.queue_capacity, OverflowPolicyName(so.policy), so.stereo_threads);

  StereoSparseFunction stereo = [rig](const ImageU8& l, const ImageU8& r) {
    StereoSparseResult s = ComputeStereoSparse(l, r, *rig);
    SPADE_CHECK(!s.too_few_matches, s.message);
    return std::move(s.points);
  };
  EstimateFunction estimate = [&estimator](const ImageU8& rgb, const SparsePoints& sparse) {
    return estimator.Estimate(rgb, sparse);
  };
  Pipeline pipeline(so, estimate, stereo);

  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  std::string push_error;
  // An unreadable pair is logged and left out (a bad frame does not stop a stream); frame ids count the pushed.
  std::mutex pushed_mutex;
  std::vector<size_t> pair_of_frame;  // frame id → index into pairs
  long long unreadable = 0;
  std::thread pusher([&] {
    try {
      for (size_t i = 0; i < pairs.size(); ++i) {
        if (fps > 0) std::this_thread::sleep_until(start + std::chrono::duration<double>(i / fps));
        ImageU8 left, right;
        try {
          left = ReadRgbImage(pairs[i].left_path, image_read);
          right = ReadRgbImage(pairs[i].right_path, image_read);
        } catch (const std::exception& e) {
          std::fprintf(stderr, "%s: %s\n", pairs[i].name.c_str(), OneLineErrorMessage(e, "spade stream").c_str());
          const std::lock_guard<std::mutex> lock(pushed_mutex);
          ++unreadable;
          continue;
        }
        {
          const std::lock_guard<std::mutex> lock(pushed_mutex);
          pair_of_frame.push_back(i);  // before the push: its result may come back at once
        }
        pipeline.PushStereo(std::move(left), std::move(right));
      }
    } catch (const std::exception& e) {
      push_error = OneLineErrorMessage(e, "spade stream");
    }
    pipeline.Close(/*drain=*/true);
  });

  std::vector<double> latency, sparse_ms, network_ms;
  nlohmann::json frames = nlohmann::json::array();
  Clock::time_point last = start, timed_start = start;
  int64_t results = 0, timed_completed = 0;
  while (auto r = pipeline.Next()) {
    last = Clock::now();
    const bool timed = results++ >= warmup;  // results come out in push order
    if (!timed) timed_start = last;
    size_t pair_index = 0;
    {
      const std::lock_guard<std::mutex> lock(pushed_mutex);
      pair_index = pair_of_frame[static_cast<size_t>(r->frame_id)];
    }
    const std::string& name = pairs[pair_index].name;
    const std::string stem = std::filesystem::path(name).stem().string();
    nlohmann::json f = {{"name", name}, {"ok", r->ok}, {"latency_ms", r->latency_ms}, {"sparse_ms", r->sparse_ms},
                        {"wait_ms", r->wait_ms}, {"estimate_ms", r->estimate_ms}, {"points", r->sparse_points}};
    if (r->ok) {
      if (timed) {
        ++timed_completed;
        latency.push_back(r->latency_ms);
        sparse_ms.push_back(r->sparse_ms);
        network_ms.push_back(r->estimate_ms);
      }
      f["alignment"] = AlignmentModeName(r->estimate.alignment.mode);
      if (!no_write) WriteDepth(out_dir + "/" + stem + ".npy", r->estimate.depth);
    } else {
      f["error"] = r->error;
      std::fprintf(stderr, "%s: %s\n", name.c_str(), r->error.c_str());
    }
    frames.push_back(f);
  }
  pusher.join();
  // Throughput over the timed results: from the last warm-up result (or the start) to the last result.
  const double seconds = std::chrono::duration<double>(last - timed_start).count();
  const StreamingCounts c = pipeline.Counts();
  const StageStats lat = SummariseSamples("latency", "", latency);
  const double p95 = latency.empty() ? 0.0 : Percentile(latency, 95);
  const double p99 = latency.empty() ? 0.0 : Percentile(latency, 99);
  const double throughput = seconds > 0 ? timed_completed / seconds : 0.0;
  const double stereo_median = SummariseSamples("", "", sparse_ms).median_ms;
  const double network_median = SummariseSamples("", "", network_ms).median_ms;
  const long long without_right = static_cast<long long>(unpaired.size());
  std::printf("%lld pairs pushed, %lld done, %lld failed, %lld dropped, %lld unreadable, %lld without a right image; "
              "%lld timed (after %d warm-up) in %.2f s: %.2f frames/s\n",
              c.pushed, c.completed, c.failed, c.dropped, unreadable, without_right,
              static_cast<long long>(timed_completed), warmup, seconds, throughput);
  std::printf("latency (push to result) ms: median %.1f, p10 %.1f, p90 %.1f, p95 %.1f, p99 %.1f; stereo median "
              "%.1f ms, network median %.1f ms\n",
              lat.median_ms, lat.p10_ms, lat.p90_ms, p95, p99, stereo_median, network_median);
  nlohmann::json summary = {{"pushed", c.pushed},
                            {"completed", c.completed},
                            {"failed", c.failed},
                            {"dropped", c.dropped},
                            {"unreadable", unreadable},
                            {"without_right_image", without_right},
                            {"camera_fps", fps},
                            {"warmup", warmup},
                            {"timed", timed_completed},
                            {"seconds", seconds},
                            {"frames_per_s", throughput},
                            {"latency_ms", {{"median", lat.median_ms}, {"p10", lat.p10_ms}, {"p90", lat.p90_ms},
                                            {"p95", p95}, {"p99", p99}}},
                            {"stereo_ms_median", stereo_median},
                            {"network_ms_median", network_median},
                            {"queue", so.queue_capacity},
                            {"policy", OverflowPolicyName(so.policy)},
                            {"stereo_threads", so.stereo_threads},
                            {"threads", est.num_threads},
                            {"precision", PrecisionName(est.precision)},
                            {"device", est.device},
                            {"weights", estimator.WeightsSummary()},
                            {"cuda_graphs", estimator.CudaGraphStatus()},
                            {"frames", frames}};
  if (est.cuda_graphs) std::printf("CUDA graphs:\n  %s\n", estimator.CudaGraphStatus().c_str());
  WriteBytesAtomically(out_dir + "/stream_summary.json", summary.dump(2) + "\n");
  std::printf("wrote %s/stream_summary.json\n", out_dir.c_str());
  SPADE_CHECK(push_error.empty(), "reading pairs: ", push_error);
  if (timed_completed == 0) {  // every result was warm-up, or the rest were dropped or failed: no figure
    std::fprintf(stderr, "spade stream: error: no pair was timed: %lld results, the first %d of them warm-up, %lld "
                 "dropped, %lld failed; frames/s and latency are not measured\n",
                 static_cast<long long>(results), warmup, c.dropped, c.failed);
    return 3;
  }
  return c.failed > 0 || unreadable > 0 || without_right > 0 ? kExitSomeFailed : kExitSuccess;
}
#endif

}  // namespace spade
