#include "spade/io/pnm.h"

#include <gtest/gtest.h>

#include <string>

#include "spade/testing/testing.h"

namespace spade {
namespace {

std::string Bytes(std::initializer_list<int> values) {
  std::string s;
  for (int v : values) s.push_back(static_cast<char>(v));
  return s;
}

void ExpectDecodeError(const std::string& bytes, const std::string& problem, const ImageReadOptions& options = {}) {
  testing::ExpectErrorContaining([&] { DecodePnmToRgb(bytes, "in.pnm", options); }, {"in.pnm", problem});
}

TEST(Pnm, PpmRoundTripKeepsRgbOrderAndHeaderComments) {
  ImageU8 image({2, 3}, 3);
  for (size_t i = 0; i < image.data.size(); ++i) image.data[i] = static_cast<uint8_t>(i * 13 + 1);
  const std::string encoded = EncodePnm(image, "x.ppm");
  EXPECT_EQ(encoded.substr(0, 11), "P6\n3 2\n255\n");
  const ImageU8 back = DecodePnmToRgb(encoded, "x.ppm");
  EXPECT_EQ(back.size, image.size);
  EXPECT_EQ(back.data, image.data);
  // Comments and any whitespace between the header fields, as other writers (GIMP, netpbm) put them.
  const std::string commented = "P6 # written by a camera driver\n3\t2\r\n# maxval next\n255\n" +
                                encoded.substr(11);
  EXPECT_EQ(DecodePnmToRgb(commented, "c.ppm").data, image.data);
}

TEST(Pnm, GreyIsReplicatedToRgbAndWrittenAsPgm) {
  ImageU8 grey({1, 2}, 1);
  grey.data = {7, 250};
  const std::string encoded = EncodePnm(grey, "g.pgm");
  EXPECT_EQ(encoded.substr(0, 2), "P5");
  const ImageU8 rgb = DecodePnmToRgb(encoded, "g.pgm");
  EXPECT_EQ(rgb.channels, 3);
  EXPECT_EQ(rgb.data, (std::vector<uint8_t>{7, 7, 7, 250, 250, 250}));
}

TEST(Pnm, SixteenBitAndOtherMaxvalsScaleToEightBits) {
  // 16-bit big-endian, maxval 65535: 0 -> 0, 65535 -> 255, 32896 (0x8080) -> 128.
  const std::string p16 = "P5\n3 1\n65535\n" + Bytes({0x00, 0x00, 0xff, 0xff, 0x80, 0x80});
  EXPECT_EQ(DecodePnmToRgb(p16, "p16.pgm").data, (std::vector<uint8_t>{0, 0, 0, 255, 255, 255, 128, 128, 128}));
  // 12-bit camera data in 2 bytes: maxval 4095 -> 255; 2048 -> round(2048*255/4095) = 128.
  const std::string p12 = "P5\n2 1\n4095\n" + Bytes({0x0f, 0xff, 0x08, 0x00});
  EXPECT_EQ(DecodePnmToRgb(p12, "p12.pgm").data, (std::vector<uint8_t>{255, 255, 255, 128, 128, 128}));
  // maxval 100 in one byte: 50 -> round(127.5) = 128.
  const std::string p100 = "P5\n1 1\n100\n" + Bytes({50});
  EXPECT_EQ(DecodePnmToRgb(p100, "p100.pgm").data, (std::vector<uint8_t>{128, 128, 128}));
}

TEST(Pnm, HostileOrUnsupportedFilesAreRefusedNamingTheFile) {
  // A 20-byte file that declares 20000x20000: refused from the header, nothing allocated.
  ExpectDecodeError("P6\n20000 20000\n255\n" + std::string(4, 'x'), "20000x20000");
  ImageReadOptions small;
  small.max_pixels = 10;
  ExpectDecodeError("P5\n4 4\n255\n" + std::string(16, 'x'), "limit", small);
  ExpectDecodeError("P6\n4 4\n255\n" + std::string(47, 'x'), "in.pnm");       // one byte short
  ExpectDecodeError("P5\n2 1\n65535\n" + Bytes({0, 1, 0}), "in.pnm");         // odd 16-bit data
  ExpectDecodeError("P5\n1 1\n0\n" + Bytes({0}), "maximum value");
  ExpectDecodeError("P5\n1 1\n200\n" + Bytes({201}), "exceeds the maximum value 200");
  ExpectDecodeError("P3\n1 1\n255\n1 2 3\n", "ASCII or bitmap");
  ExpectDecodeError("P6\n-3 2\n255\n", "malformed PNM header");
  ExpectDecodeError("\x89PNG\r\n\x1a\n", "not a PNM image");
  // A header that under-declares the size (4x4 data, 2x2 header): refused, not read as a wrong picture.
  ExpectDecodeError("P5\n2 2\n255\n" + std::string(16, 'x'), "holds 12 bytes after the 2x2 pixels");
  EXPECT_EQ(DecodePnmToRgb("P5\n1 1\n255\n" + Bytes({7}) + "\n", "nl.pgm").data, (std::vector<uint8_t>{7, 7, 7}));
  testing::ExpectErrorContaining([] { EncodePnm(ImageU8({2, 2}, 4), "out.ppm"); }, {"out.ppm", "4 channels"});
}

TEST(Pnm, ExtensionsAreRecognisedCaseInsensitively) {
  EXPECT_TRUE(IsPnmExtension("a/b.ppm"));
  EXPECT_TRUE(IsPnmExtension("B.PGM"));
  EXPECT_TRUE(IsPnmExtension("c.pnm"));
  EXPECT_FALSE(IsPnmExtension("d.png"));
  EXPECT_FALSE(IsPnmExtension("ppm"));
}

}  // namespace
}  // namespace spade
