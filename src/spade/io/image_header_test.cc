// Header checks of every image format: genuine headers pass with their declared size; bombs (small files
// declaring huge images), lying sizes, zero/negative sizes and absurd channel counts are refused with a message
// naming the file and the problem, before anything is decoded.
#include "spade/io/image_header.h"

#include <gtest/gtest.h>

#include <string>

#include "spade/util/check.h"

namespace spade {
namespace {

std::string Be32(uint32_t v) {
  return {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8), static_cast<char>(v)};
}
std::string Be16(uint32_t v) { return {static_cast<char>(v >> 8), static_cast<char>(v)}; }
std::string Le16(uint32_t v) { return {static_cast<char>(v), static_cast<char>(v >> 8)}; }
std::string Le32(uint32_t v) {
  return {static_cast<char>(v), static_cast<char>(v >> 8), static_cast<char>(v >> 16), static_cast<char>(v >> 24)};
}

std::string PngChunk(const std::string& type, const std::string& data) {
  return Be32(static_cast<uint32_t>(data.size())) + type + data + Be32(0);  // CRC is not checked by the header
}
std::string Png(uint32_t width, uint32_t height, size_t idat_bytes, int colour_type = 2, int bits = 8) {
  const std::string ihdr = Be32(width) + Be32(height) + std::string{static_cast<char>(bits),
                           static_cast<char>(colour_type), 0, 0, 0};
  return std::string("\x89PNG\r\n\x1a\n", 8) + PngChunk("IHDR", ihdr) +
         PngChunk("IDAT", std::string(idat_bytes, '\x01')) + PngChunk("IEND", "");
}

std::string Jpeg(uint32_t width, uint32_t height, int components, size_t body = 100, unsigned sof = 0xC0) {
  std::string sof_segment = std::string{'\xff', static_cast<char>(sof)} + Be16(8 + 3 * components) + '\x08' +
                            Be16(height) + Be16(width) + static_cast<char>(components);
  for (int c = 0; c < components; ++c) sof_segment += std::string{static_cast<char>(c + 1), '\x11', 0};
  return std::string("\xff\xd8", 2) + std::string("\xff\xe0", 2) + Be16(16) + std::string(14, 'J') + sof_segment +
         std::string("\xff\xda", 2) + Be16(8) + std::string(6, 0) + std::string(body, '\x55') +
         std::string("\xff\xd9", 2);
}

// Little-endian classic TIFF with one page; entries (tag, type, count, value) with inline values.
struct TiffEntry {
  uint16_t tag, type;
  uint32_t count, value;
};
std::string Tiff(const std::vector<TiffEntry>& entries, size_t data_bytes) {
  std::string t = std::string("II*\0", 4) + Le32(8) + Le16(static_cast<uint32_t>(entries.size()));
  for (const auto& e : entries) {
    t += Le16(e.tag) + Le16(e.type) + Le32(e.count);
    t += e.type == 3 ? Le16(e.value) + Le16(0) : Le32(e.value);
  }
  t += Le32(0);  // no next page
  return t + std::string(data_bytes, '\x07');
}
// A w x h RGB 8-bit strip image whose data (strip_bytes at offset data_offset) follows the directory.
std::string StripTiff(uint32_t w, uint32_t h, uint32_t strip_bytes, uint32_t compression, size_t file_data,
                      uint32_t samples = 3) {
  const uint32_t data_offset = 8 + 2 + 9 * 12 + 4;
  return Tiff({{256, 4, 1, w}, {257, 4, 1, h}, {258, 3, 1, 8}, {259, 3, 1, compression}, {262, 3, 1, 2},
               {273, 4, 1, data_offset}, {277, 3, 1, samples}, {278, 4, 1, h}, {279, 4, 1, strip_bytes}},
              file_data);
}

std::string Exr(int32_t x_max, int32_t y_max) {
  std::string h = std::string("\x76\x2f\x31\x01", 4) + Le32(2);
  const std::string channel = std::string("Z\0", 2) + Le32(2) + std::string(4, 0) + Le32(1) + Le32(1);
  h += std::string("channels\0chlist\0", 16) + Le32(static_cast<uint32_t>(channel.size() + 1)) + channel + '\0';
  h += std::string("dataWindow\0box2i\0", 17) + Le32(16) + Le32(0) + Le32(0) + Le32(static_cast<uint32_t>(x_max)) +
       Le32(static_cast<uint32_t>(y_max));
  return h + '\0' + std::string(64, 0);
}

std::string Bmp(int32_t width, int32_t height, size_t data) {
  std::string b = "BM" + Le32(0) + Le32(0) + Le32(54) + Le32(40) + Le32(static_cast<uint32_t>(width)) +
                  Le32(static_cast<uint32_t>(height)) + Le16(1) + Le16(24) + Le32(0) + std::string(20, 0);
  return b + std::string(data, 0);
}

// Expects a refusal naming the file and containing `fragment`.
void ExpectRefused(const std::string& bytes, const std::string& fragment, const ImageReadOptions& options = {}) {
  try {
    const ImageHeader h = ReadImageHeader(bytes, "hostile.img", options);
    ADD_FAILURE() << "accepted: " << h.Describe() << " (expected '" << fragment << "')";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("hostile.img"), std::string::npos) << m;
    EXPECT_NE(m.find(fragment), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << "one line: " << m;
  }
}

TEST(ImageHeader, GenuineHeadersGiveTheirSize) {
  const ImageHeader png = ReadImageHeader(Png(968, 608, 200000), "a.png");
  EXPECT_EQ(png.format, "PNG");
  EXPECT_EQ(png.width, 968);
  EXPECT_EQ(png.height, 608);
  EXPECT_EQ(png.channels, 3);
  EXPECT_EQ(png.bits_per_sample, 8);
  const ImageHeader jpeg = ReadImageHeader(Jpeg(4000, 3000, 3, 300000), "a.jpg");
  EXPECT_EQ(jpeg.format, "JPEG");
  EXPECT_EQ(jpeg.width, 4000);
  EXPECT_EQ(jpeg.height, 3000);
  EXPECT_EQ(jpeg.channels, 3);
  const ImageHeader tiff = ReadImageHeader(StripTiff(64, 48, 64 * 48 * 3, 1, 64 * 48 * 3), "a.tiff");
  EXPECT_EQ(tiff.format, "TIFF");
  EXPECT_EQ(tiff.width, 64);
  EXPECT_EQ(tiff.height, 48);
  EXPECT_EQ(tiff.channels, 3);
  EXPECT_EQ(tiff.DecodedBytes(), 64 * 48 * 3);
  const ImageHeader exr = ReadImageHeader(Exr(639, 479), "a.exr");
  EXPECT_EQ(exr.width, 640);
  EXPECT_EQ(exr.height, 480);
  EXPECT_EQ(exr.channels, 1);
  const ImageHeader bmp = ReadImageHeader(Bmp(10, -4, 4 * 32), "a.bmp");  // negative height: top-down rows
  EXPECT_EQ(bmp.height, 4);
  const ImageHeader pfm = ReadImageHeader("Pf\n3 2\n-1\n" + std::string(24, 0), "a.pfm");
  EXPECT_EQ(pfm.width, 3);
  EXPECT_EQ(pfm.height, 2);
  const ImageHeader pnm = ReadImageHeader("P6\n# comment\n4 2\n255\n" + std::string(24, 0), "a.ppm");
  EXPECT_EQ(pnm.width, 4);
  EXPECT_EQ(pnm.channels, 3);
}

TEST(ImageHeader, BombsAboveThePixelLimitAreRefused) {
  // 20000 x 20000 in files of a few kB to 1 MB: every format.
  ExpectRefused(Png(20000, 20000, 1 << 20), "declares 20000x20000 (400 MP), above the 50 MP limit");
  ExpectRefused(Jpeg(60000, 60000, 3, 1 << 16), "declares 60000x60000");
  ExpectRefused(StripTiff(20000, 20000, 1000, 8, 1000), "declares 20000x20000");
  ExpectRefused(Exr(19999, 19999), "EXR header declares 20000x20000");
  ExpectRefused(Bmp(20000, 20000, 100), "declares 20000x20000");
  ExpectRefused("Pf\n20000 20000\n-1\n" + std::string(100, 0), "PFM header declares 20000x20000");
  ExpectRefused("P6\n20000 20000\n255\n" + std::string(100, 0), "PNM header declares 20000x20000");
  ExpectRefused(std::string("RIFF") + Le32(30) + "WEBPVP8X" + Le32(10) + std::string(4, 0) +
                    std::string("\x3f\x9c\x00\x3f\x9c\x00", 6) + std::string(16, 0),
                "WebP header declares 40000x40000");
  // A huge tile in a small tiled TIFF (the decoder allocates one tile).
  ExpectRefused(Tiff({{256, 4, 1, 16}, {257, 4, 1, 16}, {258, 3, 1, 8}, {277, 3, 1, 1}, {322, 4, 1, 1 << 20},
                      {323, 4, 1, 1 << 20}, {324, 4, 1, 0}, {325, 4, 1, 16}},
                     16),
                "tiles");
  // The limit is an option: the same PNG passes with a higher one, and a lower limit refuses small images.
  ImageReadOptions huge;
  huge.max_pixels = 500'000'000;
  EXPECT_EQ(ReadImageHeader(Png(20000, 20000, 2 << 20), "ok.png", huge).width, 20000);
  ImageReadOptions small;
  small.max_pixels = 1000;
  ExpectRefused(Png(100, 100, 1000), "declares 100x100 (10000 pixels), above the 1000 pixels limit", small);
  // At the largest limit (2^40 pixels) two sides whose product wraps int64, or one side wider than an int, are
  // still refused: 12884901892 x 1431655765 wraps to 1431655764 pixels if multiplied.
  ImageReadOptions largest;
  largest.max_pixels = kMaxSupportedImagePixels;
  ExpectRefused("P5\n12884901892 1431655765\n255\n" + std::string(100, 0), "a side above 2147483647 pixels",
                largest);
  ExpectRefused("P5\n1048577 1048577\n255\n" + std::string(100, 0), "declares 1048577x1048577", largest);
}

TEST(ImageHeader, LyingHeadersAreRefused) {
  // Below the pixel limit, but the file cannot hold the data it declares.
  ExpectRefused(Png(5000, 5000, 100), "cannot decode to more than");  // deflate: at most 1032:1
  ExpectRefused(Jpeg(7000, 7000, 3, 10), "cannot hold that many 8x8 blocks");
  ExpectRefused(StripTiff(4000, 4000, 100, 1, 100), "holds only 100 bytes of pixel data");       // uncompressed
  ExpectRefused(StripTiff(4000, 4000, 1 << 20, 5, 100), "past the end of the");                   // offset + count
  ExpectRefused(Bmp(4000, 4000, 10), "holds only 10 bytes of pixel data");
  ExpectRefused("Pf\n4000 4000\n-1\n" + std::string(10, 0), "holds only 10 bytes");
  ExpectRefused("P5\n4000 4000\n255\n" + std::string(10, 0), "holds only 10 bytes");
}

TEST(ImageHeader, ZeroNegativeAndAbsurdFieldsAreRefused) {
  ExpectRefused(Png(0, 10, 100), "invalid size 0x10");
  ExpectRefused(Bmp(-5, 10, 100), "invalid size -5x10");
  ExpectRefused("Pf\n-3 2\n-1\n" + std::string(24, 0), "invalid size -3x2");
  ExpectRefused(Exr(-10, 5), "invalid size -9x6");
  ExpectRefused(Jpeg(100, 0, 3), "height 0");
  ExpectRefused(Jpeg(100, 100, 200, 3000), "200 channels");
  ExpectRefused(StripTiff(16, 16, 16 * 16 * 60000, 1, 10, 60000), "60000 channels");
  ExpectRefused(Png(10, 10, 100, 9), "PNG colour type 9");
  ExpectRefused(Png(10, 10, 100, 2, 7), "PNG bit depth 7");
}

TEST(ImageHeader, TruncatedAndUnknownFilesAreRefused) {
  const std::string png = Png(10, 10, 100);
  ExpectRefused(png.substr(0, 20), "not a readable image");
  ExpectRefused(Jpeg(10, 10, 3).substr(0, 12), "not a readable image");
  ExpectRefused(StripTiff(10, 10, 300, 1, 300).substr(0, 40), "not a readable image (TIFF directory");
  ExpectRefused("this is text, not an image", "unknown format");
  ExpectRefused(std::string("\x89PNG\r\n\x1a\n", 8) + PngChunk("IHDR", std::string(13, 0)).substr(0, 10),
                "not a readable image");
  // A directory that points at itself must not loop.
  std::string loop = StripTiff(10, 10, 300, 1, 300);
  const size_t next = 8 + 2 + 9 * 12;
  loop.replace(next, 4, Le32(8));
  ExpectRefused(loop, "loop");
}

TEST(ImageHeader, MultiPageTiffChecksEveryPage) {
  // Page 1 is small and honest, page 2 declares 30000 x 30000.
  std::string t = std::string("II*\0", 4) + Le32(8);
  auto directory = [](uint32_t w, uint32_t h, uint32_t data_offset, uint32_t next) {
    std::string d = Le16(6);
    for (const TiffEntry& e : std::vector<TiffEntry>{{256, 4, 1, w}, {257, 4, 1, h}, {258, 3, 1, 8},
                                                     {273, 4, 1, data_offset}, {277, 3, 1, 1}, {279, 4, 1, 16}}) {
      d += Le16(e.tag) + Le16(e.type) + Le32(e.count) + (e.type == 3 ? Le16(e.value) + Le16(0) : Le32(e.value));
    }
    return d + Le32(next);
  };
  const uint32_t dir_bytes = 2 + 6 * 12 + 4, second = 8 + dir_bytes, data = second + dir_bytes;
  t += directory(4, 4, data, second) + directory(30000, 30000, data, 0) + std::string(16, 0);
  ExpectRefused(t, "on page 2");
}

}  // namespace
}  // namespace spade
