#include "spade/nn/refinement_options.h"

#include <cmath>

#include "spade/util/check.h"

namespace spade {

void RefinementOptions::Check() const {
  SPADE_CHECK(input_height >= 32 && input_width >= 32, "RefinementOptions.input_height/input_width must be >= 32, got ",
              input_height, "x", input_width);
  SPADE_CHECK(dino_channels > 0, "RefinementOptions.dino_channels must be positive");
  SPADE_CHECK(dino_num_maps >= 1, "RefinementOptions.dino_num_maps must be >= 1");
  SPADE_CHECK(dino_fused_channels > 0, "RefinementOptions.dino_fused_channels must be positive");
  SPADE_CHECK(embed_channels > 0, "RefinementOptions.embed_channels must be positive");
  SPADE_CHECK(stem_channels > 0, "RefinementOptions.stem_channels must be positive");
  SPADE_CHECK(patch_size >= 2 && patch_size % 2 == 0, "RefinementOptions.patch_size must be even and >= 2");
  SPADE_CHECK(dims.size() == 4, "RefinementOptions.dims must have 4 entries (the decoder has 4 levels), got ",
              dims.size());
  const size_t n = dims.size();
  SPADE_CHECK(conv_depths.size() == n, "RefinementOptions.conv_depths must have ", n, " entries");
  SPADE_CHECK(transformer_depths.size() == n, "RefinementOptions.transformer_depths must have ", n, " entries");
  SPADE_CHECK(heads.size() == n, "RefinementOptions.heads must have ", n, " entries");
  SPADE_CHECK(groups.size() == n, "RefinementOptions.groups must have ", n, " entries");
  SPADE_CHECK(kv_strides.size() == n, "RefinementOptions.kv_strides must have ", n, " entries");
  SPADE_CHECK(offset_kernels.size() == n, "RefinementOptions.offset_kernels must have ", n, " entries");
  SPADE_CHECK(cbam_ratio > 0, "RefinementOptions.cbam_ratio must be positive");  // before it divides below
  for (size_t i = 0; i < n; ++i) {
    SPADE_CHECK(dims[i] > 0, "RefinementOptions.dims[", i, "] must be positive");
    SPADE_CHECK(conv_depths[i] >= 0, "RefinementOptions.conv_depths[", i, "] must be >= 0");
    SPADE_CHECK(transformer_depths[i] >= 1, "RefinementOptions.transformer_depths[", i, "] must be >= 1");
    SPADE_CHECK(heads[i] > 0 && dims[i] % heads[i] == 0, "RefinementOptions.heads[", i,
                "] must be positive and divide dims[", i, "] = ", dims[i]);
    SPADE_CHECK(groups[i] > 0 && heads[i] % groups[i] == 0, "RefinementOptions.groups[", i,
                "] must be positive and divide heads[", i, "] = ", heads[i]);
    SPADE_CHECK(kv_strides[i] > 0, "RefinementOptions.kv_strides[", i, "] must be positive");
    SPADE_CHECK(offset_kernels[i] > 0, "RefinementOptions.offset_kernels[", i, "] must be positive");
    const int64_t prev = i == 0 ? stem_channels : dims[i - 1];
    SPADE_CHECK(prev % cbam_ratio == 0 || conv_depths[i] == 0, "RefinementOptions.cbam_ratio must divide the ",
                "conv-block width ", prev, " of stage ", i);
  }
  SPADE_CHECK(stem_channels == 2 * embed_channels + dino_fused_channels,
              "RefinementOptions.stem_channels must equal 2*embed_channels + dino_fused_channels");
  SPADE_CHECK(cbam_spatial_kernel > 0 && cbam_spatial_kernel % 2 == 1,
              "RefinementOptions.cbam_spatial_kernel must be odd and positive");
  SPADE_CHECK(mlp_expansion > 0, "RefinementOptions.mlp_expansion must be positive");
  SPADE_CHECK(drop_path_max >= 0.0 && drop_path_max < 1.0, "RefinementOptions.drop_path_max must be in [0, 1)");
  SPADE_CHECK(layer_norm_eps > 0.0, "RefinementOptions.layer_norm_eps must be positive");
  SPADE_CHECK(batch_norm_eps > 0.0, "RefinementOptions.batch_norm_eps must be positive");
  SPADE_CHECK(batch_norm_momentum >= 0.0 && batch_norm_momentum <= 1.0,
              "RefinementOptions.batch_norm_momentum must be in [0, 1]");
  SPADE_CHECK(decoder_features > 0 && decoder_features % 2 == 0,
              "RefinementOptions.decoder_features must be even and positive");
  SPADE_CHECK(head_channels > 0, "RefinementOptions.head_channels must be positive");
  SPADE_CHECK(std::isfinite(scale_offset), "RefinementOptions.scale_offset must be finite");
  SPADE_CHECK(std::isfinite(offset_range_factor), "RefinementOptions.offset_range_factor must be finite");
}

}  // namespace spade
