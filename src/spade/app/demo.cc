#include "spade/app/demo.h"

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <memory>

#include "spade/app/figure.h"
#include "spade/app/models.h"
#include "spade/eval/methods.h"
#include "spade/eval/resize.h"
#include "spade/io/depth_io.h"
#include "spade/io/image_io.h"
#include "spade/io/ply.h"
#include "spade/pipeline/depth_estimator.h"
#include "spade/stereo/sparse_overlay.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"

namespace spade {
namespace {

// One scene with ground truth, as the demo runs it.
struct Scene {
  std::string name, description, sparse_summary;
  ImageU8 rgb;
  DepthMap gt;
  SparsePoints sparse;
  Intrinsics intrinsics;
};

double Seconds(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// Bilinear (align_corners true) to `size`; invalid pixels are NaN on the way, so they spread to their taps.
DepthMap ResizeDepth(const DepthMap& depth, ImageSize size) {
  if (depth.size == size) return depth;
  ImageF f(depth.size, 1);
  for (size_t i = 0; i < f.data.size(); ++i)
    f.data[i] = depth.valid[i] ? depth.depth_m[i] : std::numeric_limits<float>::quiet_NaN();
  return DepthMap::FromMetres(size, ResizeBilinearAlignCorners(f, size).data);
}

Scene MotorcycleScene(const DemoOptions& o) {
  const MiddleburyPair pair = ReadSkimageMotorcycle(o.skimage_dir);
  const StereoSparseResult stereo = ComputeStereoSparse(pair.left, pair.right, pair.calibration, o.stereo);
  SPADE_CHECK(!stereo.too_few_matches, "motorcycle: ", stereo.message);
  Scene s;
  s.name = "motorcycle";
  s.description = "Middlebury 2014 Motorcycle (real stereo pair, python3-skimage), " + pair.left.size.ToString() +
                  ", sparse points from stereo " + StereoDetectorName(o.stereo.detector);
  s.rgb = pair.left;
  s.gt = pair.gt_depth;
  s.sparse = stereo.points;
  s.sparse_summary = StrCat("stereo ", StereoDetectorName(o.stereo.detector), ": ", stereo.counts.Summary());
  s.intrinsics = pair.calibration.LeftIntrinsics();
  return s;
}

Scene SyntheticCase(const DemoOptions& o) {
  const SyntheticScene scene = GenerateSyntheticScene(o.synthetic);
  Scene s;
  s.name = "synthetic";
  s.description = StrCat("synthetic underwater scene (seed ", o.synthetic.seed, ", ", o.synthetic.size.ToString(),
                         ", ", scene.num_rocks, " rocks, ", scene.num_pipes, " pipes, ", scene.num_ropes,
                         " ropes), SLAM-like corner points with exact depth");
  s.rgb = scene.image;
  s.gt = scene.depth;
  s.sparse = scene.sparse;
  s.sparse_summary = StrCat(scene.sparse.size(), " generator points");
  s.intrinsics = scene.intrinsics;
  if (s.intrinsics.size.Empty()) s.intrinsics.size = scene.image.size;
  return s;
}

std::string Fmt(double v, int digits = 3) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

const RangeErrors* FirstRange(const FrameMetrics& m) {
  for (const RangeErrors& r : m.ranges)
    if (r.evaluated) return &r;
  return nullptr;
}

}  // namespace

SyntheticSceneOptions DemoOptions::DefaultSyntheticScene() {
  SyntheticSceneOptions s;
  s.size = {360, 480};
  s.seed = 11;
  return s;
}

void DemoOptions::Check() const {
  SPADE_CHECK(!out_dir.empty(), "DemoOptions.out_dir is empty");
  SPADE_CHECK(run_motorcycle || run_synthetic, "DemoOptions: run_motorcycle and run_synthetic are both false");
  SPADE_CHECK(!baselines.empty() || use_weights, "DemoOptions.baselines is empty and use_weights is false");
  SPADE_CHECK(!fallback_method.empty(), "DemoOptions.fallback_method is empty");
  SPADE_CHECK(!network_size.Empty(), "DemoOptions.network_size is empty");
  SPADE_CHECK(figure_panel_height >= 64, "DemoOptions.figure_panel_height must be >= 64, got ", figure_panel_height);
  SPADE_CHECK(num_threads >= 0 && num_threads <= kMaxCpuThreads, "DemoOptions.num_threads must be in 0..",
              kMaxCpuThreads, " (0 = LibTorch's default), got ", num_threads);
  synthetic.Check();
  stereo.Check();
  metrics.Check();
}

std::string MissingWeightsNote(const std::vector<std::string>& searched_dirs) {
  std::string dirs;
  for (const auto& d : searched_dirs) dirs += (dirs.empty() ? "" : ", ") + d;
  const KnownModel& dav2 = FindKnownModel("dav2-small");
  const KnownModel& spade = FindKnownModel("spade");
  return StrCat(
      "No pretrained weights found (looked in: ", dirs, "). SPADE's networks need two files:\n",
      "  1. ", dav2.file_names[0], "  Depth Anything V2 Small, ", dav2.licence, ", about 99 MB:\n     ", dav2.url,
      "\n  2. ", spade.file_names[0], "  the SPADE authors' trained model: ", spade.source, "\n",
      "Fetch both into ./models with one command (resumable, verified):\n  spade models download all\n"
      "or put them in ./models (or the folder named by $SPADE_MODELS_DIR or --models-dir), or pass --backbone and "
      "--weights; `spade models` lists what is found and `spade models verify FILE` checks a file.\n"
      "With only file 1, the demo runs DA V2 Small + global alignment + the filtered scale map.\n");
}

DemoResult RunDemo(const DemoOptions& o, const std::function<void(const std::string&)>& progress) {
  o.Check();
  const auto say = [&progress](const std::string& line) {
    if (progress) progress(line);
  };
  DemoResult result;
  CreateDirectories(o.out_dir);

  // The network, when weights are present.
  std::unique_ptr<DepthEstimator> estimator;
  if (o.use_weights) {
    const ResolvedWeights w = ResolveWeights(o.weights_path, o.backbone_path, o.models_dir);
    result.searched_dirs = w.searched;
    if (w.HasBackbone()) {
      DepthEstimatorOptions eo;
      eo.weights_path = w.weights_path;
      eo.backbone_path = w.backbone_path;
      eo.device = o.device;
      eo.num_threads = o.num_threads;
      say("loading weights (" + (w.weights_path.empty() ? w.backbone_path : w.weights_path) + ")");
      estimator = std::make_unique<DepthEstimator>(eo);
      result.network = true;
      result.network_name = Stage2Name(estimator->stage2());
      result.weights_summary = estimator->WeightsSummary();
    }
  } else {
    result.searched_dirs = ModelSearchDirs(o.models_dir);
  }
  const std::string written_method = result.network ? result.network_name : o.fallback_method;
  result.rule = result.network
                    ? "files are written for the network (" + written_method + "); baselines are scored beside it"
                    : "no weights: files are written for '" + o.fallback_method +
                          "', the weight-free method with the lowest mean MAE on the 15 FLSea frames with all their "
                          "points (docs/weight-free.md; a fixed rule, not picked on this demo's ground truth)";

  std::vector<std::unique_ptr<DepthMethod>> baselines;
  for (const std::string& name : o.baselines) {
    MethodOptions mo;
    mo.name = name;
    mo.network_size = o.network_size;
    baselines.push_back(MakeDepthMethod(mo));
  }
  bool fallback_listed = false;
  for (const auto& b : baselines) fallback_listed |= b->Name() == o.fallback_method;
  SPADE_CHECK(result.network || fallback_listed, "DemoOptions.fallback_method '", o.fallback_method,
              "' is not among the baselines");

  std::vector<std::pair<std::string, std::function<Scene()>>> makers;
  if (o.run_motorcycle)
    makers.push_back({"motorcycle: reading the pair, stereo sparse points", [&o] { return MotorcycleScene(o); }});
  if (o.run_synthetic) makers.push_back({"synthetic: rendering the scene", [&o] { return SyntheticCase(o); }});
  nlohmann::json json_cases = nlohmann::json::array();

  for (const auto& [step, make] : makers) {
    say(step);
    const Scene scene = make();
    DemoCase c;
    c.name = scene.name;
    c.description = scene.description;
    c.size = scene.rgb.size;
    c.sparse_points = static_cast<long long>(scene.sparse.size());
    c.sparse_summary = scene.sparse_summary;
    c.written_method = written_method;

    DepthMap chosen;
    EvalFrame frame;
    frame.id = scene.name;
    frame.rgb = scene.rgb;
    frame.gt = scene.gt;
    frame.sparse = scene.sparse;
    if (estimator) {
      say(scene.name + ": " + result.network_name);
      const auto t0 = std::chrono::steady_clock::now();
      const DepthEstimate e = estimator->Estimate(scene.rgb, scene.sparse);
      DemoMethodScore s{result.network_name, ComputeFrameMetrics(scene.gt, e.depth, o.metrics, scene.name),
                        Seconds(t0)};
      c.scores.push_back(s);
      chosen = ResizeDepth(e.depth, scene.rgb.size);
    }
    for (const auto& method : baselines) {
      say(scene.name + ": " + method->Name());
      const auto t0 = std::chrono::steady_clock::now();
      const DepthMap pred = ResizeDepth(method->Predict(frame), scene.rgb.size);
      c.scores.push_back({method->Name(), ComputeFrameMetrics(scene.gt, pred, o.metrics, scene.name), Seconds(t0)});
      if (!estimator && method->Name() == o.fallback_method) chosen = pred;
    }

    // Files of the written method.
    const std::string base = (std::filesystem::path(o.out_dir) / scene.name).string();
    const auto wrote = [&c, &result](const std::string& path) {
      c.written.push_back(path);
      result.written.push_back(path);
    };
    WriteDepth(base + "_depth.tiff", chosen);
    wrote(base + "_depth.tiff");
    WriteDepth(base + "_depth.npy", chosen);
    wrote(base + "_depth.npy");
    ColorizeOptions gt_colour;  // the ground truth's 2..98 % range, then fixed for every picture of the case
    ColorizeDepth(scene.gt, gt_colour, &c.color_range);
    ColorizeOptions fixed;
    fixed.min_value = c.color_range.low;
    fixed.max_value = c.color_range.high;
    fixed.colour_bar = true;
    const ImageU8 pred_colour = ColorizeDepth(chosen, fixed);
    WriteColorPng(base + "_depth_color.png", pred_colour);
    wrote(base + "_depth_color.png");
    WritePointCloudPly(base + "_points.ply", chosen, scene.intrinsics, &scene.rgb);
    wrote(base + "_points.ply");

    SparseOverlayOptions overlay;
    overlay.min_depth_m = c.color_range.low;
    overlay.max_depth_m = c.color_range.high;
    overlay.radius_px = std::max(2, scene.rgb.size.width / 180);
    const ImageU8 error = ColorizeAbsError(chosen, scene.gt, 0, Colormap::kInferno, &c.error_max_m);
    const RangeErrors* headline = nullptr;
    for (const auto& s : c.scores)
      if (s.method == written_method) headline = FirstRange(s.metrics);
    std::string title = scene.description;
    if (headline)
      title = StrCat(scene.name, " | method ", written_method, " | MAE ", Fmt(headline->errors.mae), " m, AbsRel ",
                     Fmt(headline->errors.abs_rel), ", d<1.25 ", Fmt(headline->errors.delta1), " (GT < ",
                     Fmt(headline->range_m, 0), " m)");
    FigureOptions fo;
    fo.panel_height = o.figure_panel_height;
    const ImageU8 figure = ComposeFigure(
        {{scene.rgb, "RGB (" + scene.rgb.size.ToString() + ")"},
         {DrawSparseOverlay(scene.rgb, scene.sparse, overlay), StrCat("sparse points (", c.sparse_points, ")")},
         {pred_colour, "predicted depth (" + written_method + ")"},
         {ColorizeDepth(scene.gt, fixed), "ground truth depth (black: none)"},
         {error, "abs error (m)"}},
        title, fo);
    c.figure_path = base + "_summary.png";
    WriteColorPng(c.figure_path, figure);
    wrote(c.figure_path);

    nlohmann::json jc;
    jc["name"] = c.name;
    jc["description"] = c.description;
    jc["sparse_points"] = c.sparse_points;
    jc["sparse_summary"] = c.sparse_summary;
    jc["written_method"] = c.written_method;
    for (const auto& s : c.scores) {
      nlohmann::json jm;
      jm["method"] = s.method;
      jm["seconds"] = s.seconds;
      for (const RangeErrors& r : s.metrics.ranges) {
        nlohmann::json jr;
        jr["range_m"] = r.range_m;
        jr["evaluated"] = r.evaluated;
        if (r.evaluated) {
          jr["num_pixels"] = r.errors.num_pixels;
          for (const MetricInfo& m : AllMetrics()) jr[m.key] = r.errors.*(m.field);
        }
        jm["ranges"].push_back(jr);
      }
      jc["methods"].push_back(jm);
    }
    json_cases.push_back(jc);
    result.cases.push_back(std::move(c));
  }

  const std::string md = (std::filesystem::path(o.out_dir) / "metrics.md").string();
  WriteBytesAtomically(md, FormatDemoTable(result));
  result.written.push_back(md);
  nlohmann::json j;
  j["network"] = result.network;
  j["network_name"] = result.network_name;
  j["weights"] = result.weights_summary;
  j["rule"] = result.rule;
  j["cases"] = json_cases;
  const std::string js = (std::filesystem::path(o.out_dir) / "metrics.json").string();
  WriteBytesAtomically(js, j.dump(2) + "\n");
  result.written.push_back(js);
  return result;
}

std::string FormatDemoTable(const DemoResult& result) {
  std::string out;
  for (const DemoCase& c : result.cases) {
    double range = 0;
    for (const auto& s : c.scores)
      if (const RangeErrors* r = FirstRange(s.metrics)) range = r->range_m;
    out += StrCat("### ", c.name, ": ", c.description, "\n\n", c.sparse_points, " sparse points (", c.sparse_summary,
                  "); ground truth < ", Fmt(range, 0), " m\n\n");
    out += "| method | MAE (m) | RMSE (m) | AbsRel | SILog | iMAE (1/m) | δ<1.25 | pixels | time (ms) |\n";
    out += "|---|---|---|---|---|---|---|---|---|\n";
    for (const auto& s : c.scores) {
      const RangeErrors* r = FirstRange(s.metrics);
      const std::string name = s.method + (s.method == c.written_method ? " (written)" : "");
      if (!r) {
        out += "| " + name + " | no valid pixel | | | | | | | |\n";
        continue;
      }
      const DepthErrors& e = r->errors;
      out += StrCat("| ", name, " | ", Fmt(e.mae), " | ", Fmt(e.rmse), " | ", Fmt(e.abs_rel), " | ", Fmt(e.silog),
                    " | ", Fmt(e.imae), " | ", Fmt(e.delta1), " | ", e.num_pixels, " | ", Fmt(s.seconds * 1e3, 0),
                    " |\n");
    }
    out += "\n";
  }
  out += "Rule: " + result.rule + ".\n";
  return out;
}

}  // namespace spade
