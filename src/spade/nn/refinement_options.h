// Options of the refinement network (SPEC.md §5), tensor-free so that configuration code (the training config
// parser, its fuzz target) can use them without LibTorch.
#pragma once

#include <cstdint>
#include <vector>

namespace spade {

// Architecture of the refinement network. Defaults are the paper's (and the released weights') configuration.
struct RefinementOptions {
  int64_t input_height = 336;   // network input rows (pixels); fixes the bias-table sizes, any size runs
  int64_t input_width = 448;    // network input columns (pixels)
  int64_t dino_channels = 64;   // channels of each DA V2 layerN_rn map
  int64_t dino_num_maps = 4;    // number of DA V2 maps fused (finest first)
  int64_t dino_fused_channels = 32;  // channels of the fused DINO feature F
  int64_t embed_channels = 16;  // channels of each of the z~ and ε~ embeddings (3x3 conv + ReLU)
  int64_t stem_channels = 64;   // width at full resolution: 2·embed_channels + dino_fused_channels
  int64_t patch_size = 4;       // stage-0 downsample factor (two stride patch_size/2 convs)
  std::vector<int64_t> dims = {96, 128, 256, 512};        // transformer width per stage
  std::vector<int64_t> conv_depths = {1, 1, 2, 2};        // ResNet+CBAM blocks per stage (before downsample)
  std::vector<int64_t> transformer_depths = {1, 1, 2, 2}; // transformer layers per stage (after downsample)
  std::vector<int64_t> heads = {2, 4, 8, 16};             // attention heads per stage
  std::vector<int64_t> groups = {1, 2, 4, 8};             // offset groups per stage (share sampling points)
  std::vector<int64_t> kv_strides = {8, 4, 2, 1};         // offset-network stride: sampling grid = map / stride
  std::vector<int64_t> offset_kernels = {9, 7, 5, 3};     // offset-network depthwise kernel per stage
  double offset_range_factor = -1.0;  // < 0: pos = clamp(ref + offset, -1, 1); >= 0: ref + tanh(offset)·f/(n-1)
  int64_t cbam_ratio = 8;             // channel-attention bottleneck: C -> C/ratio -> C
  int64_t cbam_spatial_kernel = 7;    // spatial-attention conv kernel (odd)
  int64_t mlp_expansion = 4;          // transformer MLP hidden width = expansion·C
  double drop_path_max = 0.2;         // drop-path rates linspace(0, max) over all transformer layers
  double layer_norm_eps = 1e-5;       // every LayerNorm (over channels of NCHW maps)
  double batch_norm_eps = 1e-5;       // BatchNorm of the conv blocks
  double batch_norm_momentum = 0.1;   // BatchNorm running-statistics update rate in train mode
  int64_t decoder_features = 64;      // decoder width at the finest level; level i has features·2^i
  int64_t head_channels = 32;         // head hidden width (output_conv1 out, output_conv in/hidden)
  double scale_offset = 1.0;          // e^ = ReLU(scale_offset + out): the network predicts a correction to 1

  int64_t NumStages() const { return static_cast<int64_t>(dims.size()); }
  // Throws spade::Error naming the first bad field.
  void Check() const;
};

}  // namespace spade
