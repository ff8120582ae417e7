#include "spade/io/npy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>

#include "spade/testing/testing.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

using testing::WriteRaw;

// Expects ReadNpy(path) to throw with a message containing the path and `problem`.
void ExpectReadError(const std::string& path, const std::string& problem) {
  testing::ExpectErrorContaining([&] { ReadNpy(path); }, {path, problem});
}

// A hand-made v1.0 file with the given header dict and data bytes.
std::string MakeNpyBytes(const std::string& dict, const std::string& data, int major = 1) {
  std::string header = dict + "\n";
  std::string bytes = std::string("\x93NUMPY", 6);
  bytes.push_back(static_cast<char>(major));
  bytes.push_back(0);
  const uint32_t len = static_cast<uint32_t>(header.size());
  const int len_bytes = major == 1 ? 2 : 4;
  for (int b = 0; b < len_bytes; ++b) bytes.push_back(static_cast<char>((len >> (8 * b)) & 0xff));
  return bytes + header + data;
}

TEST(Npy, ReadsFloat32Fixture) {
  SPADE_REQUIRE_SHARED();
  const NpyArray a = ReadNpy(testing::FixturePath("spade_rel_depth.npy"));
  EXPECT_EQ(a.dtype, "<f4");
  EXPECT_EQ(a.shape, (std::vector<int64_t>{1, 1, 336, 448}));
  EXPECT_FALSE(a.fortran_order);
  EXPECT_EQ(a.NumElements(), 336 * 448);
  EXPECT_EQ(a.ItemSize(), 4u);
  const auto v = a.ToFloat32();
  // spade_stats.json: rel first8[0..1], min, max (float32 values printed as doubles: exact).
  EXPECT_EQ(v[0], 0.04669172689318657f);
  EXPECT_EQ(v[1], 0.048123154789209366f);
  float lo = v[0], hi = v[0];
  for (float x : v) { lo = std::min(lo, x); hi = std::max(hi, x); }
  EXPECT_EQ(lo, 0.023187609389424324f);
  EXPECT_EQ(hi, 0.07648734003305435f);
}

TEST(Npy, ReadsFloat16FixtureWithinRounding) {
  SPADE_REQUIRE_SHARED();
  const NpyArray a = ReadNpy(testing::FixturePath("dav2_rn4_336x448.npy"));
  EXPECT_EQ(a.dtype, "<f2");
  EXPECT_EQ(a.shape, (std::vector<int64_t>{1, 64, 12, 16}));
  EXPECT_EQ(a.ItemSize(), 2u);
  const auto v = a.ToFloat32();
  ASSERT_EQ(v.size(), 64u * 12 * 16);
  // spade_stats.json ext4: the float32 values before rounding to half; README: compare within 1e-3.
  const double first8[] = {-0.12508831918239594, -0.3173673748970032, -0.3852689564228058, -0.5106914043426514,
                           -0.469455361366272,   -0.35476914048194885, -0.23846545815467834, -0.018878787755966187};
  for (int i = 0; i < 8; ++i) EXPECT_NEAR(v[i], first8[i], 1e-3) << i;
  double sum = 0, abs_sum = 0;
  for (float x : v) { sum += x; abs_sum += std::fabs(x); }
  EXPECT_NEAR(sum / v.size(), 0.011625083734278027, 1e-4);
  EXPECT_NEAR(abs_sum, 1567.7951058486942, 0.5);
}

TEST(Npy, RewritingAFixtureIsByteIdentical) {
  SPADE_REQUIRE_SHARED();
  for (const char* name : {"dav2_rn4_336x448.npy", "spade_rel_depth.npy"}) {
    const std::string src = testing::FixturePath(name);
    const std::string dst = testing::TempDir() + "/copy_" + name;
    WriteNpy(dst, ReadNpy(src));
    EXPECT_EQ(ReadFileToString(dst), ReadFileToString(src)) << name;
  }
}

TEST(Npy, HalfConversionCoversSpecialValues) {
  EXPECT_EQ(HalfToFloat(0x0000), 0.0f);
  EXPECT_TRUE(std::signbit(HalfToFloat(0x8000)));
  EXPECT_EQ(HalfToFloat(0x3c00), 1.0f);
  EXPECT_EQ(HalfToFloat(0xc000), -2.0f);
  EXPECT_EQ(HalfToFloat(0x7bff), 65504.0f);
  EXPECT_EQ(HalfToFloat(0x0400), std::ldexp(1.0f, -14));  // smallest normal
  EXPECT_EQ(HalfToFloat(0x0001), std::ldexp(1.0f, -24));  // smallest subnormal
  EXPECT_EQ(HalfToFloat(0x03ff), std::ldexp(1023.0f, -24));
  EXPECT_EQ(HalfToFloat(0x7c00), std::numeric_limits<float>::infinity());
  EXPECT_EQ(HalfToFloat(0xfc00), -std::numeric_limits<float>::infinity());
  EXPECT_TRUE(std::isnan(HalfToFloat(0x7e00)));
}

TEST(Npy, Float32RoundTripKeepsValuesAndShape) {
  const std::vector<float> values = {1.5f, -2.25f, 0.0f, 1e-30f, 3e38f, std::numeric_limits<float>::quiet_NaN()};
  const std::string path = testing::TempDir() + "/a.npy";
  WriteNpy(path, MakeNpyFloat32({2, 3}, values));
  const NpyArray b = ReadNpy(path);
  EXPECT_EQ(b.dtype, "<f4");
  EXPECT_EQ(b.shape, (std::vector<int64_t>{2, 3}));
  const auto v = b.ToFloat32();
  ASSERT_EQ(v.size(), 6u);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(v[i], values[i]);
  EXPECT_TRUE(std::isnan(v[5]));  // the reader returns NaN as stored; callers decide what it means
  // Header padded to 64 bytes, as NumPy does.
  const std::string bytes = ReadFileToString(path);
  EXPECT_EQ((bytes.size() - 24) % 64, 0u);
  EXPECT_EQ(bytes[bytes.size() - 25], '\n');
}

TEST(Npy, IntegerAndOneDimensionalAndScalarRoundTrips) {
  const std::string dir = testing::TempDir();
  NpyArray u16;
  u16.dtype = "<u2";
  u16.shape = {3};
  const uint16_t raw[3] = {0, 1234, 65535};
  u16.data.assign(reinterpret_cast<const char*>(raw), sizeof(raw));
  WriteNpy(dir + "/u16.npy", u16);
  const NpyArray r = ReadNpy(dir + "/u16.npy");
  EXPECT_EQ(r.dtype, "<u2");
  EXPECT_EQ(r.shape, (std::vector<int64_t>{3}));
  EXPECT_EQ(r.data, u16.data);
  EXPECT_EQ(r.ToFloat32(), (std::vector<float>{0, 1234, 65535}));
  EXPECT_NE(ReadFileToString(dir + "/u16.npy").find("'shape': (3,)"), std::string::npos);

  NpyArray i8;
  i8.dtype = "<i8";
  i8.shape = {};
  const int64_t one = -7;
  i8.data.assign(reinterpret_cast<const char*>(&one), 8);
  WriteNpy(dir + "/scalar.npy", i8);
  const NpyArray s = ReadNpy(dir + "/scalar.npy");
  EXPECT_TRUE(s.shape.empty());
  EXPECT_EQ(s.NumElements(), 1);
  EXPECT_EQ(s.ToFloat32(), (std::vector<float>{-7}));

  NpyArray empty = MakeNpyFloat32({0, 4}, nullptr);
  WriteNpy(dir + "/empty.npy", empty);
  EXPECT_EQ(ReadNpy(dir + "/empty.npy").NumElements(), 0);
}

TEST(Npy, ConvertsEveryIntegerType) {
  struct Case { const char* dtype; std::string bytes; float expected; };
  const int8_t i1 = -5; const int16_t i2 = -300; const int32_t i4 = -70000; const uint32_t u4 = 4000000000u;
  const uint8_t u1 = 200; const double f8 = 0.1; const uint8_t b1 = 1;
  const std::vector<Case> cases = {
      {"|i1", std::string(reinterpret_cast<const char*>(&i1), 1), -5.0f},
      {"<i2", std::string(reinterpret_cast<const char*>(&i2), 2), -300.0f},
      {"<i4", std::string(reinterpret_cast<const char*>(&i4), 4), -70000.0f},
      {"<u4", std::string(reinterpret_cast<const char*>(&u4), 4), 4e9f},
      {"|u1", std::string(reinterpret_cast<const char*>(&u1), 1), 200.0f},
      {"<f8", std::string(reinterpret_cast<const char*>(&f8), 8), 0.1f},
      {"|b1", std::string(reinterpret_cast<const char*>(&b1), 1), 1.0f},
  };
  for (const auto& c : cases) {
    NpyArray a;
    a.dtype = c.dtype;
    a.shape = {1};
    a.data = c.bytes;
    EXPECT_EQ(a.ToFloat32(), std::vector<float>{c.expected}) << c.dtype;
  }
}

TEST(Npy, ReadsVersion2And3Headers) {
  const std::string dir = testing::TempDir();
  const float v[2] = {4.0f, 5.0f};
  const std::string data(reinterpret_cast<const char*>(v), sizeof(v));
  for (int major : {2, 3}) {
    const std::string path = dir + "/v" + std::to_string(major) + ".npy";
    WriteRaw(path, MakeNpyBytes("{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }", data, major));
    EXPECT_EQ(ReadNpy(path).ToFloat32(), (std::vector<float>{4.0f, 5.0f})) << major;
  }
  // Key order and quoting may differ from NumPy's own output.
  const std::string path = dir + "/reordered.npy";
  WriteRaw(path, MakeNpyBytes("{\"shape\": (1, 2), \"fortran_order\": False, \"descr\": \"<f4\"}", data));
  EXPECT_EQ(ReadNpy(path).shape, (std::vector<int64_t>{1, 2}));
}

TEST(Npy, RejectsBadFilesNamingFileAndProblem) {
  const std::string dir = testing::TempDir();
  const float v[4] = {1, 2, 3, 4};
  const std::string data(reinterpret_cast<const char*>(v), sizeof(v));

  ExpectReadError(dir + "/missing.npy", "cannot open");

  WriteRaw(dir + "/empty.npy", "");
  ExpectReadError(dir + "/empty.npy", "empty file");

  // A PNG signature passed as npy.
  WriteRaw(dir + "/image.npy", std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16));
  ExpectReadError(dir + "/image.npy", "not an npy file");

  WriteRaw(dir + "/short.npy", std::string("\x93NUMPY\x01", 7));
  ExpectReadError(dir + "/short.npy", "truncated npy header");

  const std::string good = MakeNpyBytes("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 2), }", data);
  WriteRaw(dir + "/truncated.npy", good.substr(0, good.size() - 3));
  ExpectReadError(dir + "/truncated.npy", "truncated data: expected 16 bytes for shape (2, 2) of <f4, got 13");

  WriteRaw(dir + "/trailing.npy", good + "xx");
  ExpectReadError(dir + "/trailing.npy", "unexpected trailing data");

  WriteRaw(dir + "/header_cut.npy", good.substr(0, 30));
  ExpectReadError(dir + "/header_cut.npy", "truncated npy header");

  WriteRaw(dir + "/fortran.npy", MakeNpyBytes("{'descr': '<f4', 'fortran_order': True, 'shape': (2, 2), }", data));
  ExpectReadError(dir + "/fortran.npy", "Fortran-order");

  WriteRaw(dir + "/big.npy", MakeNpyBytes("{'descr': '>f4', 'fortran_order': False, 'shape': (2, 2), }", data));
  ExpectReadError(dir + "/big.npy", "big-endian");

  WriteRaw(dir + "/complex.npy", MakeNpyBytes("{'descr': '<c8', 'fortran_order': False, 'shape': (2,), }", data));
  ExpectReadError(dir + "/complex.npy", "unsupported dtype '<c8'");

  WriteRaw(dir + "/object.npy", MakeNpyBytes("{'descr': '|O', 'fortran_order': False, 'shape': (2,), }", data));
  ExpectReadError(dir + "/object.npy", "unsupported dtype");

  WriteRaw(dir + "/garbled.npy", MakeNpyBytes("{'descr': '<f4', 'fortran_order': Maybe, 'shape': (4,), }", data));
  ExpectReadError(dir + "/garbled.npy", "malformed npy header");

  WriteRaw(dir + "/noshape.npy", MakeNpyBytes("{'descr': '<f4', 'fortran_order': False}", data));
  ExpectReadError(dir + "/noshape.npy", "malformed npy header");

  WriteRaw(dir + "/version.npy", MakeNpyBytes("{'descr': '<f4', 'fortran_order': False, 'shape': (4,), }", data, 4));
  ExpectReadError(dir + "/version.npy", "unsupported npy format version 4.0");

  // A length field claiming 4 GiB of header must not allocate it.
  std::string huge = std::string("\x93NUMPY\x02\x00", 8) + std::string("\xff\xff\xff\xff", 4) + "{";
  WriteRaw(dir + "/huge_header.npy", huge);
  ExpectReadError(dir + "/huge_header.npy", "header length");

  // A shape whose byte count overflows.
  WriteRaw(dir + "/overflow.npy",
           MakeNpyBytes("{'descr': '<f8', 'fortran_order': False, 'shape': (4611686018427387904, 4), }", data));
  ExpectReadError(dir + "/overflow.npy", "too large");
}

TEST(Npy, WriteRejectsInconsistentArrays) {
  const std::string path = testing::TempDir() + "/bad.npy";
  NpyArray a = MakeNpyFloat32({2}, std::vector<float>{1, 2});
  a.shape = {3};
  EXPECT_THROW(WriteNpy(path, a), Error);
  a.shape = {2};
  a.dtype = "<c8";
  EXPECT_THROW(WriteNpy(path, a), Error);
  EXPECT_THROW(MakeNpyFloat32({2, 2}, std::vector<float>{1, 2}), Error);
  std::ifstream in(path);
  EXPECT_FALSE(in.good());  // nothing was written
}

}  // namespace
}  // namespace spade
