// The training config parser on hostile input (regressions of the fuzz target fuzz/fuzz_train_config.cc).
#include "spade/train/train_options.h"

#include <gtest/gtest.h>

#include <fstream>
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

// num_workers: 100000 made thread creation fail mid-way and std::terminate the run (SIGABRT after 45 s, 4.3 GB).
// Values that would be dropped or half read in silence: a key without a value, a size with more after it, a data
// key of another data type, a thread count no machine has.
TEST(TrainOptions, IgnoredOrHalfReadValuesAreErrors) {
  const auto parse = [](const std::string& text) { return ParseTrainOptions(text, true, "c.yaml"); };
  testing::ExpectErrorContaining([&] { parse("backbone: hashinit\nlr:\n"); },
                                 {"c.yaml: lr has no value: write one, or remove the key for the default"});
  testing::ExpectErrorContaining([&] { parse("backbone: hashinit\nnetwork_size: 42x56x3\n"); },
                                 {"network_size: expected [height, width] or \"HxW\", got \"42x56x3\""});
  testing::ExpectErrorContaining([&] { parse("backbone: hashinit\ntrain_data: {type: synthetic, list: a.txt}\n"); },
                                 {"c.yaml: train_data.list does not apply to type synthetic, which takes: count"});
  testing::ExpectErrorContaining([&] { parse("backbone: hashinit\nval_data: {type: none, count: 3}\n"); },
                                 {"val_data.count does not apply to type none (it takes no other key)"});
  testing::ExpectErrorContaining([&] { parse("backbone: hashinit\nnum_threads: 100000\n"); },
                                 {"TrainOptions.num_threads must be in 0..1024", "100000"});
  EXPECT_EQ(parse("backbone: hashinit\nnetwork_size: \"42x56\"\n").network_size, (ImageSize{42, 56}));
  EXPECT_EQ(parse("backbone: hashinit\ntrain_data: {type: list, list: a.txt, points_frame: [480, 640]}\n")
                .train_data.points_frame,
            (ImageSize{480, 640}));
}

TEST(TrainOptions, NumWorkersHasAnUpperBound) {
  auto workers = [](int n) { return "backbone: hashinit\nnum_workers: " + std::to_string(n) + "\n"; };
  testing::ExpectErrorContaining([&] { ParseTrainOptions(workers(100000), true, "w.yaml"); },
                                 {"w.yaml: ", "num_workers must be in 1..256", "got 100000"});
  testing::ExpectErrorContaining([&] { ParseTrainOptions(workers(kMaxNumWorkers + 1), true, "w.yaml"); },
                                 {"num_workers must be in 1.."});
  testing::ExpectErrorContaining([&] { ParseTrainOptions(workers(0), true, "w.yaml"); },
                                 {"num_workers must be in 1.."});
  EXPECT_EQ(ParseTrainOptions(workers(kMaxNumWorkers), true, "w.yaml").num_workers, kMaxNumWorkers);
}

// prefetch_batches: the loader works that many batches ahead, so a huge value held up to an epoch in memory.
TEST(TrainOptions, PrefetchBatchesHasAnUpperBound) {
  auto prefetch = [](int n) { return "backbone: hashinit\nprefetch_batches: " + std::to_string(n) + "\n"; };
  testing::ExpectErrorContaining([&] { ParseTrainOptions(prefetch(1000000), true, "p.yaml"); },
                                 {"p.yaml: ", "prefetch_batches must be in 1..64", "got 1000000"});
  testing::ExpectErrorContaining([&] { ParseTrainOptions(prefetch(0), true, "p.yaml"); },
                                 {"prefetch_batches must be in 1.."});
  EXPECT_EQ(ParseTrainOptions(prefetch(kMaxPrefetchBatches), true, "p.yaml").prefetch_batches, kMaxPrefetchBatches);
}

// A --config that names the wrong file (an archive, a dataset) is refused by its size, before it is parsed.
TEST(TrainOptions, ConfigFilesHaveASizeLimit) {
  const std::string path = testing::TempDir() + "/big_config.yaml";
  {
    std::ofstream out(path, std::ios::binary);
    out << "backbone: hashinit\n";
    out << "# " << std::string(kMaxConfigBytes, 'x') << "\n";
  }
  testing::ExpectErrorContaining([&] { LoadTrainOptions(path); }, {path, "more than 1024 KiB: not a training config"});
  {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out << "backbone: hashinit\nbatch_size: 3\n";
  }
  EXPECT_EQ(LoadTrainOptions(path).batch_size, 3);
  testing::ExpectErrorContaining([&] { LoadTrainOptions(path + ".missing"); }, {path + ".missing", "no such file"});
}

// Nine aliases of nine aliases of ... ("billion laughs"): 800 bytes cost 4.2 GB and 28 s before the config was
// refused, one level more the machine's memory. Seven levels (4.8 M values) stay affordable if this regresses.
TEST(TrainOptions, YamlAliasExpansionIsBounded) {
  std::string bomb = "a0: &a0 [x, x, x, x, x, x, x, x, x]\n";
  for (int level = 1; level < 7; ++level) {
    const std::string prev = "*a" + std::to_string(level - 1);
    bomb += "a" + std::to_string(level) + ": &a" + std::to_string(level) + " [";
    for (int i = 0; i < 9; ++i) bomb += (i ? ", " : "") + prev;
    bomb += "]\n";
  }
  bomb += "backbone: random-init\n";
  testing::ExpectErrorContaining([&] { ParseTrainOptions(bomb, true, "bomb.yaml"); },
                                 {"bomb.yaml: expands to more than 100000 values (YAML aliases?)"});
  // Aliases nest deeper than the text: four lines of 10 brackets, each around the previous one's alias.
  std::string deep;
  for (int level = 0; level < 4; ++level) {
    deep += "l" + std::to_string(level) + ": &l" + std::to_string(level) + " " + std::string(10, '[') +
            (level ? "*l" + std::to_string(level - 1) : "1") + std::string(10, ']') + "\n";
  }
  testing::ExpectErrorContaining([&] { ParseTrainOptions(deep, true, "deep.yaml"); },
                                 {"deep.yaml: nests more than 32 levels (YAML aliases?)"});
  // An ordinary alias is still fine.
  const TrainOptions o = ParseTrainOptions("backbone: hashinit\nlr: &rate 0.001\nlr_late: *rate\n", true, "a.yaml");
  EXPECT_EQ(o.lr_late, 0.001);
}

// YAML kept the first of two equal keys, JSON the last: both are refused, naming the key.
TEST(TrainOptions, DuplicateKeysAreRefusedInYamlAndJson) {
  testing::ExpectErrorContaining([] { ParseTrainOptions("backbone: hashinit\nepochs: 1\nepochs: 2\n", true, "d.yaml"); },
                                 {"d.yaml: duplicate key 'epochs'"});
  testing::ExpectErrorContaining(
      [] { ParseTrainOptions("backbone: hashinit\nloss: {silog_beta: 1, silog_beta: 2}\n", true, "d.yaml"); },
      {"d.yaml: duplicate key 'loss.silog_beta'"});
  testing::ExpectErrorContaining(
      [] { ParseTrainOptions(R"({"backbone": "hashinit", "epochs": 1, "epochs": 2})", false, "d.json"); },
      {"d.json: duplicate key 'epochs'"});
  testing::ExpectErrorContaining(
      [] {
        ParseTrainOptions(R"({"backbone": "hashinit", "refinement": {"dims": [1, 2]}, "train_data": )"
                          R"({"type": "synthetic", "seed": 3, "seed": 3}})",
                          false, "d.json");
      },
      {"d.json: duplicate key 'train_data.seed'"});
  // One key name at several levels is no duplicate.
  const char* levels = R"({"backbone": "hashinit", "seed": 1, "train_data": {"seed": 2}, "val_data": {"seed": 3}})";
  const TrainOptions j = ParseTrainOptions(levels, false, "ok.json");
  EXPECT_EQ(j.seed, 1u);
  EXPECT_EQ(j.train_data.seed, 2u);
  EXPECT_EQ(j.val_data.seed, 3u);
  const TrainOptions y =
      ParseTrainOptions("backbone: hashinit\nseed: 1\ntrain_data: {seed: 2}\nval_data: {seed: 3}\n", true, "ok.yaml");
  EXPECT_EQ(y.train_data.seed, 2u);
  EXPECT_EQ(y.val_data.seed, 3u);
}

// grad_clip_norm: -1 was taken as "off" without a word; 0 is the documented way to turn clipping off.
TEST(TrainOptions, GradClipNormMustBeFiniteAndNotNegative) {
  testing::ExpectErrorContaining([] { ParseTrainOptions("backbone: hashinit\ngrad_clip_norm: -1\n", true, "c.yaml"); },
                                 {"c.yaml: ", "grad_clip_norm must be a finite number >= 0 (0 = no clipping), got -1"});
  testing::ExpectErrorContaining([] { ParseTrainOptions("backbone: hashinit\ngrad_clip_norm: nan\n", true, "c.yaml"); },
                                 {"grad_clip_norm must be a finite number >= 0"});
  EXPECT_EQ(ParseTrainOptions("backbone: hashinit\ngrad_clip_norm: 0\n", true, "c.yaml").grad_clip_norm, 0.0);
  EXPECT_EQ(ParseTrainOptions("backbone: hashinit\ngrad_clip_norm: 2.5\n", true, "c.yaml").grad_clip_norm, 2.5);
}

}  // namespace
}  // namespace spade
