#include "spade/pipeline/depth_estimator.h"

#include <torch/torch.h>

#include <chrono>

#include "spade/geometry/sparse_raster.h"
#include "spade/nn/device.h"
#include "spade/nn/spade_model.h"
#include "spade/nn/tensor_io.h"
#include "spade/util/check.h"

namespace spade {

void DepthEstimatorOptions::Check() const {
  SPADE_CHECK(num_threads >= 0, "DepthEstimatorOptions.num_threads must be >= 0, got ", num_threads);
  preprocess.Check();
  ParseDevice(device);
}

struct DepthEstimator::Impl {
  DepthEstimatorOptions options;
  torch::Device device{torch::kCPU};
  SpadeModel model{nullptr};
  SpadeWeightsReport weights;
};

DepthEstimator::DepthEstimator(const DepthEstimatorOptions& options) : impl_(std::make_unique<Impl>()) {
  options.Check();
  impl_->options = options;
  impl_->device = ParseDevice(options.device);
  if (options.num_threads > 0) torch::set_num_threads(options.num_threads);
  SpadeModelOptions model_options;
  model_options.refinement.input_height = options.preprocess.fixed_size.height;
  model_options.refinement.input_width = options.preprocess.fixed_size.width;
  impl_->model = SpadeModel(model_options);
  impl_->weights = LoadSpadeWeights(*impl_->model, {options.weights_path, options.backbone_path});
  impl_->model->eval();
  impl_->model->to(impl_->device);
  const auto dtype = NetworkDtype(options.precision, impl_->device);
  impl_->model->backbone()->to(dtype);
  impl_->model->refinement()->to(dtype);
}

DepthEstimator::~DepthEstimator() = default;

bool DepthEstimator::HasRefinement() const { return impl_->weights.refinement_loaded; }
const DepthEstimatorOptions& DepthEstimator::options() const { return impl_->options; }

std::string DepthEstimator::WeightsSummary() const {
  std::string s = "Depth Anything V2 from " + impl_->weights.backbone_source;
  s += HasRefinement() ? "; refinement network from " + impl_->weights.refinement_source
                       : "; no refinement weights: stage 2 is GA + filtered scale map";
  return s;
}

DepthEstimate DepthEstimator::Estimate(const ImageU8& rgb, const SparsePoints& sparse) {
  torch::NoGradGuard no_grad;
  auto& model = impl_->model;
  const auto& device = impl_->device;
  using Clock = std::chrono::steady_clock;
  auto mark = Clock::now();
  const auto start = mark;
  auto lap = [&]() {
    SynchronizeDevice(device);
    const auto now = Clock::now();
    const double ms = std::chrono::duration<double, std::milli>(now - mark).count();
    mark = now;
    return ms;
  };
  DepthEstimate estimate;

  // 1. Image → normalised tensor at the network size; sparse points → raster at the same size.
  const auto backbone_dtype = model->backbone()->parameters().front().scalar_type();
  const auto image = PreprocessImage(rgb, impl_->options.preprocess).to(device, backbone_dtype);
  const ImageSize net_size{static_cast<int>(image.size(2)), static_cast<int>(image.size(3))};
  RasterStats raster;
  const auto sparse_m = RasterizeSparse(sparse, net_size, &raster).to(device);
  estimate.sparse_pixels = raster.written - raster.overwritten;
  estimate.sparse_dropped = raster.dropped_outside + raster.dropped_invalid;
  estimate.timings.preprocess_ms = lap();

  // 2. Relative inverse depth and the four DPT maps.
  const auto stage1 = model->backbone()->Forward(image);
  estimate.timings.backbone_ms = lap();

  // 3-5. Alignment, scale map, filter, refinement (or the weight-free stage 2), clamp.
  const bool refine = HasRefinement();
  const auto out = model->ForwardFromRelative(stage1.relative.unsqueeze(1), stage1.layers_rn, sparse_m, refine);
  const double after_backbone_ms = lap();
  estimate.timings.alignment_ms = after_backbone_ms;  // split below when the network ran
  estimate.alignment = out.alignment.front();
  estimate.stage2 = refine ? "refinement network" : "GA + filtered scale map (no refinement weights)";

  // 6. Metric depth at the image resolution (the metric map is upsampled, as the authors' evaluation does).
  const auto depth_full = ResizeAlignCorners(out.depth_m, rgb.size);
  estimate.depth = TensorToDepthMap(depth_full);
  estimate.network_inverse = TensorToInverseDepth(out.inverse, /*metric=*/true);
  estimate.relative = TensorToInverseDepth(out.relative, /*metric=*/false);
  estimate.timings.postprocess_ms = lap();
  if (refine) {
    estimate.timings.refinement_ms = out.refinement_ms;
    estimate.timings.alignment_ms = std::max(0.0, after_backbone_ms - out.refinement_ms);
  }
  estimate.timings.total_ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  return estimate;
}

}  // namespace spade
