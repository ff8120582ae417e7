// Hostile inputs (part of the bad-input catalogue, bad_input_test.cc): small files whose headers declare huge
// images (decompression bombs of every image format, a multi-gigabyte npy shape), headers that lie about the
// data, zero or negative sizes and absurd channel counts. Every `spade` command that reads them must refuse
// with one line naming the file, the declared size and the limit, exit 2, write nothing, and stay small: each
// run is limited to 1 GiB of address space (so a regression fails here instead of taking the machine down) and
// its peak RSS must stay under 200 MB. Each case prints its time, peak memory and message (the closing notes
// quote this table).
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "spade/checkpoint/hashinit.h"
#include "spade/checkpoint/torch_checkpoint.h"
#include "spade/core/image.h"
#include "spade/io/image_io.h"
#include "spade/testing/testing.h"
#include "spade/util/string_util.h"

#ifdef SPADE_TEST_HAVE_ZLIB
#include <zlib.h>
#endif

namespace spade {
namespace {

namespace fs = std::filesystem;

constexpr unsigned long long kAddressSpaceLimit = 1ull << 30;  // 1 GiB, as `ulimit -v 1048576`
constexpr long long kMaxPeakRssKb = 200 * 1000;                  // 200 MB

std::string Be32(uint32_t v) {
  return {static_cast<char>(v >> 24), static_cast<char>(v >> 16), static_cast<char>(v >> 8), static_cast<char>(v)};
}
std::string Le16(uint32_t v) { return {static_cast<char>(v), static_cast<char>(v >> 8)}; }
std::string Le32(uint32_t v) {
  return {static_cast<char>(v), static_cast<char>(v >> 8), static_cast<char>(v >> 16), static_cast<char>(v >> 24)};
}

#ifdef SPADE_TEST_HAVE_ZLIB
std::string PngChunk(const std::string& type, const std::string& data) {
  const std::string body = type + data;
  const uLong crc = crc32(0L, reinterpret_cast<const Bytef*>(body.data()), static_cast<uInt>(body.size()));
  return Be32(static_cast<uint32_t>(data.size())) + body + Be32(static_cast<uint32_t>(crc));
}

// A genuine decompression bomb: a valid PNG of width x height black RGB pixels, deflated at level 9 (~1 MB for
// 20000 x 20000, 1.2 GB decoded). Built row by row, so making it costs no memory either.
std::string PngBomb(uint32_t width, uint32_t height) {
  z_stream z{};
  deflateInit(&z, 9);
  const std::string row(1 + static_cast<size_t>(width) * 3, '\0');  // filter byte 0 + black pixels
  std::string idat;
  std::vector<unsigned char> out(1 << 16);
  for (uint32_t r = 0; r < height; ++r) {
    z.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(row.data()));
    z.avail_in = static_cast<uInt>(row.size());
    const int flush = r + 1 == height ? Z_FINISH : Z_NO_FLUSH;
    do {
      z.next_out = out.data();
      z.avail_out = static_cast<uInt>(out.size());
      deflate(&z, flush);
      idat.append(reinterpret_cast<char*>(out.data()), out.size() - z.avail_out);
    } while (z.avail_out == 0);
  }
  deflateEnd(&z);
  const std::string ihdr = Be32(width) + Be32(height) + std::string{8, 2, 0, 0, 0};
  return std::string("\x89PNG\r\n\x1a\n", 8) + PngChunk("IHDR", ihdr) + PngChunk("IDAT", idat) +
         PngChunk("IEND", "");
}
#else
std::string PngChunk(const std::string& type, const std::string& data) {
  return Be32(static_cast<uint32_t>(data.size())) + type + data + Be32(0);
}
std::string PngBomb(uint32_t width, uint32_t height) {  // header-level bomb (no zlib to build the real one)
  const std::string ihdr = Be32(width) + Be32(height) + std::string{8, 2, 0, 0, 0};
  return std::string("\x89PNG\r\n\x1a\n", 8) + PngChunk("IHDR", ihdr) +
         PngChunk("IDAT", std::string(1 << 20, '\x01')) + PngChunk("IEND", "");
}
#endif

std::string PngHeaderOnly(uint32_t width, uint32_t height, size_t idat_bytes, int bits = 8, int colour = 2) {
  const std::string ihdr = Be32(width) + Be32(height) + std::string{static_cast<char>(bits), static_cast<char>(colour),
                                                                    0, 0, 0};
  return std::string("\x89PNG\r\n\x1a\n", 8) + PngChunk("IHDR", ihdr) +
         PngChunk("IDAT", std::string(idat_bytes, '\x01')) + PngChunk("IEND", "");
}

std::string JpegHeader(uint32_t width, uint32_t height, size_t body) {
  std::string sof = std::string("\xff\xc0", 2) + std::string{0, 17, 8} + static_cast<char>(height >> 8) +
                    static_cast<char>(height) + static_cast<char>(width >> 8) + static_cast<char>(width) + '\x03';
  for (int c = 1; c <= 3; ++c) sof += std::string{static_cast<char>(c), '\x11', 0};
  return std::string("\xff\xd8", 2) + sof + std::string("\xff\xda", 2) + std::string{0, 12, 3} + std::string(9, 0) +
         std::string(body, '\x55') + std::string("\xff\xd9", 2);
}

struct TiffEntry {
  uint16_t tag, type;
  uint32_t count, value;
};
std::string TiffPage(const std::vector<TiffEntry>& entries, uint32_t next) {
  std::string d = Le16(static_cast<uint32_t>(entries.size()));
  for (const auto& e : entries) {
    d += Le16(e.tag) + Le16(e.type) + Le32(e.count) + (e.type == 3 ? Le16(e.value) + Le16(0) : Le32(e.value));
  }
  return d + Le32(next);
}
std::string StripTiff(uint32_t w, uint32_t h, uint32_t samples, uint32_t compression, uint32_t strip_bytes,
                      size_t data) {
  return std::string("II*\0", 4) + Le32(8) +
         TiffPage({{256, 4, 1, w}, {257, 4, 1, h}, {258, 3, 1, 8}, {259, 3, 1, compression}, {273, 4, 1, 130},
                   {277, 3, 1, samples}, {278, 4, 1, h}, {279, 4, 1, strip_bytes}},
                  0) +
         std::string(130 - (8 + 2 + 8 * 12 + 4), '\0') + std::string(data, '\x07');
}
std::string TiledTiff(uint32_t tile) {
  return std::string("II*\0", 4) + Le32(8) +
         TiffPage({{256, 4, 1, 64}, {257, 4, 1, 64}, {258, 3, 1, 8}, {259, 3, 1, 8}, {277, 3, 1, 3},
                   {322, 4, 1, tile}, {323, 4, 1, tile}, {324, 4, 1, 8}, {325, 4, 1, 16}},
                  0) +
         std::string(64, '\x07');
}
// Page 1: an honest 4 x 4 grey image; page 2 declares 30000 x 30000.
std::string MultiPageTiff() {
  const uint32_t dir = 2 + 6 * 12 + 4, second = 8 + dir, data = second + dir;
  auto page = [&](uint32_t w, uint32_t h, uint32_t next) {
    return TiffPage({{256, 4, 1, w}, {257, 4, 1, h}, {258, 3, 1, 8}, {273, 4, 1, data}, {277, 3, 1, 1},
                     {279, 4, 1, 16}},
                    next);
  };
  return std::string("II*\0", 4) + Le32(8) + page(4, 4, second) + page(30000, 30000, 0) + std::string(16, '\0');
}

std::string ExrHeader(int32_t width, int32_t height) {
  std::string h = std::string("\x76\x2f\x31\x01", 4) + Le32(2);
  const std::string channel = std::string("Z\0", 2) + Le32(2) + std::string(4, 0) + Le32(1) + Le32(1);
  h += std::string("channels\0chlist\0", 16) + Le32(static_cast<uint32_t>(channel.size() + 1)) + channel + '\0';
  h += std::string("compression\0compression\0", 24) + Le32(1) + '\x03';
  h += std::string("dataWindow\0box2i\0", 17) + Le32(16) + Le32(0) + Le32(0) +
       Le32(static_cast<uint32_t>(width - 1)) + Le32(static_cast<uint32_t>(height - 1));
  return h + '\0' + std::string(256, '\0');
}

std::string BmpHeader(int32_t width, int32_t height, size_t data) {
  return "BM" + Le32(0) + Le32(0) + Le32(54) + Le32(40) + Le32(static_cast<uint32_t>(width)) +
         Le32(static_cast<uint32_t>(height)) + Le16(1) + Le16(24) + Le32(0) + std::string(20, '\0') +
         std::string(data, '\0');
}

std::string WebpHeader(uint32_t width, uint32_t height) {
  const uint32_t w = width - 1, h = height - 1;
  return "RIFF" + Le32(30) + "WEBPVP8X" + Le32(10) + std::string(4, '\0') +
         std::string{static_cast<char>(w), static_cast<char>(w >> 8), static_cast<char>(w >> 16),
                     static_cast<char>(h), static_cast<char>(h >> 8), static_cast<char>(h >> 16)} +
         std::string(16, '\0');
}

// A 1 kB .npy whose header declares 100000 x 100000 float32 (40 GB).
std::string NpyHeader(const std::string& shape) {
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + shape + "), }";
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  return std::string("\x93NUMPY\x01\x00", 8) + Le16(static_cast<uint32_t>(header.size())) + header +
         std::string(1024, '\0');
}

struct Files {
  std::string dir, image, sparse, backbone, calib;
};

const Files& GetFiles() {
  static const Files files = [] {
    Files f;
    f.dir = testing::TempDir();
    ImageU8 image({48, 64}, 3);
    for (size_t i = 0; i < image.data.size(); ++i) image.data[i] = static_cast<uint8_t>((i * 37) % 251);
    f.image = f.dir + "/frame.png";
    WriteRgbImage(f.image, image);
    f.sparse = f.dir + "/points.csv";
    testing::WriteRaw(f.sparse, "row,column,depth\n10.5,20.5,1.5\n30.5,40.5,2.0\n20.5,50.5,2.5\n40.5,10.5,3.0\n");
    f.backbone = f.dir + "/depth_anything_v2_vits.pth";
    SaveTorchCheckpoint(f.backbone, MakeHashinitStateDict(ReadKeyTable(testing::FixturePath("dav2_vits_keys.tsv"))));
    f.calib = f.dir + "/calib.txt";
    testing::WriteRaw(f.calib, "cam0=[1000 0 32; 0 1000 24; 0 0 1]\ncam1=[1000 0 32; 0 1000 24; 0 0 1]\ndoffs=0\n"
                               "baseline=100\nwidth=64\nheight=48\n");
    return f;
  }();
  return files;
}

std::string OutDir() {
  const std::string dir = testing::TempDir() + "/out";
  fs::create_directories(dir);
  return dir;
}

// Runs `spade <args>` under the limits and checks the refusal: exit 2, a single line "spade <command>: error:"
// holding every needle, no LibTorch frame list, no output left behind, peak RSS under 200 MB.
void ExpectRefusal(const std::string& name, const std::string& args, const std::vector<std::string>& needles,
                   const std::string& out_dir) {
  SCOPED_TRACE(name + ": spade " + args);
  const testing::LimitedCommandResult run =
      testing::RunCommandLimited(std::string(SPADE_EXE_PATH) + " " + args, kAddressSpaceLimit);
  const std::string& output = run.result.output;
  EXPECT_EQ(run.result.exit_code, 2) << output;
  const size_t error = output.find(": error: ");
  ASSERT_NE(error, std::string::npos) << output;
  const size_t line_start = output.rfind('\n', error) == std::string::npos ? 0 : output.rfind('\n', error) + 1;
  const std::string line = output.substr(line_start, output.find('\n', error) - line_start);
  EXPECT_EQ(line.rfind("spade ", 0), 0u) << line;
  for (const std::string& needle : needles) EXPECT_NE(line.find(needle), std::string::npos) << needle << " in: " << line;
  EXPECT_EQ(output.find("frame #"), std::string::npos) << output;
  EXPECT_EQ(output.find("terminate called"), std::string::npos) << output;
  EXPECT_LT(run.peak_rss_kb, kMaxPeakRssKb) << output;
  std::vector<std::string> left;
  for (const auto& e : fs::recursive_directory_iterator(out_dir)) left.push_back(e.path().string());
  EXPECT_TRUE(left.empty()) << "left behind: " << (left.empty() ? "" : left[0]);
  std::printf("[hostile] %-28s %5.2f s  peak RSS %4lld MB  %s\n", name.c_str(), run.seconds, run.peak_rss_kb / 1000,
              line.c_str());
}

std::string Write(const std::string& name, const std::string& bytes) {
  const std::string path = GetFiles().dir + "/" + name;
  testing::WriteRaw(path, bytes);
  return path;
}

std::string Infer(const std::string& image, const std::string& sparse, const std::string& out_dir,
                  const std::string& extra = "") {
  const Files& f = GetFiles();
  return "infer --image '" + image + "' --sparse '" + sparse + "' --backbone '" + f.backbone + "' --out '" +
         out_dir + "/depth.npy' --color '" + out_dir + "/depth.png' " + extra;
}

TEST(HostileInput, ImageBombsOfEveryFormatAreRefusedBeforeDecoding) {
  SPADE_REQUIRE_SHARED();
  const Files& f = GetFiles();
  const std::string o = OutDir();
  const std::string png = Write("bomb.png", PngBomb(20000, 20000));
  std::printf("[hostile] bomb.png: %zu bytes declaring 20000x20000 RGB (1.2 GB decoded)\n",
              static_cast<size_t>(fs::file_size(png)));
  const std::string limit = "above the 50 MP limit";
  ExpectRefusal("PNG bomb 20000x20000", Infer(png, f.sparse, o), {png, "declares 20000x20000 (400 MP)", limit}, o);
  ExpectRefusal("JPEG bomb 60000x60000", Infer(Write("bomb.jpg", JpegHeader(60000, 60000, 1 << 20)), f.sparse, o),
                {"bomb.jpg", "declares 60000x60000", limit}, o);
  ExpectRefusal("TIFF bomb 20000x20000", Infer(Write("bomb.tiff", StripTiff(20000, 20000, 3, 8, 4096, 4096)), f.sparse, o),
                {"bomb.tiff", "declares 20000x20000", limit}, o);
  ExpectRefusal("TIFF tile 1048576^2", Infer(Write("tiles.tiff", TiledTiff(1 << 20)), f.sparse, o),
                {"tiles.tiff", "declares 1048576x1048576 tiles", limit}, o);
  ExpectRefusal("TIFF page 2 30000x30000", Infer(Write("pages.tiff", MultiPageTiff()), f.sparse, o),
                {"pages.tiff", "declares 30000x30000 on page 2"}, o);
  ExpectRefusal("BMP bomb 20000x20000", Infer(Write("bomb.bmp", BmpHeader(20000, 20000, 1024)), f.sparse, o),
                {"bomb.bmp", "declares 20000x20000"}, o);
  ExpectRefusal("PPM bomb 20000x20000", Infer(Write("bomb.ppm", "P6\n20000 20000\n255\n" + std::string(1024, 0)), f.sparse, o),
                {"bomb.ppm", "declares 20000x20000"}, o);
  ExpectRefusal("WebP bomb 16384x16384", Infer(Write("bomb.webp", WebpHeader(16384, 16384)), f.sparse, o),
                {"bomb.webp", "declares 16384x16384"}, o);
  // The limit is an option; lowering it refuses the ordinary 48 x 64 frame, naming the flag.
  ExpectRefusal("--max-image-pixels 1000", Infer(f.image, f.sparse, o, "--max-image-pixels 1000"),
                {f.image, "declares 64x48", "--max-image-pixels"}, o);
}

TEST(HostileInput, DepthAndArrayBombsAreRefusedBeforeAllocating) {
  SPADE_REQUIRE_SHARED();
  const Files& f = GetFiles();
  const std::string o = OutDir();
  ExpectRefusal("16-bit PNG sparse 30000^2",
                Infer(f.image, Write("sparse_bomb.png", PngHeaderOnly(30000, 30000, 1 << 20, 16, 0)), o,
                      "--sparse-encoding mm"),
                {"sparse_bomb.png", "declares 30000x30000"}, o);
  ExpectRefusal("EXR sparse 40000^2", Infer(f.image, Write("bomb.exr", ExrHeader(40000, 40000)), o),
                {"bomb.exr", "declares 40000x40000"}, o);
  ExpectRefusal("PFM sparse 50000^2", Infer(f.image, Write("bomb.pfm", "Pf\n50000 50000\n-1\n" + std::string(64, 0)), o),
                {"bomb.pfm", "declares 50000x50000"}, o);
  ExpectRefusal("npy 100000x100000 in 1 kB", Infer(f.image, Write("bomb.npy", NpyHeader("100000, 100000")), o),
                {"bomb.npy", "holds 10000000000 elements, above the limit"}, o);
}

TEST(HostileInput, LyingZeroAndAbsurdHeadersAreRefused) {
  SPADE_REQUIRE_SHARED();
  const Files& f = GetFiles();
  const std::string o = OutDir();
  ExpectRefusal("PNG 5000x5000 in 200 B", Infer(Write("liar.png", PngHeaderOnly(5000, 5000, 100)), f.sparse, o),
                {"liar.png", "cannot decode to more than"}, o);
  ExpectRefusal("JPEG 7000x7000 in 60 B", Infer(Write("liar.jpg", JpegHeader(7000, 7000, 4)), f.sparse, o),
                {"liar.jpg", "cannot hold that many 8x8 blocks"}, o);
  ExpectRefusal("TIFF 4000x4000, 100 B strip",
                Infer(Write("liar.tiff", StripTiff(4000, 4000, 3, 1, 100, 100)), f.sparse, o),
                {"liar.tiff", "holds only 100 bytes of pixel data"}, o);
  ExpectRefusal("TIFF strip past the end",
                Infer(Write("past.tiff", StripTiff(400, 400, 3, 8, 1 << 30, 100)), f.sparse, o),
                {"past.tiff", "past the end of the"}, o);
  ExpectRefusal("PNG width 0", Infer(Write("zero.png", PngHeaderOnly(0, 100, 100)), f.sparse, o),
                {"zero.png", "invalid size 0x100"}, o);
  ExpectRefusal("BMP width -5", Infer(Write("negative.bmp", BmpHeader(-5, 10, 100)), f.sparse, o),
                {"negative.bmp", "invalid size -5x10"}, o);
  ExpectRefusal("TIFF 60000 channels", Infer(Write("channels.tiff", StripTiff(16, 16, 60000, 1, 100, 100)), f.sparse, o),
                {"channels.tiff", "declares 60000 channels"}, o);
  ExpectRefusal("npy shape -1", Infer(f.image, Write("negative.npy", NpyHeader("-1, 100")), o),
                {"negative.npy"}, o);
}

TEST(HostileInput, StereoSparseAndRelativeRefuseBombsToo) {
  SPADE_REQUIRE_SHARED();
  const Files& f = GetFiles();
  const std::string o = OutDir();
  const std::string png = Write("stereo_bomb.png", PngBomb(20000, 20000));
  ExpectRefusal("stereo PNG bomb pair",
                "stereo --left '" + png + "' --right '" + png + "' --calib '" + f.calib + "' --out '" + o + "/p.csv'",
                {png, "declares 20000x20000"}, o);
  ExpectRefusal("sparse --from dvl PFM bomb",
                "sparse --from dvl --depth '" + Write("dvl_bomb.pfm", "Pf\n50000 50000\n-1\n" + std::string(64, 0)) +
                    "' --intrinsics '" + f.calib + "' --out '" + o + "/dvl.csv'",
                {"dvl_bomb.pfm", "declares 50000x50000"}, o);
  ExpectRefusal("relative PNG bomb",
                "relative --image '" + png + "' --backbone '" + f.backbone + "' --out '" + o + "/r.npy'",
                {png, "declares 20000x20000"}, o);
}

// Out of memory in the middle of a run (here: a 12 MP frame and the network in 1 GiB of address space) is one
// line and exit code 4, whether it surfaces as std::bad_alloc or as LibTorch's DefaultCPUAllocator error.
TEST(HostileInput, OutOfMemoryIsOneLineWithExitCode4) {
  SPADE_REQUIRE_SHARED();
  const Files& f = GetFiles();
  const std::string o = OutDir();
  const std::string big = f.dir + "/big_4000x3000.png";
  WriteRgbImage(big, ImageU8({3000, 4000}, 3, 90));
  const testing::LimitedCommandResult run =
      testing::RunCommandLimited(std::string(SPADE_EXE_PATH) + " " + Infer(big, f.sparse, o), kAddressSpaceLimit);
  const std::string& output = run.result.output;
  EXPECT_EQ(run.result.exit_code, 4) << output;
  EXPECT_NE(output.find("spade infer: error: not enough memory for spade infer ("), std::string::npos) << output;
  EXPECT_EQ(output.find("frame #"), std::string::npos) << output;
  EXPECT_EQ(output.find("terminate called"), std::string::npos) << output;
  std::printf("[hostile] %-28s %5.2f s  peak RSS %4lld MB  %s", "12 MP frame in 1 GiB", run.seconds,
              run.peak_rss_kb / 1000, output.substr(output.rfind("spade infer: error:")).c_str());
  std::vector<std::string> left;
  for (const auto& e : fs::recursive_directory_iterator(o)) left.push_back(e.path().string());
  EXPECT_TRUE(left.empty()) << "left behind: " << (left.empty() ? "" : left[0]);
}

// Command-line mistakes are one line too, with exit code 1 (usage), and a value-taking option does not swallow
// the next option.
TEST(HostileInput, CommandLineMistakesAreOneLineUsageErrors) {
  const std::string exe = std::string(SPADE_EXE_PATH);
  testing::CommandResult r = testing::RunCommand(exe + " infer --image a.png --color --out d.npy");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("spade infer: error: --color needs a value, got the option --out"), std::string::npos)
      << r.output;
  r = testing::RunCommand(exe + " stereo --no-such-option");
  EXPECT_EQ(r.exit_code, 1) << r.output;
  EXPECT_NE(r.output.find("spade stereo: error: The following argument was not expected: --no-such-option"),
            std::string::npos)
      << r.output;
  r = testing::RunCommand(exe + " --version");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("spade "), std::string::npos) << r.output;
}

}  // namespace
}  // namespace spade
