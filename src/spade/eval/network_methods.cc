// Network-based DepthMethods for the harness: "ga" (Depth Anything V2 + global alignment: depth = 1/z~),
// "ga-scalemap" (+ the JBF-filtered scale map, the weight-free stage 2: depth = 1/clamp(z~·ε~)) and "spade" (the
// full model with the refinement network). Each frame goes through DepthEstimator, the same inference path as
// `spade infer` (precision, threads and device included), at MethodOptions::network_size, and comes back at the
// ground truth's size (bilinear, align_corners true), as the authors' evaluation does. "edge-aware" is the
// network-free path of the same estimator (DepthEstimatorOptions::weight_free): what `spade infer` writes without
// weights. Every method returns σ (DepthEstimate::sigma).
#include <map>
#include <string>
#include <utility>

#include "spade/eval/methods.h"
#include "spade/pipeline/depth_estimator.h"
#include "spade/util/check.h"

namespace spade {
namespace {

class NetworkMethod : public DepthMethod {
 public:
  NetworkMethod(Stage2Method stage2, const MethodOptions& options) : estimator_(EstimatorOptions(stage2, options)) {}

  std::string Name() const override { return Stage2Name(estimator_.stage2()); }

  DepthMap Predict(const EvalFrame& frame) override {
    DepthMap sigma;
    return PredictWithConfidence(frame, &sigma);
  }

  DepthMap PredictWithConfidence(const EvalFrame& frame, DepthMap* sigma_m) override {
    SPADE_CHECK(!frame.rgb.Empty(), "method ", Name(), ": frame ", frame.id, " has no RGB image");
    FrameOptions options;
    options.output_size = frame.gt.size;
    const DepthEstimatorOptions& o = estimator_.options();
    // The weight-free completion takes the two spots as points (it has no relative depth to scale).
    if (frame.laser && !o.weight_free) {
      SPADE_CHECK(frame.intrinsics.has_value(), "method ", Name(), ": frame ", frame.id,
                  " has laser spots but no camera intrinsics");
      options.laser_camera = *frame.intrinsics;
    } else {
      // The harness keeps frames with a point in its own range (up to 18 m); the estimator uses only those in the
      // alignment's (0.1, 12) m and refuses a frame without one: not scorable for this method, not a failure.
      long long usable = 0;
      for (const SparsePoint& p : frame.sparse.points) usable += o.alignment.InValidRange(p.depth_m);
      if (usable == 0) {
        throw FrameNotApplicable(StrCat("no sparse point in (", o.alignment.min_depth_m, ", ",
                                        o.alignment.max_depth_m, ") m, the alignment's range (of ",
                                        frame.sparse.size(), ")"));
      }
    }
    DepthEstimate e = estimator_.Estimate(frame.rgb, frame.sparse, options);
    *sigma_m = std::move(e.sigma);
    return std::move(e.depth);
  }

 private:
  static DepthEstimatorOptions EstimatorOptions(Stage2Method stage2, const MethodOptions& options) {
    DepthEstimatorOptions o;
    o.weight_free = stage2 == Stage2Method::kEdgeAwareCompletion;
    if (!o.weight_free) {
      o.weights_path = options.weights;
      o.backbone_path = options.backbone;
    }
    o.device = options.device;
    o.precision = options.precision;
    o.num_threads = options.num_threads;
    o.stage2 = stage2;
    o.preprocess.mode = PreprocessMode::kFixed;
    o.preprocess.fixed_size = options.network_size;
    return o;
  }

  DepthEstimator estimator_;
};

}  // namespace

namespace internal {

void RegisterNetworkMethods(std::map<std::string, DepthMethodFactory>& factories) {
  for (const Stage2Method stage2 :
       {Stage2Method::kAlignmentOnly, Stage2Method::kFilteredScaleMap, Stage2Method::kRefinement,
        Stage2Method::kEdgeAwareCompletion}) {
    factories[Stage2Name(stage2)] = [stage2](const MethodOptions& o) {
      return std::make_unique<NetworkMethod>(stage2, o);
    };
  }
}

}  // namespace internal
}  // namespace spade
