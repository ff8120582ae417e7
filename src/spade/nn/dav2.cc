#include "spade/nn/dav2.h"

#include <torch/torch.h>

#include <cmath>

#include "spade/nn/device.h"
#include "spade/util/check.h"

namespace spade {
namespace F = torch::nn::functional;

void DepthAnythingOptions::Check() const {
  SPADE_CHECK(patch_size > 0, "DepthAnythingOptions.patch_size must be positive");
  SPADE_CHECK(embed_dim > 0 && num_heads > 0 && embed_dim % num_heads == 0,
              "DepthAnythingOptions.embed_dim must be a positive multiple of num_heads");
  SPADE_CHECK(num_blocks > 0, "DepthAnythingOptions.num_blocks must be positive");
  SPADE_CHECK(tap_blocks.size() == 4, "DepthAnythingOptions.tap_blocks must name 4 blocks");
  for (int b : tap_blocks) {
    SPADE_CHECK(b >= 0 && b < num_blocks, "DepthAnythingOptions.tap_blocks: block ", b, " does not exist");
  }
  SPADE_CHECK(out_channels.size() == 4, "DepthAnythingOptions.out_channels must have 4 entries");
  SPADE_CHECK(features > 0 && mlp_hidden > 0 && pos_embed_grid > 0, "DepthAnythingOptions: sizes must be positive");
}

namespace {

// A parameter-only holder so nested state_dict names (`attn.qkv`, `ls1.gamma`) match the official ones.
std::shared_ptr<torch::nn::Module> Holder(torch::nn::Module& parent, const std::string& name) {
  return parent.register_module(name, std::make_shared<torch::nn::Module>());
}

torch::nn::Conv2d Conv(int in, int out, int kernel, int stride, int padding, bool bias) {
  return torch::nn::Conv2d(
      torch::nn::Conv2dOptions(in, out, kernel).stride(stride).padding(padding).bias(bias));
}

}  // namespace

VitBlockImpl::VitBlockImpl(const DepthAnythingOptions& o) : num_heads_(o.num_heads) {
  const int c = o.embed_dim;
  norm1_ = register_module("norm1", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c}).eps(o.layer_norm_eps)));
  auto attn = Holder(*this, "attn");
  qkv_ = attn->register_module("qkv", torch::nn::Linear(c, 3 * c));
  proj_ = attn->register_module("proj", torch::nn::Linear(c, c));
  ls1_gamma_ = Holder(*this, "ls1")->register_parameter("gamma", torch::ones({c}));
  norm2_ = register_module("norm2", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c}).eps(o.layer_norm_eps)));
  auto mlp = Holder(*this, "mlp");
  fc1_ = mlp->register_module("fc1", torch::nn::Linear(c, o.mlp_hidden));
  fc2_ = mlp->register_module("fc2", torch::nn::Linear(o.mlp_hidden, c));
  ls2_gamma_ = Holder(*this, "ls2")->register_parameter("gamma", torch::ones({c}));
}

at::Tensor VitBlockImpl::forward(const at::Tensor& x) {
  const int64_t b = x.size(0), n = x.size(1), c = x.size(2);
  const int64_t head_dim = c / num_heads_;
  // qkv output is laid out [3][heads][head_dim].
  auto qkv = qkv_(norm1_(x)).reshape({b, n, 3, num_heads_, head_dim}).permute({2, 0, 3, 1, 4});
  auto y = ScaledDotProductAttention(qkv[0], qkv[1], qkv[2], 1.0 / std::sqrt(static_cast<double>(head_dim)))
               .transpose(1, 2)
               .reshape({b, n, c});
  auto h = x + proj_(y) * ls1_gamma_;
  return h + fc2_(F::gelu(fc1_(norm2_(h)))) * ls2_gamma_;
}

ResidualConvUnitImpl::ResidualConvUnitImpl(int channels) {
  conv1_ = register_module("conv1", Conv(channels, channels, 3, 1, 1, true));
  conv2_ = register_module("conv2", Conv(channels, channels, 3, 1, 1, true));
}

at::Tensor ResidualConvUnitImpl::forward(const at::Tensor& x) {
  return x + conv2_(torch::relu(conv1_(torch::relu(x))));
}

FeatureFusionBlockImpl::FeatureFusionBlockImpl(int channels, int out_channels) {
  rcu1_ = register_module("resConfUnit1", ResidualConvUnit(channels));
  rcu2_ = register_module("resConfUnit2", ResidualConvUnit(channels));
  out_conv_ = register_module("out_conv", Conv(channels, out_channels, 1, 1, 0, true));
}

at::Tensor FeatureFusionBlockImpl::forward(const at::Tensor& x, const at::Tensor& skip, at::IntArrayRef size) {
  at::Tensor out = skip.defined() ? x + rcu1_(skip) : x;
  out = rcu2_(out);
  out = F::interpolate(out, F::InterpolateFuncOptions()
                                .size(std::vector<int64_t>(size.begin(), size.end()))
                                .mode(torch::kBilinear)
                                .align_corners(true));
  return out_conv_(out);
}

DepthAnythingV2Impl::DepthAnythingV2Impl(const DepthAnythingOptions& options) : options_(options) {
  options_.Check();
  const int c = options_.embed_dim;
  const int grid = options_.pos_embed_grid;
  auto pretrained = Holder(*this, "pretrained");
  pretrained_ = pretrained.get();
  cls_token_ = pretrained->register_parameter("cls_token", torch::zeros({1, 1, c}));
  pos_embed_ = pretrained->register_parameter("pos_embed", torch::zeros({1, 1 + grid * grid, c}));
  // Used only for masked pre-training; kept so the official checkpoint loads strictly.
  mask_token_ = pretrained->register_parameter("mask_token", torch::zeros({1, c}));
  patch_proj_ = Holder(*pretrained, "patch_embed")
                    ->register_module("proj", Conv(3, c, options_.patch_size, options_.patch_size, 0, true));
  blocks_ = pretrained->register_module("blocks", torch::nn::ModuleList());
  for (int i = 0; i < options_.num_blocks; ++i) blocks_->push_back(VitBlock(options_));
  norm_ = pretrained->register_module(
      "norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({c}).eps(options_.layer_norm_eps)));

  auto head = Holder(*this, "depth_head");
  const auto& oc = options_.out_channels;
  projects_ = head->register_module("projects", torch::nn::ModuleList());
  for (int i = 0; i < 4; ++i) projects_->push_back(Conv(c, oc[i], 1, 1, 0, true));
  resize_layers_ = head->register_module("resize_layers", torch::nn::ModuleList());
  resize_layers_->push_back(
      torch::nn::ConvTranspose2d(torch::nn::ConvTranspose2dOptions(oc[0], oc[0], 4).stride(4)));
  resize_layers_->push_back(
      torch::nn::ConvTranspose2d(torch::nn::ConvTranspose2dOptions(oc[1], oc[1], 2).stride(2)));
  resize_layers_->push_back(torch::nn::Identity());
  resize_layers_->push_back(Conv(oc[3], oc[3], 3, 2, 1, true));
  auto scratch = Holder(*head, "scratch");
  const int f = options_.features;
  for (int i = 0; i < 4; ++i) {
    layer_rn_[i] = scratch->register_module("layer" + std::to_string(i + 1) + "_rn", Conv(oc[i], f, 3, 1, 1, false));
  }
  for (int i = 0; i < 4; ++i) {
    refinenet_[i] = scratch->register_module("refinenet" + std::to_string(i + 1), FeatureFusionBlock(f, f));
  }
  output_conv1_ = scratch->register_module("output_conv1", Conv(f, f / 2, 3, 1, 1, true));
  output_conv2_ = scratch->register_module(
      "output_conv2", torch::nn::Sequential(Conv(f / 2, 32, 3, 1, 1, true), torch::nn::ReLU(),
                                            Conv(32, 1, 1, 1, 0, true), torch::nn::ReLU()));
}

at::Tensor DepthAnythingV2Impl::PositionEmbedding(int patches_h, int patches_w) {
  const int grid = options_.pos_embed_grid;
  if (patches_h == grid && patches_w == grid) return pos_embed_;
  const PosCacheKey key{patches_h, patches_w, pos_embed_.data_ptr(), pos_embed_._version()};
  if (!pos_embed_.requires_grad() || !torch::GradMode::is_enabled()) {
    auto it = pos_cache_.find(key);
    if (it != pos_cache_.end()) return it->second;
  }
  const int64_t c = pos_embed_.size(2);
  auto pos = pos_embed_.to(torch::kFloat32);
  auto cls = pos.slice(1, 0, 1);
  auto patch = pos.slice(1, 1).reshape({1, grid, grid, c}).permute({0, 3, 1, 2});
  // DINOv2 passes scale factors, not a size: the kernel maps coordinates with these exact scales.
  const double sh = (patches_h + options_.interpolate_offset) / grid;
  const double sw = (patches_w + options_.interpolate_offset) / grid;
  auto resized = at::upsample_bicubic2d(patch, {patches_h, patches_w}, /*align_corners=*/false, sh, sw);
  auto out = torch::cat({cls, resized.permute({0, 2, 3, 1}).reshape({1, -1, c})}, 1).to(pos_embed_.dtype());
  if (!pos_embed_.requires_grad() || !torch::GradMode::is_enabled()) {
    pos_cache_.clear();  // one size at a time is the common case; keeps memory bounded
    pos_cache_[key] = out;
  }
  return out;
}

std::vector<at::Tensor> DepthAnythingV2Impl::EncoderTaps(const at::Tensor& image, int patches_h, int patches_w) {
  const int64_t b = image.size(0);
  auto x = patch_proj_(image).flatten(2).transpose(1, 2);  // [B, ph·pw, C], tokens row-major
  x = torch::cat({cls_token_.expand({b, -1, -1}).to(x.dtype()), x}, 1);
  x = x + PositionEmbedding(patches_h, patches_w).to(x.dtype());
  std::vector<at::Tensor> taps;
  size_t next_tap = 0;
  for (int i = 0; i < options_.num_blocks && next_tap < options_.tap_blocks.size(); ++i) {
    x = blocks_[i]->as<VitBlock>()->forward(x);
    if (i == options_.tap_blocks[next_tap]) {
      taps.push_back(norm_(x).slice(1, 1));  // shared final norm, class token dropped
      ++next_tap;
    }
  }
  return taps;
}

RelativeDepthOutput DepthAnythingV2Impl::Forward(const at::Tensor& image) {
  SPADE_CHECK(image.dim() == 4 && image.size(1) == 3, "Depth Anything expects a [B, 3, H, W] image tensor, got ",
              image.sizes());
  const int p = options_.patch_size;
  SPADE_CHECK(image.size(2) >= p && image.size(3) >= p, "Depth Anything needs an image of at least ", p, "x", p,
              " pixels, got ", image.size(2), "x", image.size(3));
  const int ph = static_cast<int>(image.size(2) / p);
  const int pw = static_cast<int>(image.size(3) / p);
  const auto taps = EncoderTaps(image, ph, pw);

  std::array<at::Tensor, 4> layers;
  for (int i = 0; i < 4; ++i) {
    auto x = taps[i].permute({0, 2, 1}).reshape({taps[i].size(0), taps[i].size(2), ph, pw});
    x = projects_[i]->as<torch::nn::Conv2d>()->forward(x);
    if (i == 0) x = resize_layers_[0]->as<torch::nn::ConvTranspose2d>()->forward(x);
    if (i == 1) x = resize_layers_[1]->as<torch::nn::ConvTranspose2d>()->forward(x);
    if (i == 3) x = resize_layers_[3]->as<torch::nn::Conv2d>()->forward(x);
    layers[i] = layer_rn_[i](x);
  }
  // refinenet4's RCU1 is in the checkpoint but never run (no skip input).
  auto path4 = refinenet_[3](layers[3], at::Tensor(), layers[2].sizes().slice(2));
  auto path3 = refinenet_[2](path4, layers[2], layers[1].sizes().slice(2));
  auto path2 = refinenet_[1](path3, layers[1], layers[0].sizes().slice(2));
  const std::vector<int64_t> twice = {layers[0].size(2) * 2, layers[0].size(3) * 2};
  auto path1 = refinenet_[0](path2, layers[0], twice);
  auto out = output_conv1_(path1);
  out = F::interpolate(out, F::InterpolateFuncOptions()
                                .size(std::vector<int64_t>{int64_t{ph} * p, int64_t{pw} * p})
                                .mode(torch::kBilinear)
                                .align_corners(true));
  out = torch::relu(output_conv2_->forward(out));
  return {out.squeeze(1), layers};
}

at::Tensor DepthAnythingV2Impl::forward(const at::Tensor& image) { return Forward(image).relative; }

}  // namespace spade
