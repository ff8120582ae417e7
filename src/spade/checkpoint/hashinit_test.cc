#include "spade/checkpoint/hashinit.h"

#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "spade/testing/testing.h"
#include "spade/util/check.h"

namespace spade {
namespace {

uint32_t Bits(float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  return u;
}

// HASHINIT.md §3, first table.
TEST(Hashinit, WorkedExamplePatchEmbed) {
  const std::string key = "pretrained.patch_embed.proj.weight";
  EXPECT_EQ(Fnv1a64(key), 0xd97606af16e6f416ULL);
  EXPECT_EQ(SplitMix64(0xd97606af16e6f416ULL), 0x13c9a1e2b99e2739ULL);
  EXPECT_EQ(SplitMix64(0xd97606af16e6f417ULL), 0xf2623ddc4c966b68ULL);
  EXPECT_EQ(SplitMix64(0xd97606af16e6f414ULL), 0x232af84a47a88d11ULL);
  EXPECT_EQ(SplitMix64(0xd97606af16e6f415ULL), 0xdb6ab35ec5937f4dULL);
  const double a = 1.0 / std::sqrt(588.0);
  EXPECT_EQ(a, 0.041239304942116126);
  const uint32_t expected[4] = {0xbd0ecda6, 0x3d16f288, 0xbcf5036a, 0x3cf1471b};
  for (int i = 0; i < 4; ++i) EXPECT_EQ(Bits(HashinitValue(key, i, a, 0.0)), expected[i]) << "i=" << i;
  EXPECT_EQ(HashinitValue(key, 0, a, 0.0), -0.034864090383052826f);
}

TEST(Hashinit, WorkedExampleLayerScale) {
  const std::string key = "pretrained.blocks.0.ls1.gamma";
  EXPECT_EQ(Fnv1a64(key), 0x12cb53d39fd011fcULL);
  const uint64_t sm[4] = {0x90cb72364b85e527ULL, 0xa40c565296392f33ULL, 0x1e48f6eb57f0527dULL,
                          0xc519bd3d44b6bbe5ULL};
  const uint32_t expected[4] = {0x3f035be4, 0x3f0735ab, 0x3ed8e9fc, 0x3f0dd1f3};
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(SplitMix64(0x12cb53d39fd011fcULL ^ static_cast<uint64_t>(i)), sm[i]) << "i=" << i;
    EXPECT_EQ(Bits(HashinitValue(key, i, 0.1, 0.5)), expected[i]) << "i=" << i;
  }
}

TEST(Hashinit, WorkedExampleRunningVar) {
  const std::string key = "scale_map_learner.encoder.big_blocks.0.0.bn1.running_var";
  EXPECT_EQ(Fnv1a64(key), 0xb68ba9463f24fab1ULL);
  const uint32_t expected[4] = {0x3f897a44, 0x3f74283c, 0x3f70a611, 0x3f7b7056};
  for (int i = 0; i < 4; ++i) EXPECT_EQ(Bits(HashinitValue(key, i, 0.1, 1.0)), expected[i]) << "i=" << i;
}

// Every generated tensor's float64 sum against the table's hashinit_sum; checks shapes, dtypes, aliases.
void CheckTable(const std::string& name, size_t expected_keys, size_t expected_aliases) {
  const std::vector<KeyTableEntry> table = ReadKeyTable(testing::FixturePath(name));
  ASSERT_EQ(table.size(), expected_keys);
  const StateDict dict = MakeHashinitStateDict(table);
  ASSERT_EQ(dict.size(), table.size());
  size_t aliases = 0;
  double worst = 0.0;
  for (size_t k = 0; k < table.size(); ++k) {
    const KeyTableEntry& e = table[k];
    const auto& [key, t] = dict.items[k];
    ASSERT_EQ(key, e.key);
    ASSERT_EQ(t.sizes().vec(), e.shape) << key;
    ASSERT_EQ(t.scalar_type(), e.dtype == "int64" ? at::kLong : at::kFloat) << key;
    if (!e.alias_of.empty()) {
      ++aliases;
      EXPECT_TRUE(SameView(t, dict.At(e.alias_of))) << key;
    }
    const double sum = t.to(at::kDouble).sum().item<double>();
    const double tol = 1e-9 * std::max(1.0, std::abs(e.hashinit_sum));
    EXPECT_NEAR(sum, e.hashinit_sum, tol) << key;
    worst = std::max(worst, std::abs(sum - e.hashinit_sum) / std::max(1.0, std::abs(e.hashinit_sum)));
  }
  EXPECT_EQ(aliases, expected_aliases);
  std::printf("%s: worst relative sum error %.3g\n", name.c_str(), worst);
}

TEST(Hashinit, DaV2KeyTableSums) {
  SPADE_REQUIRE_SHARED();
  CheckTable("dav2_vits_keys.tsv", 239, 0);
  const StateDict dict = MakeHashinitStateDict(ReadKeyTable(testing::FixturePath("dav2_vits_keys.tsv")));
  EXPECT_EQ(CountFloatValues(dict), 24785089);
  // Generated with the key's own name: element 0 of the patch-embed weight is the worked example.
  EXPECT_EQ(Bits(dict.At("pretrained.patch_embed.proj.weight").data_ptr<float>()[0]), 0xbd0ecda6u);
}

TEST(Hashinit, SpadeKeyTableSums) {
  SPADE_REQUIRE_SHARED();
  CheckTable("spade_keys.tsv", 583, 17);
  const StateDict dict = MakeHashinitStateDict(ReadKeyTable(testing::FixturePath("spade_keys.tsv")));
  // Parameters 54,141,636 + 3,712 float BatchNorm running stats (3,724 buffers minus 12 int64 counters).
  EXPECT_EQ(CountFloatValues(dict), 54141636 + 3724 - 12);
}

TEST(Hashinit, KeyTableErrors) {
  const std::string dir = testing::TempDir();
  auto write = [&](const std::string& name, const std::string& text) {
    const std::string path = dir + "/" + name;
    FILE* f = std::fopen(path.c_str(), "w");
    std::fputs(text.c_str(), f);
    std::fclose(f);
    return path;
  };
  EXPECT_THROW(ReadKeyTable(dir + "/missing.tsv"), Error);
  EXPECT_THROW(ReadKeyTable(write("short.tsv", "a\t3\tfloat32\tbias\t0.02\t0.0\t-\n")), Error);
  EXPECT_THROW(ReadKeyTable(write("dtype.tsv", "a\t3\tfloat16\tbias\t0.02\t0.0\t-\t0\n")), Error);
  EXPECT_THROW(ReadKeyTable(write("alias.tsv", "a\t3\tfloat32\tbias\t0.02\t0.0\tb\t0\n")), Error);
  EXPECT_THROW(ReadKeyTable(write("shape.tsv", "a\t3xq\tfloat32\tbias\t0.02\t0.0\t-\t0\n")), Error);
  const auto ok = ReadKeyTable(write("ok.tsv", "# c\na\t2x3\tfloat32\tbias\t0.02\t0.0\t-\t0\nn\tscalar\tint64\t"
                                               "num_batches_tracked\t-\t-\t-\t0.0\n"));
  ASSERT_EQ(ok.size(), 2u);
  EXPECT_EQ(ok[0].shape, (std::vector<int64_t>{2, 3}));
  EXPECT_TRUE(ok[1].shape.empty());
  const StateDict d = MakeHashinitStateDict(ok);
  EXPECT_EQ(d.At("n").dim(), 0);
  EXPECT_EQ(d.At("n").item<int64_t>(), 0);
}

}  // namespace
}  // namespace spade
