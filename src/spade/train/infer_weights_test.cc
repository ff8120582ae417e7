// The weights `spade train` writes (weights_final.pt: the refinement network under `scale_map_learner.*`) load
// into the inference pipeline (`spade infer --weights W --backbone DAV2.pth`) with the default architecture.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "spade/checkpoint/hashinit.h"
#include "spade/checkpoint/torch_checkpoint.h"
#include "spade/nn/spade_model.h"
#include "spade/pipeline/depth_estimator.h"
#include "spade/testing/testing.h"
#include "spade/train/dataset.h"
#include "spade/train/test_config.h"
#include "spade/train/trainer.h"
#include "spade/util/check.h"

namespace spade {
namespace {

TEST(TrainedWeights, LoadInTheInferencePipeline) {
  SPADE_REQUIRE_SHARED();
  const std::string dir = testing::TempDir();
  // A DA V2 Small backbone file (hashinit weights, official key names) as `--backbone` takes it.
  const std::string backbone = dir + "/dav2_hashinit.pth";
  SaveTorchCheckpoint(backbone, MakeHashinitStateDict(ReadKeyTable(testing::FixturePath("dav2_vits_keys.tsv"))));

  // The default training architecture (336x448 input, full refinement network), SPEC §5 initialisation.
  TrainOptions o;
  o.backbone = "random-init";
  o.out_dir = dir + "/run";
  o.train_data.count = 1;
  o.batch_size = 1;
  o.val_data.type = "none";
  const std::string weights = dir + "/weights_final.pt";
  {
    Trainer trainer(o);
    torch::NoGradGuard no_grad;
    // Move the weights off their initialisation so that using them is visible in the output.
    for (auto& p : trainer.refinement().parameters()) p.add_(torch::randn_like(p) * 0.05);
    trainer.SaveWeights(weights);
  }

  SyntheticDataset data(SyntheticSceneOptions{}, 1);
  TrainRng rng(7);
  const TrainSample scene = data.Get(0, rng);

  DepthEstimatorOptions with;
  with.weights_path = weights;
  with.backbone_path = backbone;
  DepthEstimator estimator(with);  // strict: a missing, unexpected or misshaped key throws
  EXPECT_TRUE(estimator.HasRefinement());
  EXPECT_NE(estimator.WeightsSummary().find("weights_final.pt"), std::string::npos) << estimator.WeightsSummary();
  const DepthEstimate refined = estimator.Estimate(scene.image, scene.sparse);
  EXPECT_EQ(refined.stage2, Stage2Method::kRefinement);
  ASSERT_EQ(refined.depth.size, scene.image.size);

  DepthEstimatorOptions without;
  without.backbone_path = backbone;
  DepthEstimator plain(without);
  const DepthEstimate ga = plain.Estimate(scene.image, scene.sparse);
  double diff = 0, n = 0;
  for (size_t i = 0; i < refined.depth.depth_m.size(); ++i) {
    const float d = refined.depth.depth_m[i];
    ASSERT_TRUE(std::isfinite(d) && d >= 0.0999f && d <= 12.001f) << "pixel " << i << ": " << d;
    diff += std::abs(d - ga.depth.depth_m[i]);
    ++n;
  }
  // The refinement network changes the weight-free estimate: its weights are used.
  EXPECT_GT(diff / n, 1e-3) << "mean |refined - GA + JBF| = " << diff / n << " m";
}

// Weights of a reduced refinement architecture (the tiny test config's) are refused with what they were trained
// with, not with a list of hundreds of shape mismatches.
TEST(TrainedWeights, AReducedArchitectureSaysSo) {
  const std::string dir = testing::TempDir();
  const std::string weights = dir + "/weights_final.pt";
  {
    Trainer trainer(testing::TinyTrainOptions(dir + "/run"));
    trainer.SaveWeights(weights);
  }
  SpadeModel model;  // the default architecture, as infer builds it
  try {
    LoadSpadeWeights(*model, {weights, ""});
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_EQ(message, weights + ": trained with refinement.dims [16,16,32,32], refinement.decoder_features 8, "
                                 "refinement.embed_channels 4; infer needs the default architecture "
                                 "(refinement.dims [96,128,256,512]): train without the reduced `refinement` "
                                 "settings");
    EXPECT_EQ(message.find("shape mismatch"), std::string::npos) << message;
  }
}

}  // namespace
}  // namespace spade
