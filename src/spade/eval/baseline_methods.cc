// The weight-free baselines of geometry/baselines.h as DepthMethods: "nn" (nearest neighbour), "linear"
// (Delaunay linear interpolation) and "guided" (image-guided geodesic propagation). Each rasterises the frame's
// sparse points into MethodOptions::network_size (as SPADE's input path does, sparse_raster.h), densifies there,
// and leaves the upsampling to the ground-truth size to the harness, like a network method.
#include <ATen/ATen.h>

#include <map>
#include <string>
#include <vector>

#include "spade/eval/methods.h"
#include "spade/eval/resize.h"
#include "spade/geometry/baselines.h"
#include "spade/geometry/depth_confidence.h"
#include "spade/geometry/sparse_raster.h"
#include "spade/geometry/tensor_convert.h"

namespace spade {
namespace {

enum class Baseline { kNearest, kLinear, kGuided };

class BaselineMethod : public DepthMethod {
 public:
  BaselineMethod(Baseline kind, const MethodOptions& options) : kind_(kind), size_(options.network_size) {
    nn_.Check();
    linear_.Check();
    guided_.Check();
  }
  std::string Name() const override {
    switch (kind_) {
      case Baseline::kNearest: return "nn";
      case Baseline::kLinear: return "linear";
      case Baseline::kGuided: return "guided";
    }
    return "";
  }
  DepthMap Predict(const EvalFrame& frame) override {
    DepthMap sigma;
    return PredictWithConfidence(frame, &sigma);
  }

  // σ from the support (geometry/depth_confidence.h) at the working size, like the depth.
  DepthMap PredictWithConfidence(const EvalFrame& frame, DepthMap* sigma_m) override {
    const at::Tensor sparse = RasterizeSparse(frame.sparse, size_, nullptr);
    at::Tensor depth;
    switch (kind_) {
      case Baseline::kNearest: depth = NearestNeighbourDepth(sparse, nn_); break;
      case Baseline::kLinear: depth = DelaunayLinearDepth(sparse, linear_); break;
      case Baseline::kGuided: {
        SPADE_CHECK(!frame.rgb.Empty(), "method guided: frame ", frame.id, " has no RGB image");
        const ImageF guide = ResizeBilinearAlignCorners(ToFloatImage(frame.rgb), size_);
        depth = GuidedPropagationDepth(sparse, ImageToTensor(guide), guided_);
        break;
      }
    }
    DepthMap out = TensorToDepthMap(depth);
    const at::Tensor raster = sparse.contiguous();
    const std::vector<float> sparse_values(raster.data_ptr<float>(), raster.data_ptr<float>() + raster.numel());
    std::vector<float> prediction(out.depth_m.size(), 0.0f);
    for (size_t i = 0; i < prediction.size(); ++i) prediction[i] = out.valid[i] ? out.depth_m[i] : 0.0f;
    const std::vector<float> sigma =
        SupportConfidence(sparse_values, size_.height, size_.width, prediction, ConfidenceOptionsFor(Name()));
    *sigma_m = DepthMap(out.size);
    for (size_t i = 0; i < sigma.size(); ++i) {
      if (out.valid[i]) sigma_m->Set(static_cast<int>(i / out.size.width), static_cast<int>(i % out.size.width), sigma[i]);
    }
    return out;
  }

 private:
  Baseline kind_;
  ImageSize size_;
  NearestNeighbourOptions nn_;
  DelaunayInterpolationOptions linear_;
  GuidedPropagationOptions guided_;
};

}  // namespace

namespace internal {

void RegisterBuiltinBaselines(std::map<std::string, DepthMethodFactory>& factories) {
  factories["nn"] = [](const MethodOptions& o) { return std::make_unique<BaselineMethod>(Baseline::kNearest, o); };
  factories["linear"] = [](const MethodOptions& o) { return std::make_unique<BaselineMethod>(Baseline::kLinear, o); };
  factories["guided"] = [](const MethodOptions& o) { return std::make_unique<BaselineMethod>(Baseline::kGuided, o); };
}

}  // namespace internal
}  // namespace spade
