// Hugging Face transformers' Depth Anything (V1/V2, DepthAnythingForDepthEstimation, e.g. the
// depth-anything/Depth-Anything-V2-Small-hf model.safetensors) → the official Depth Anything V2 state_dict names
// (`pretrained.*`, `depth_head.*`, fixtures/dav2_vits_keys.tsv), the inverse of transformers'
// convert_depth_anything_to_hf.py:
//   backbone.embeddings.{cls_token, mask_token, position_embeddings, patch_embeddings.projection.*}
//       → pretrained.{cls_token, mask_token, pos_embed, patch_embed.proj.*}
//   backbone.encoder.layer.i.attention.attention.{query,key,value}.{weight,bias}
//       → pretrained.blocks.i.attn.qkv.{weight,bias}, rows [query; key; value] (0:C, C:2C, 2C:3C)
//   backbone.encoder.layer.i.{norm1,norm2,mlp.fc1,mlp.fc2,attention.output.dense,layer_scale1/2.lambda1}
//       → pretrained.blocks.i.{norm1,norm2,mlp.fc1,mlp.fc2,attn.proj,ls1/ls2.gamma}
//   backbone.layernorm → pretrained.norm
//   neck.reassemble_stage.layers.i.{projection,resize} → depth_head.{projects.i, resize_layers.i}
//   neck.convs.i → depth_head.scratch.layer{i+1}_rn
//   neck.fusion_stage.layers.j.{projection,residual_layer1/2.convolution1/2}
//       → depth_head.scratch.refinenet{4-j}.{out_conv,resConfUnit1/2.conv1/2}
//   head.conv1 / conv2 / conv3 → depth_head.scratch.output_conv1 / output_conv2.0 / output_conv2.2
#pragma once

#include "spade/checkpoint/state_dict.h"

namespace spade {

// True when dict uses the Hugging Face names (it has backbone.embeddings.cls_token).
bool IsHuggingFaceDepthAnything(const StateDict& dict);

// Renames (and re-joins qkv) into the official names, in the official state_dict order; the number of ViT
// blocks is taken from the keys. Throws spade::Error listing every missing and every unrecognised key.
StateDict MapHuggingFaceDepthAnythingToOfficial(const StateDict& hf);

}  // namespace spade
