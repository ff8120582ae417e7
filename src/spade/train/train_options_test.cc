// The training config parser on hostile input (regressions of the fuzz target fuzz/fuzz_train_config.cc).
#include "spade/train/train_options.h"

#include <gtest/gtest.h>

#include <string>

#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade {
namespace {

// cbam_ratio divided the conv-block widths before it was checked: 0 was a division by zero (SIGFPE).
TEST(TrainOptions, CbamRatioZeroIsAnErrorNotADivisionByZero) {
  testing::ExpectErrorContaining(
      [] { ParseTrainOptions("backbone: hashinit\nrefinement: {cbam_ratio: 0}\n", true, "zero.yaml"); },
      {"cbam_ratio must be positive"});
}

// 100000 nested brackets would exhaust the recursion of yaml-cpp / nlohmann::json.
TEST(TrainOptions, DeeplyNestedConfigIsRefusedBeforeParsing) {
  const std::string deep = "backbone: " + std::string(100000, '[') + std::string(100000, ']') + "\n";
  testing::ExpectErrorContaining([&] { ParseTrainOptions(deep, true, "deep.yaml"); }, {"deep.yaml: nests 100000"});
  const std::string deep_json = std::string(100000, '[') + std::string(100000, ']');
  testing::ExpectErrorContaining([&] { ParseTrainOptions(deep_json, false, "deep.json"); }, {"deep.json: nests"});
  // Brackets inside strings do not count.
  const TrainOptions o = ParseTrainOptions("backbone: \"[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[x.pth\"\n", true, "s.yaml");
  EXPECT_EQ(o.backbone, "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[x.pth");
}

// A string value with bytes that are not UTF-8 made the error message itself throw nlohmann's type_error (an
// escape from the spade::Error contract, found by fuzz_train_config: crash-5f2e3f4a...).
TEST(TrainOptions, NonUtf8ValuesGiveAnErrorAndSerialise) {
  testing::ExpectErrorContaining(
      [] { ParseTrainOptions("backbone: hashinit\nresume: false\xff\n", true, "bytes.yaml"); },
      {"bytes.yaml: resume: expected true or false"});
  const TrainOptions o = ParseTrainOptions("backbone: hashinit\nout_dir: runs/\xe8x\n", true, "path.yaml");
  EXPECT_EQ(o.out_dir, "runs/\xe8x");
  EXPECT_NE(TrainOptionsToJson(o).find("runs/"), std::string::npos);  // no throw; the byte is replaced
}

// Unknown keys name the nearest known key of their level, when one is near.
TEST(TrainOptions, UnknownKeySuggestsTheNearestKnownKey) {
  auto error = [](const std::string& yaml) {
    try {
      ParseTrainOptions(yaml, true, "t.yaml");
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(error("backbone: hashinit\nepoch: 3\n"), "t.yaml: unknown key 'epoch' (did you mean 'epochs'?)");
  EXPECT_EQ(error("backbone: hashinit\nBatch_Size: 3\n"),
            "t.yaml: unknown key 'Batch_Size' (did you mean 'batch_size'?)");
  EXPECT_EQ(error("backbone: hashinit\ntrain_data: {typ: synthetic}\n"),
            "t.yaml: unknown key 'train_data.typ' (did you mean 'train_data.type'?)");
  EXPECT_EQ(error("backbone: hashinit\nrefinement: {dim: [16, 16, 32, 32]}\n"),
            "t.yaml: unknown key 'refinement.dim' (did you mean 'refinement.dims'?)");
  // Nothing near: no suggestion.
  EXPECT_EQ(error("backbone: hashinit\nlearning_rate: 0.1\n"), "t.yaml: unknown key 'learning_rate'");
  EXPECT_EQ(error("backbone: hashinit\nxyz: 1\n"), "t.yaml: unknown key 'xyz'");
}

}  // namespace
}  // namespace spade
