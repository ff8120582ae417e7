#include "spade/nn/inference_options.h"

#include "spade/util/check.h"

namespace spade {

Precision ParsePrecision(const std::string& name) {
  if (name == "fp32" || name == "float32") return Precision::kFloat32;
  if (name == "bf16" || name == "bfloat16") return Precision::kBFloat16;
  if (name == "fp16" || name == "float16") return Precision::kFloat16;
  SPADE_THROW("unknown precision '", name, "' (use fp32, bf16 or fp16)");
}

const char* PrecisionName(Precision precision) {
  switch (precision) {
    case Precision::kFloat32: return "fp32";
    case Precision::kBFloat16: return "bf16";
    case Precision::kFloat16: return "fp16";
  }
  return "?";
}

const char* Stage2Name(Stage2Method method) {
  switch (method) {
    case Stage2Method::kAlignmentOnly: return "ga";
    case Stage2Method::kFilteredScaleMap: return "ga-scalemap";
    case Stage2Method::kRefinement: return "spade";
    case Stage2Method::kEdgeAwareCompletion: return "edge-aware";
  }
  return "?";
}

const char* Stage2Description(Stage2Method method) {
  switch (method) {
    case Stage2Method::kAlignmentOnly: return "global alignment only";
    case Stage2Method::kFilteredScaleMap: return "GA + filtered scale map (weight-free)";
    case Stage2Method::kRefinement: return "refinement network";
    case Stage2Method::kEdgeAwareCompletion: return "no network: edge-aware image-guided completion (weight-free)";
  }
  return "?";
}

}  // namespace spade
