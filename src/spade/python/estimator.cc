// spade.DepthEstimator, spade.Estimate, spade.Alignment: pipeline/depth_estimator.h from Python.
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "spade/geometry/alignment_options.h"
#include "spade/io/sparse_io.h"
#include "spade/pipeline/depth_estimator.h"
#include "spade/python/bindings.h"
#include "spade/python/numpy_util.h"
#include "spade/util/check.h"

namespace spade::python {

namespace {

// One estimator; calls on it are serialised here (the C++ estimator would let weight-free calls overlap, but the
// arrays handed back are built one call at a time), with the GIL released, so other Python threads (and other
// estimators) run meanwhile.
struct PyDepthEstimator {
  std::unique_ptr<DepthEstimator> estimator;
  std::mutex mutex;
};

// What .estimate returns: the C++ DepthEstimate with its maps as NumPy arrays (moved, not copied).
struct PyEstimate {
  py::object depth;            // HxW float32, metres, NaN invalid
  py::object sigma;            // HxW float32, metres, NaN invalid; None when empty
  py::object network_inverse;  // network-size float32, 1/m (weight-free: the completion's, at its working size)
  py::object relative;         // network-size float32, relative inverse depth (None without networks)
  AlignmentResult alignment;
  std::string stage2;
  py::dict timings;
  long long sparse_pixels = 0;
  long long sparse_dropped = 0;
};

Stage2Method ParseStage2(const std::string& name) {
  for (Stage2Method m : {Stage2Method::kAlignmentOnly, Stage2Method::kFilteredScaleMap, Stage2Method::kRefinement,
                         Stage2Method::kEdgeAwareCompletion})
    if (name == Stage2Name(m)) return m;
  throw py::value_error(
      StrCat("stage2: expected 'ga', 'ga-scalemap', 'spade' or 'edge-aware' (or None for the default), got '", name,
             "'"));
}

py::dict TimingsDict(const StageTimings& t) {
  py::dict d;
  d["preprocess_ms"] = t.preprocess_ms;
  d["backbone_ms"] = t.backbone_ms;
  d["alignment_ms"] = t.alignment_ms;
  d["refinement_ms"] = t.refinement_ms;
  d["postprocess_ms"] = t.postprocess_ms;
  d["total_ms"] = t.total_ms;
  return d;
}

PyEstimate ToPython(DepthEstimate&& e) {
  PyEstimate out;
  out.depth = DepthToArray(std::move(e.depth));
  out.sigma = DepthToArray(std::move(e.sigma));
  out.network_inverse = FloatMapToArray(e.network_inverse.size, std::move(e.network_inverse.values));
  out.relative = FloatMapToArray(e.relative.size, std::move(e.relative.values));
  out.alignment = std::move(e.alignment);
  out.stage2 = Stage2Name(e.stage2);
  out.timings = TimingsDict(e.timings);
  out.sparse_pixels = e.sparse_pixels;
  out.sparse_dropped = e.sparse_dropped;
  return out;
}

std::unique_ptr<PyDepthEstimator> MakeEstimator(const py::object& weights, const py::object& backbone,
                                                const std::string& device, const std::string& precision,
                                                int threads, bool weight_free, const py::object& hashinit_table,
                                                const std::optional<std::string>& stage2,
                                                const py::object& network_size, bool retain_freed_memory,
                                                bool cuda_graphs) {
  DepthEstimatorOptions o;
  o.weights_path = PathArg(weights, "weights", true);
  o.backbone_path = PathArg(backbone, "backbone", true);
  o.hashinit_table = PathArg(hashinit_table, "hashinit_table", true);
  o.weight_free = weight_free;
  if (o.weights_path.empty() && o.backbone_path.empty() && o.hashinit_table.empty() && !weight_free)
    throw py::value_error(
        "DepthEstimator: no weights given: pass weights= (the SPADE checkpoint) and/or backbone= (Depth Anything V2 "
        "Small), hashinit_table= (deterministic test weights), or weight_free=True for the network-free "
        "edge-aware completion (docs/weight-free.md); the method is never chosen for you");
  // The library's own refusal names its C++ fields (random_weights is not a keyword here).
  const bool files = !o.weights_path.empty() || !o.backbone_path.empty();
  if (static_cast<int>(files) + static_cast<int>(!o.hashinit_table.empty()) + static_cast<int>(weight_free) > 1) {
    std::string given;
    for (const auto& [name, on] : {std::pair<const char*, bool>{"weights=/backbone=", files},
                                   {"hashinit_table=", !o.hashinit_table.empty()}, {"weight_free=True", weight_free}})
      if (on) given += (given.empty() ? "" : " and ") + std::string(name);
    throw py::value_error(StrCat("DepthEstimator: ", given, " choose different methods: give one of weight files "
                                 "(weights=, backbone=), hashinit_table= or weight_free=True"));
  }
  if (threads < 0 || threads > kMaxCpuThreads)
    throw py::value_error(StrCat("threads: expected 0..", kMaxCpuThreads, " (0 = leave LibTorch's setting), got ",
                                 threads));
  o.device = device;
  o.precision = ParsePrecision(precision);
  o.num_threads = threads;
  o.retain_freed_memory = retain_freed_memory;
  o.cuda_graphs = cuda_graphs;
  if (stage2) o.stage2 = ParseStage2(*stage2);
  if (const auto size = SizeArg(network_size, "network_size")) o.preprocess.fixed_size = *size;
  auto out = std::make_unique<PyDepthEstimator>();
  {
    py::gil_scoped_release release;  // loading checkpoints takes seconds
    out->estimator = std::make_unique<DepthEstimator>(o);
  }
  return out;
}

// The command line's sanity checks of sparse points (io/sparse_io.h) as Python UserWarnings: point rows whose
// coordinates do not look like pixels of their frame (FLSea's 240x320 CSVs without frame=), depths outside the
// alignment's range (millimetres for metres; both modes use only the depths in that range).
void WarnAboutPoints(const py::object& points, const SparsePoints& sparse, ImageSize image, const std::string& name) {
  const auto a = py::reinterpret_borrow<py::array>(points);
  const bool rows = a.ndim() == 2 && a.shape(1) == 3;  // rows in a caller's frame (a sparse depth map is its own)
  const GlobalAlignmentOptions range;
  const InMemoryPointsCheck check = CheckPointsForImage(sparse, image, SparseReadReport::HintSyntax::kPython,
                                                        /*own_frame=*/!rows, range.min_depth_m, range.max_depth_m);
  // Rows in a frame= of their own: the rule of sparse depth maps (and of spade infer --sparse-frame); frame=(W, H)
  // for (H, W) dropped a quarter of FLSea's points and stretched the rest, silently.
  if (rows && (check.fit == FrameFit::kTransposed || check.fit == FrameFit::kIncompatible)) {
    throw py::value_error(StrCat(name, ": ", check.fit_message, ": give frame=(height, width), the frame the points "
                                 "were measured in"));
  }
  for (const std::string& w : check.warnings) {
    const std::string text = name + ": " + w;
    if (PyErr_WarnEx(PyExc_UserWarning, text.c_str(), 1) != 0) throw py::error_already_set();  // filter "error"
  }
}

PyEstimate Estimate(PyDepthEstimator& self, const py::object& rgb, const py::object& points, const py::object& frame,
                    const py::object& output_size) {
  const ImageU8 image = ImageFromArray(rgb, "rgb");
  const SparsePoints sparse = PointsFromArray(points, "points", SizeArg(frame, "frame"), image.size);
  WarnAboutPoints(points, sparse, image.size, "points");
  FrameOptions options;
  if (const auto size = SizeArg(output_size, "output_size")) options.output_size = *size;
  DepthEstimate e;
  {
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(self.mutex);
    e = self.estimator->Estimate(image, sparse, options);
  }
  return ToPython(std::move(e));
}

std::vector<PyEstimate> EstimateBatch(PyDepthEstimator& self, const py::sequence& rgbs, const py::sequence& points,
                                      const py::object& frames, const py::object& output_size) {
  const size_t n = py::len(rgbs);
  if (py::len(points) != n)
    throw py::value_error(StrCat("points: expected one entry per image (", n, "), got ", py::len(points)));
  if (!frames.is_none() && (!py::isinstance<py::sequence>(frames) || py::len(frames) != n))
    throw py::value_error(StrCat("frames: expected None or one (height, width) / None per image (", n, ")"));
  std::vector<ImageU8> images;
  std::vector<SparsePoints> sparse;
  for (size_t i = 0; i < n; ++i) {
    const std::string rgb_name = StrCat("rgb[", i, "]"), points_name = StrCat("points[", i, "]");
    const std::string frame_name = StrCat("frames[", i, "]");
    images.push_back(ImageFromArray(rgbs[i], rgb_name.c_str()));
    const py::object frame = frames.is_none() ? py::none() : py::object(frames[py::int_(i)]);
    sparse.push_back(PointsFromArray(points[i], points_name.c_str(), SizeArg(frame, frame_name.c_str()),
                                     images.back().size));
    WarnAboutPoints(points[i], sparse.back(), images.back().size, points_name);
  }
  std::vector<FrameOptions> options(n);
  if (const auto size = SizeArg(output_size, "output_size"))
    for (auto& o : options) o.output_size = *size;
  std::vector<DepthEstimate> estimates;
  {
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(self.mutex);
    estimates = self.estimator->EstimateBatch(images, sparse, options);
  }
  std::vector<PyEstimate> out;
  for (auto& e : estimates) out.push_back(ToPython(std::move(e)));
  return out;
}

py::dict AlignmentDict(const AlignmentResult& a) {
  py::dict d;
  d["mode"] = AlignmentModeName(a.mode);
  d["scale"] = a.scale;
  d["shift"] = a.shift;
  d["points_used"] = a.points_used;
  d["rejected_range"] = a.rejected_range;
  d["rejected_zero_relative"] = a.rejected_zero_relative;
  d["robust_outliers"] = a.robust_outliers;
  d["reason"] = a.reason;
  return d;
}

std::string EstimateRepr(const PyEstimate& e) {
  std::string size = "empty";
  long long valid = 0, pixels = 0;
  if (!e.depth.is_none()) {
    const auto a = py::reinterpret_borrow<py::array_t<float>>(e.depth);
    size = StrCat(a.shape(0), "x", a.shape(1));
    pixels = a.size();
    for (py::ssize_t i = 0; i < a.size(); ++i) valid += std::isnan(a.data()[i]) ? 0 : 1;
  }
  return StrCat("<spade.Estimate depth ", size, " (", valid, " of ", pixels, " pixels valid), stage2 '", e.stage2,
                "', alignment ", AlignmentModeName(e.alignment.mode), ", ", e.sparse_pixels, " sparse pixels, ",
                py::cast<double>(e.timings["total_ms"]), " ms>");
}

}  // namespace

void BindEstimator(py::module_& m) {
  py::class_<AlignmentResult>(m, "Alignment",
                              "Global alignment of the relative depth to the sparse points (SPEC §3): "
                              "z~ = scale·z + shift (inverse depth, 1/m).")
      .def_property_readonly(
          "mode", [](const AlignmentResult& a) { return AlignmentModeName(a.mode); },
          "'affine', 'scale-only' or 'laser'; 'none' in the weight-free mode (nothing aligned). A frame without a "
          "usable point raises spade.Error instead of returning a depth without metric scale")
      .def_readonly("scale", &AlignmentResult::scale, "s, (1/m) per unit of relative inverse depth")
      .def_readonly("shift", &AlignmentResult::shift, "t, 1/m")
      .def_readonly("points_used", &AlignmentResult::points_used,
                    "valid sparse points in the fit (min_depth < d < max_depth)")
      .def_readonly("rejected_range", &AlignmentResult::rejected_range,
                    "non-empty sparse pixels outside the depth range or not finite")
      .def_readonly("rejected_zero_relative", &AlignmentResult::rejected_zero_relative,
                    "valid points with relative depth <= 0")
      .def_readonly("robust_outliers", &AlignmentResult::robust_outliers, "robust mode: points with zero weight")
      .def_readonly("reason", &AlignmentResult::reason, "what was done and why (may be empty)")
      .def("as_dict", &AlignmentDict, "The fields above as a dict.")
      .def("__repr__", [](const AlignmentResult& a) {
        return StrCat("<spade.Alignment ", AlignmentModeName(a.mode), " scale ", a.scale, " shift ", a.shift,
                      " (1/m), ", a.points_used, " points", a.reason.empty() ? "" : ": " + a.reason, ">");
      });

  py::class_<PyEstimate>(m, "Estimate", "The result of DepthEstimator.estimate for one frame.")
      .def_readonly("depth", &PyEstimate::depth,
                    "HxW float32 metric depth, metres, at the output size (default: the image's); NaN where invalid")
      .def_readonly("confidence", &PyEstimate::sigma,
                    "HxW float32 per-pixel standard deviation sigma of depth, metres (NaN where invalid); None when "
                    "the pipeline gave none")
      .def_readonly("sigma", &PyEstimate::sigma, "The same array as confidence (sigma, metres).")
      .def_readonly("network_inverse", &PyEstimate::network_inverse,
                    "z^ at the network size, float32 1/m (weight-free mode: the completion's inverse depth at its "
                    "working size, 0 where it has none)")
      .def_readonly("relative", &PyEstimate::relative,
                    "Depth Anything's relative inverse depth at the network size, float32, unitless (None in "
                    "weight-free mode)")
      .def_readonly("alignment", &PyEstimate::alignment, "spade.Alignment: mode, scale, shift, points used, reason")
      .def_readonly("stage2", &PyEstimate::stage2,
                    "what ran after alignment: 'spade', 'ga-scalemap', 'ga', 'edge-aware'")
      .def_readonly("timings", &PyEstimate::timings,
                    "dict of wall-clock milliseconds: preprocess_ms, backbone_ms, alignment_ms, refinement_ms, "
                    "postprocess_ms, total_ms (the C++ call; a batch's estimates carry the batch's times)")
      .def_readonly("sparse_pixels", &PyEstimate::sparse_pixels, "non-empty pixels of the rasterised sparse map")
      .def_readonly("sparse_dropped", &PyEstimate::sparse_dropped,
                    "points outside the frame or invalid during rasterisation")
      .def("__repr__", &EstimateRepr);

  py::class_<PyDepthEstimator>(m, "DepthEstimator",
                               "Metric depth from one RGB image + sparse metric depth points (the C++ "
                               "spade::DepthEstimator).")
      .def(py::init(&MakeEstimator), py::arg("weights") = py::none(), py::arg("backbone") = py::none(),
           py::arg("device") = "cpu", py::arg("precision") = "fp32", py::arg("threads") = 0,
           py::arg("weight_free") = false, py::arg("hashinit_table") = py::none(),
           py::arg("stage2") = py::none(), py::arg("network_size") = py::none(),
           py::arg("retain_freed_memory") = false, py::arg("cuda_graphs") = false,
           R"doc(Loads the networks (strictly: errors name missing or misshaped keys).

weights: the SPADE checkpoint (full model or refinement only); backbone: the Depth Anything V2 Small checkpoint
  when weights lacks it. hashinit_table: the key table of shared/fixtures/spade_keys.tsv, giving deterministic
  synthetic weights (tests, benchmarks). weight_free=True: no network at all, the edge-aware completion of the
  points with the image as guide (docs/weight-free.md). Exactly one of these must be chosen; with none,
  ValueError (the method is never picked for you).
device: "cpu" or "cuda[:N]". precision: "fp32", "bf16" or "fp16" (networks only).
threads: > 0 sets LibTorch's intra-op threads for the whole process; 0 leaves them.
stage2: None (default: 'spade' with refinement weights, else 'ga-scalemap'; 'edge-aware' when weight_free),
  'ga', 'ga-scalemap', 'spade'.
network_size: (height, width) of the network input, pixels (default (336, 448), SPADE's size).
retain_freed_memory: keep freed memory in the process (faster repeated frames on CPU; process-wide).
cuda_graphs: on CUDA, replay both networks from CUDA graphs captured at the first frame of each batch size
  (same results as the eager path, fewer kernel launches); cuda_graph_status says what was captured.)doc")
      .def("estimate", &Estimate, py::arg("rgb"), py::arg("points"), py::arg("frame") = py::none(),
           py::arg("output_size") = py::none(),
           R"doc(Metric depth of one frame. Releases the GIL while it runs.

rgb: HxWx3 uint8 C-contiguous array, RGB order.
points: an Nx3 float32/float64 array of (row, column, depth in metres), corner-origin pixel coordinates of the
  frame `frame` = (height, width) (default: the image's size; FLSea's CSVs: (240, 320)); or an H'xW' float32
  sparse depth map in metres (0 = empty; H', W' >= 8, as an array with 3 columns is read as points), which is its own
  frame, a point at each non-empty pixel's centre. NaN / inf values raise ValueError.
output_size: (height, width) of the returned maps (default: the image's size).
Returns a spade.Estimate (depth and confidence in metres, NaN where invalid).)doc")
      .def("estimate_batch", &EstimateBatch, py::arg("rgbs"), py::arg("points"), py::arg("frames") = py::none(),
           py::arg("output_size") = py::none(),
           "The same for a batch run through the networks together: lists of images and of points (each as in "
           "estimate), frames None or one (height, width) / None per image. Returns a list of spade.Estimate, each "
           "carrying the batch's timings with the networks (its own in weight-free mode).")
      .def_property_readonly(
          "stage2", [](const PyDepthEstimator& self) { return Stage2Name(self.estimator->stage2()); },
          "the stage 2 every frame runs: 'spade', 'ga-scalemap', 'ga' or 'edge-aware'")
      .def_property_readonly(
          "weights_summary",
          [](const PyDepthEstimator& self) { return TextWithPaths(self.estimator->WeightsSummary()); },
          "which file gave which part")
      .def_property_readonly(
          "has_refinement", [](const PyDepthEstimator& self) { return self.estimator->HasRefinement(); },
          "whether refinement weights are loaded")
      .def_property_readonly(
          "network_size",
          [](const PyDepthEstimator& self) {
            const ImageSize s = self.estimator->options().preprocess.fixed_size;
            return py::make_tuple(s.height, s.width);
          },
          "(height, width) of the network input, pixels")
      .def_property_readonly(
          "device", [](const PyDepthEstimator& self) { return self.estimator->options().device; }, "the device")
      .def_property_readonly(
          "cuda_graph_status", [](const PyDepthEstimator& self) { return self.estimator->CudaGraphStatus(); },
          "with cuda_graphs: one line per network and batch size (captured, replays, or why eager); else ''")
      .def("__repr__", [](const PyDepthEstimator& self) {
        return StrCat("<spade.DepthEstimator ", Stage2Name(self.estimator->stage2()), " on ",
                      self.estimator->options().device, ": ", self.estimator->WeightsSummary(), ">");
      });
}

}  // namespace spade::python
