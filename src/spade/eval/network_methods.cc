// Network-based DepthMethods for the harness: "ga" (Depth Anything V2 + global alignment: depth = 1/z~),
// "ga-scalemap" (+ the JBF-filtered scale map, the weight-free stage 2: depth = 1/clamp(z~·ε~)) and "spade" (the
// full model with the refinement network). All run at MethodOptions::network_size with SPADE's input path
// (normalise, bilinear to 336x448; points rasterised with int() truncation) and return metric depth at that size;
// the harness upsamples it to the ground truth (bilinear, align_corners true), as the authors' evaluation does.
#include <torch/torch.h>

#include <map>
#include <optional>
#include <string>

#include "spade/eval/methods.h"
#include "spade/geometry/patterns.h"
#include "spade/geometry/sparse_raster.h"
#include "spade/nn/device.h"
#include "spade/nn/preprocess.h"
#include "spade/nn/spade_model.h"
#include "spade/nn/tensor_io.h"
#include "spade/util/check.h"

namespace spade {
namespace {

enum class NetworkStage2 { kAlignmentOnly, kScaleMap, kRefinement };

class NetworkMethod : public DepthMethod {
 public:
  NetworkMethod(NetworkStage2 stage2, const MethodOptions& options)
      : stage2_(stage2), device_(ParseDevice(options.device)) {
    SpadeModelOptions model_options;
    model_options.refinement.input_height = options.network_size.height;
    model_options.refinement.input_width = options.network_size.width;
    model_ = SpadeModel(model_options);
    const auto report = LoadSpadeWeights(*model_, {options.weights, options.backbone});
    SPADE_CHECK(stage2_ != NetworkStage2::kRefinement || report.refinement_loaded,
                "method spade needs the refinement network's weights (--weights SPADE.pt); ",
                options.weights.empty() ? "none given" : options.weights + " has no scale_map_learner.* keys",
                ". Without them use --method ga-scalemap (weight-free stage 2)");
    model_->eval();
    model_->to(device_);
    preprocess_.mode = PreprocessMode::kFixed;
    preprocess_.fixed_size = options.network_size;
  }

  std::string Name() const override {
    switch (stage2_) {
      case NetworkStage2::kAlignmentOnly: return "ga";
      case NetworkStage2::kScaleMap: return "ga-scalemap";
      case NetworkStage2::kRefinement: return "spade";
    }
    return "";
  }

  DepthMap Predict(const EvalFrame& frame) override {
    torch::NoGradGuard no_grad;
    SPADE_CHECK(!frame.rgb.Empty(), "method ", Name(), ": frame ", frame.id, " has no RGB image");
    const auto image = PreprocessImage(frame.rgb, preprocess_).to(device_);
    const auto sparse = RasterizeSparse(frame.sparse, preprocess_.fixed_size, nullptr).to(device_);
    const auto stage1 = model_->backbone()->Forward(image);
    std::optional<LaserCamera> laser;
    if (frame.laser) {
      SPADE_CHECK(frame.intrinsics.has_value(), "method ", Name(), ": frame ", frame.id,
                  " has laser spots but no camera intrinsics");
      const Intrinsics k = frame.intrinsics->ScaledTo(preprocess_.fixed_size);
      laser = LaserCamera{{LaserSpotsIn(frame.sparse, preprocess_.fixed_size)}, k.fx, k.cx, {}};
    }
    const auto out = model_->ForwardFromRelative(stage1.relative.unsqueeze(1), stage1.layers_rn, sparse,
                                                 stage2_ == NetworkStage2::kRefinement, laser ? &*laser : nullptr);
    const at::Tensor depth = stage2_ == NetworkStage2::kAlignmentOnly ? 1.0 / out.ga_inverse : out.depth_m;
    return TensorToDepthMap(depth);
  }

 private:
  NetworkStage2 stage2_;
  c10::Device device_;
  SpadeModel model_{nullptr};
  PreprocessOptions preprocess_;
};

}  // namespace

namespace internal {

void RegisterNetworkMethods(std::map<std::string, DepthMethodFactory>& factories) {
  factories["ga"] = [](const MethodOptions& o) {
    return std::make_unique<NetworkMethod>(NetworkStage2::kAlignmentOnly, o);
  };
  factories["ga-scalemap"] = [](const MethodOptions& o) {
    return std::make_unique<NetworkMethod>(NetworkStage2::kScaleMap, o);
  };
  factories["spade"] = [](const MethodOptions& o) {
    return std::make_unique<NetworkMethod>(NetworkStage2::kRefinement, o);
  };
}

}  // namespace internal
}  // namespace spade
