// Stage 1 alone: Depth Anything V2 Small relative inverse depth for one image (`spade relative`).
#pragma once

#include <memory>
#include <string>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/nn/inference_options.h"
#include "spade/nn/preprocess_options.h"

namespace spade {

struct RelativeDepthOptions {
  std::string backbone_path;     // DA V2 Small checkpoint (.pth or Hugging Face .safetensors)
  std::string device = "cpu";    // "cpu" or "cuda[:N]"
  Precision precision = Precision::kFloat32;
  PreprocessOptions preprocess;  // kOfficial (518, the default of `spade relative`) or kFixed (336x448)
  int num_threads = 0;           // LibTorch CPU threads, at most kMaxCpuThreads (0 = leave LibTorch's setting)
  void Check() const;
};

struct RelativeDepthResult {
  InverseDepthMap at_image;    // relative inverse depth at the image's resolution (bilinear, align_corners true)
  InverseDepthMap at_network;  // at the network input size
  ImageSize network_size;
};

class RelativeDepthEstimator {
 public:
  explicit RelativeDepthEstimator(const RelativeDepthOptions& options);
  ~RelativeDepthEstimator();
  RelativeDepthResult Estimate(const ImageU8& rgb);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace spade
