// SPADE's refinement network (stage 2, the authors' `SMLDeformableAttention`, SPEC.md §5): from the globally
// aligned inverse depth z~, the densified scale-correction map ε~ and the four Depth Anything V2 `layerN_rn` maps
// it predicts a per-pixel scale map
//
//   e^ = ReLU(1 + Net(z~, ε~, Fuse(layer1_rn .. layer4_rn)))      (no unit; z^ = clamp(z~·e^, 1/12, 10) in 1/m)
//
// Net = input embeddings → 4-stage encoder (ResNet+CBAM conv blocks, a strided downsample, DAT++-style
// transformer layers with deformable attention) → DPT-style decoder → head. Submodules are registered under the
// authors' state_dict names without the `scale_map_learner.` prefix (the full model registers this module as
// `scale_map_learner`), so named_parameters() and named_buffers() list exactly the 344 `scale_map_learner.*`
// keys of fixtures/spade_keys.tsv, including the 17 alias keys: `encoder.patch_proj` is also
// `encoder.big_blocks.0.1`, and `encoder.down_projs.i` is also `encoder.big_blocks.(i+1).(1 | 2)` (the same
// module registered twice, as in the authors' code). parameters() therefore repeats those tensors; use
// UniqueParameters() for an optimiser. 29,356,547 parameter values counting each once.
#pragma once

#include <ATen/core/Tensor.h>
#include <torch/nn/module.h>
#include <torch/nn/pimpl.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "spade/nn/refinement_options.h"

namespace spade {

namespace refinement_detail {
class DinoFusionImpl;
class EncoderImpl;
class DecoderImpl;

// Deformable attention's relative-position bias on the CPU, for tests (refinement.cc explains the method):
// table [heads, 2h−1, 2w−1], pos [B·groups, Hk, Wk, 2] key positions (y, x) in normalised [-1, 1] coordinates.
// Returns bias[b·heads + head, key, i·w + x] = bilinear(table[head], (q − pos_key)/2) with q the (i, x) query of
// an h x w grid (align_corners true) as float32, or an undefined tensor when the sizes differ from the table's
// or a position leaves [-1, 1] (then grid_sample is used).
at::Tensor ShiftedWindowBias(const at::Tensor& table, const at::Tensor& pos, int64_t batch, int64_t groups, int64_t h,
                             int64_t w);
}  // namespace refinement_detail

class RefinementNetImpl : public torch::nn::Module {
 public:
  explicit RefinementNetImpl(const RefinementOptions& options = {});

  // ga_inverse: z~ [B, 1, H, W] (1/m); scale_filtered: ε~ [B, 1, H, W] (no unit); relative_layers: the four DA V2
  // maps layer1_rn .. layer4_rn, [B, 64, h_i, w_i] (any sizes; at 336x448 input 96x128, 48x64, 24x32, 12x16).
  // Returns the scale map e^ = ReLU(1 + Net(...)) [B, 1, H, W]. Throws spade::Error on wrong shapes, dtypes or
  // devices, or an input so small that a transformer stage has fewer than 2 rows or columns.
  at::Tensor forward(const at::Tensor& ga_inverse, const at::Tensor& scale_filtered,
                     const std::vector<at::Tensor>& relative_layers);

  // DINO feature fusion (SPEC §5): f = layer4; for the next finer map m: f = conv1x1([m, up(f)]) (bilinear,
  // align_corners false); then bilinear to output_size and a 3x3 conv to 32 channels. output_size empty: the
  // options' input size. Returns [B, 32, H, W].
  at::Tensor FuseDinoFeatures(const std::vector<at::Tensor>& relative_layers,
                              std::vector<int64_t> output_size = {});

  // forward() from an already fused DINO feature fused: [B, 32, H, W].
  at::Tensor ForwardFromFused(const at::Tensor& ga_inverse, const at::Tensor& scale_filtered,
                              const at::Tensor& fused);

  // The four encoder stage outputs ([B, 96, H/4, W/4] .. [B, 512, ceil(H/32), ceil(W/32)]), for debugging
  // against fixtures/spade_stats.json.
  std::vector<at::Tensor> EncoderStages(const at::Tensor& ga_inverse, const at::Tensor& scale_filtered,
                                        const at::Tensor& fused);

  // Re-initialises for training from scratch (SPEC §5): encoder convs kaiming-normal (fan-in, gain √2) with
  // zero biases, bias tables normal(0, 0.01) truncated at ±2, norms weight 1 / bias 0; the decoder and fusion
  // keep LibTorch's default initialisation (as the reference keeps PyTorch's). Called by the constructor.
  void ResetParameters();

  const RefinementOptions& options() const { return options_; }

 private:
  void CheckInputs(const at::Tensor& ga_inverse, const at::Tensor& scale_filtered,
                   const at::Tensor& fused) const;

  RefinementOptions options_;
  std::shared_ptr<refinement_detail::EncoderImpl> encoder_;
  std::shared_ptr<refinement_detail::DecoderImpl> scratch_;
  std::shared_ptr<refinement_detail::DinoFusionImpl> fusion_;
};
TORCH_MODULE(RefinementNet);

// The module's parameters with tensors that are registered under several names (aliases) listed once, in
// named_parameters() order. For optimisers and parameter counts.
std::vector<at::Tensor> UniqueParameters(const torch::nn::Module& module);
// Sum of numel() over UniqueParameters(module).
int64_t CountUniqueParameters(const torch::nn::Module& module);

}  // namespace spade
