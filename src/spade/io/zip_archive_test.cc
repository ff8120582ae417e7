#include "spade/io/zip_archive.h"

#include <gtest/gtest.h>

#include <sstream>
#include <string>
#include <vector>

#include "spade/io/npy.h"
#include "spade/io/npz.h"
#include "spade/testing/testing.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

TEST(ZipArchive, Zip64RoundTrip) {
  std::ostringstream out;
  ZipWriter writer(out, 64, /*force_zip64=*/true);
  writer.Add("stem/data.pkl", "abc");
  writer.Add("stem/data/0", std::string(100, 'x'));
  writer.Finish();
  const ZipArchive zip = ZipArchive::FromBytes(out.str(), "zip64 test");
  ASSERT_EQ(zip.entries().size(), 2u);
  EXPECT_EQ(zip.Read("stem/data.pkl"), "abc");
  EXPECT_EQ(zip.Read("stem/data/0"), std::string(100, 'x'));
  EXPECT_EQ(zip.entries()[1].data_offset % 64, 0u);
}

TEST(ZipArchive, Crc32KnownValue) { EXPECT_EQ(Crc32("123456789"), 0xCBF43926u); }

TEST(Npz, ReadsStoredEntriesByName) {
  const std::string dir = testing::TempDir();
  WriteNpy(dir + "/a.npy", MakeNpyFloat32({2, 2}, std::vector<float>{1, 2, 3, 4}));
  WriteNpy(dir + "/b.npy", MakeNpyFloat32({3}, std::vector<float>{5, 6, 7}));
  std::ostringstream out;
  ZipWriter writer(out);
  writer.Add("a.npy", ReadFileToString(dir + "/a.npy"));
  writer.Add("b.npy", ReadFileToString(dir + "/b.npy"));
  writer.Finish();
  const std::string path = dir + "/two.npz";
  WriteBytesAtomically(path, out.str());
  const NpyArray b = ReadNpzArray(path, "b");  // ".npy" is optional
  EXPECT_EQ(b.shape, (std::vector<int64_t>{3}));
  EXPECT_EQ(b.ToFloat32(), (std::vector<float>{5, 6, 7}));
  EXPECT_EQ(ReadNpzArray(path, "a.npy").ToFloat32(), (std::vector<float>{1, 2, 3, 4}));
  testing::ExpectErrorContaining([&] { ReadNpzArray(path); }, {path, "holds 2 arrays"});
  testing::ExpectErrorContaining([&] { ReadNpzArray(path, "c"); }, {path, "no entry 'c'", "a.npy, b.npy"});
  testing::ExpectErrorContaining([&] { ReadNpzArray(dir + "/missing.npz"); }, {"missing.npz", "no such file"});
}

}  // namespace
}  // namespace spade
