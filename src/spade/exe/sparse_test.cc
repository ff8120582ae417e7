// `spade sparse` as a user runs it: synthetic depth maps, intrinsics and image sequences written here, the CSVs
// it writes checked against the exact geometry.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "spade/io/depth_io.h"
#include "spade/io/image_io.h"
#include "spade/io/sparse_io.h"
#include "spade/testing/testing.h"
#include "spade/util/string_util.h"
#include "spade/util/atomic_file.h"

namespace spade {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kFx = 500, kFy = 480, kCx = 319.5, kCy = 239.5;
constexpr int kH = 480, kW = 640;

testing::CommandResult RunSpade(const std::string& args) {
  return testing::RunCommand(std::string(SPADE_EXE_PATH) + " sparse " + args);
}

// The plane Z = z0 + slope·X seen by the camera: depth at pixel (r, c) = z0 / (1 − slope·(c − cx)/fx).
std::string WritePlane(const std::string& dir, const std::string& name, double z0, double slope) {
  DepthMap d(ImageSize{kH, kW});
  for (int r = 0; r < kH; ++r)
    for (int c = 0; c < kW; ++c) d.Set(r, c, static_cast<float>(z0 / (1 - slope * (c - kCx) / kFx)));
  const std::string path = dir + "/" + name;
  WriteDepth(path, d);
  return path;
}

std::string WriteK(const std::string& dir) {
  const std::string path = dir + "/K.txt";
  WriteBytesAtomically(path, "500 0 319.5\n0 480 239.5\n0 0 1\n640 480\n");
  return path;
}

SparsePoints ReadCsv(const std::string& path, ImageSize frame = {kH, kW}) { return ReadSparsePoints(path, frame); }

TEST(SparseCommand, SonarFanOnAPlane) {
  const std::string dir = testing::TempDir();
  const std::string depth = WritePlane(dir, "plane.tiff", 3.0, 0), k = WriteK(dir), out = dir + "/sonar.csv";
  const auto r = RunSpade("--from sonar --depth " + depth + " --intrinsics " + k + " --out " + out +
                          " --beams 31 --fan-angle 60");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("sonar: 31 of 31 beams hit; wrote " + out + " (31 points, frame 480x640)"),
            std::string::npos)
      << r.output;
  const SparsePoints p = ReadCsv(out);
  ASSERT_EQ(p.size(), 31u);
  for (size_t i = 0; i < p.size(); ++i) {
    const double a = 60 * kPi / 180 * (static_cast<double>(i) / 30 - 0.5);
    EXPECT_NEAR(p.points[i].depth_m, 3.0, 1e-5);
    EXPECT_NEAR(p.points[i].u, kFx * std::tan(a) + kCx + 0.5, 1e-3);
    EXPECT_NEAR(p.points[i].v, kCy + 0.5, 1e-4);
  }
  // A range short of the plane: every beam misses. No file without a point (every reader would refuse it).
  std::remove(out.c_str());
  const auto none = RunSpade("--from sonar --depth " + depth + " --intrinsics " + k + " --out " + out +
                             " --max-range 2.5");
  EXPECT_EQ(none.exit_code, 2) << none.output;
  EXPECT_NE(none.output.find("0 of 64 beams hit: no point, " + out + " not written"), std::string::npos)
      << none.output;
  EXPECT_FALSE(FileExists(out));
}

TEST(SparseCommand, DvlWithAnOffsetSensor) {
  const std::string dir = testing::TempDir();
  const std::string depth = WritePlane(dir, "plane.pfm", 2.0, 0), k = WriteK(dir), out = dir + "/dvl.csv";
  // DVL 10 cm right of the camera, 20 cm behind it: hits on the Z = 2 plane at X = 0.1 + 2.2·tan30°·cos φ, ...
  const auto r = RunSpade("--from dvl --depth " + depth + " --intrinsics " + k + " --out " + out +
                          " --sensor-translation 0.1,0,-0.2 --beam-angle 30");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const SparsePoints p = ReadCsv(out);
  ASSERT_EQ(p.size(), 4u) << r.output;
  const double t = std::tan(30 * kPi / 180) * 2.2;
  for (size_t i = 0; i < 4; ++i) {
    const double phi = (45 + 90.0 * static_cast<double>(i)) * kPi / 180;
    EXPECT_NEAR(p.points[i].depth_m, 2.0, 1e-5);
    EXPECT_NEAR(p.points[i].u, kFx * (0.1 + t * std::cos(phi)) / 2 + kCx + 0.5, 1e-2);
    EXPECT_NEAR(p.points[i].v, kFy * (t * std::sin(phi)) / 2 + kCy + 0.5, 1e-2);
  }
}

TEST(SparseCommand, LaserSpotsWhereTheRaysHitATiltedPlane) {
  const std::string dir = testing::TempDir();
  const std::string depth = WritePlane(dir, "tilted.tiff", 2.0, 0.5), k = WriteK(dir), out = dir + "/laser.csv";
  const auto r = RunSpade("--from laser --depth " + depth + " --intrinsics " + k + " --out " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  const SparsePoints p = ReadCsv(out);
  ASSERT_EQ(p.size(), 2u) << r.output;
  // Beams along z from X = ∓0.05 m: Z = 2 + 0.5·X, u = fx·X/Z + cx + 0.5, v on the principal row.
  for (size_t i = 0; i < 2; ++i) {
    const double x = i == 0 ? -0.05 : 0.05, z = 2 + 0.5 * x;
    EXPECT_NEAR(p.points[i].depth_m, z, 1e-4 * z);
    EXPECT_NEAR(p.points[i].u, kFx * x / z + kCx + 0.5, 1e-2);
    EXPECT_NEAR(p.points[i].v, kCy + 0.5, 1e-4);
  }
  // Baseline 0.3 m: the spots move apart accordingly.
  const auto wide = RunSpade("--from laser --depth " + depth + " --intrinsics " + k + " --out " + out +
                             " --baseline 0.3");
  ASSERT_EQ(wide.exit_code, 0) << wide.output;
  const SparsePoints q = ReadCsv(out);
  ASSERT_EQ(q.size(), 2u);
  EXPECT_NEAR(q.points[1].u, kFx * 0.15 / 2.075 + kCx + 0.5, 1e-2);
  // A plane beyond the laser's trusted 3 m: no spot.
  const std::string far = WritePlane(dir, "far.tiff", 4.0, 0);
  const auto beyond = RunSpade("--from laser --depth " + far + " --intrinsics " + k + " --out " + out);
  EXPECT_EQ(beyond.exit_code, 2) << beyond.output;
  EXPECT_NE(beyond.output.find("0 of 2 beams hit: no point"), std::string::npos) << beyond.output;
}

TEST(SparseCommand, UsageMistakesAreOneLineErrors) {
  const std::string dir = testing::TempDir();
  const std::string depth = WritePlane(dir, "plane.tiff", 2.0, 0), k = WriteK(dir);
  const auto wrong = RunSpade("--from laser --depth " + depth + " --intrinsics " + k + " --out " + dir +
                              "/x.csv --beams 3");
  EXPECT_EQ(wrong.exit_code, 2);
  EXPECT_NE(wrong.output.find("--beams does not apply to --from laser"), std::string::npos) << wrong.output;
  const auto missing = RunSpade("--from dvl --intrinsics " + k + " --out " + dir + "/x.csv");
  EXPECT_EQ(missing.exit_code, 2);
  EXPECT_NE(missing.output.find("needs --depth, --intrinsics and --out"), std::string::npos) << missing.output;
  EXPECT_FALSE(FileExists(dir + "/x.csv"));
  const auto source = RunSpade("--from lidar --out " + dir + "/x.csv");
  EXPECT_EQ(source.exit_code, 1) << source.output;  // a CLI11 usage error (kExitUsage)
  EXPECT_NE(source.output.find("lidar not in {tracks,sonar,dvl,laser}"), std::string::npos) << source.output;
  // Intrinsics of the same camera at half the resolution: rescaled to the depth map (as infer --ply), the same
  // points as with the full-resolution calibration; a transposed calibration is refused.
  WriteBytesAtomically(dir + "/K2.txt", "250 0 159.5\n0 240 119.5\n0 0 1\n320 240\n");
  const auto half = RunSpade("--from dvl --depth " + depth + " --intrinsics " + dir + "/K2.txt --out " + dir +
                             "/half.csv");
  ASSERT_EQ(half.exit_code, 0) << half.output;
  EXPECT_NE(half.output.find("K2.txt rescaled from 240x320 to the depth map's 480x640"), std::string::npos)
      << half.output;
  ASSERT_EQ(RunSpade("--from dvl --depth " + depth + " --intrinsics " + k + " --out " + dir + "/full.csv").exit_code, 0);
  EXPECT_EQ(ReadFileToString(dir + "/half.csv"), ReadFileToString(dir + "/full.csv"));
  WriteBytesAtomically(dir + "/K3.txt", "500 0 239.5\n0 480 319.5\n0 0 1\n480 640\n");
  const auto size = RunSpade("--from dvl --depth " + depth + " --intrinsics " + dir + "/K3.txt --out " + dir +
                             "/x.csv");
  EXPECT_EQ(size.exit_code, 2);
  EXPECT_NE(size.output.find("K3.txt: the 640x480 calibration on the 480x640 image: its height and width are the "
                             "image's swapped"), std::string::npos) << size.output;
  EXPECT_FALSE(FileExists(dir + "/x.csv"));
}

// Value noise: random values on a coarse grid, bilinearly interpolated, plus a finer octave (SIFT-friendly blobs).
std::vector<float> Texture(int h, int w, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<float> out(static_cast<size_t>(h) * w, 0);
  for (int cell : {12, 5}) {
    const int gh = h / cell + 2, gw = w / cell + 2;
    std::vector<float> g(static_cast<size_t>(gh) * gw);
    for (float& x : g) x = u(rng);
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c) {
        const int r0 = r / cell, c0 = c / cell;
        const float a = static_cast<float>(c % cell) / cell, b = static_cast<float>(r % cell) / cell;
        const float v = (1 - b) * ((1 - a) * g[r0 * gw + c0] + a * g[r0 * gw + c0 + 1]) +
                        b * ((1 - a) * g[(r0 + 1) * gw + c0] + a * g[(r0 + 1) * gw + c0 + 1]);
        out[static_cast<size_t>(r) * w + c] += cell == 12 ? 0.7f * v : 0.3f * v;
      }
  }
  return out;
}

TEST(SparseCommand, TracksWithGroundTruthDepth) {
  const std::string dir = testing::TempDir();
  CreateDirectories(dir + "/frames");
  CreateDirectories(dir + "/gt");
  CreateDirectories(dir + "/right");
  const int h = 240, w = 320, frames = 3;
  const std::vector<float> tex = Texture(h + 40, w + 40 + 10, 7);
  for (int f = 0; f < frames; ++f) {
    // Frame f: the texture moved 3 px left and 2 px down per frame (integer shifts: features move exactly).
    ImageU8 im(ImageSize{h, w}, 3);
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c) {
        const float v = tex[static_cast<size_t>(r + 20 - 2 * f) * (w + 50) + (c + 20 + 3 * f)];
        for (int ch = 0; ch < 3; ++ch) im.at(r, c, ch) = static_cast<std::uint8_t>(std::lround(255 * v));
      }
    // Right image of a rectified pair: the same texture 10 px further on (disparity 10 px, depth f·B/10).
    ImageU8 right(ImageSize{h, w}, 3);
    for (int r = 0; r < h; ++r)
      for (int c = 0; c < w; ++c) {
        const float v = tex[static_cast<size_t>(r + 20 - 2 * f) * (w + 50) + (c + 30 + 3 * f)];
        for (int ch = 0; ch < 3; ++ch) right.at(r, c, ch) = static_cast<std::uint8_t>(std::lround(255 * v));
      }
    char name[32];
    std::snprintf(name, sizeof name, "f%03d", f);
    WriteRgbImage(dir + "/frames/" + name + ".png", im);
    WriteRgbImage(dir + "/right/" + name + ".png", right);
    // Ground truth: depth 2 + 0.01·column, the left quarter without depth.
    DepthMap d(ImageSize{h, w});
    for (int r = 0; r < h; ++r)
      for (int c = w / 4; c < w; ++c) d.Set(r, c, 2.0f + 0.01f * static_cast<float>(c));
    WriteDepth(dir + "/gt/" + name + "_depth.tiff", d);
  }
  const std::string out = dir + "/tracks";
  const auto r = RunSpade("--from tracks --frames " + dir + "/frames --depth-dir " + dir + "/gt --out-dir " + out);
  ASSERT_EQ(r.exit_code, 0) << r.output;
  std::printf("%s", r.output.c_str());
  EXPECT_NE(r.output.find("tracks: wrote 3 CSVs to " + out), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("longest track 3 frames"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("frame 240x320, depth from ground truth"), std::string::npos) << r.output;
  for (int f = 0; f < frames; ++f) {
    char name[32];
    std::snprintf(name, sizeof name, "f%03d.csv", f);
    const SparsePoints p = ReadCsv(out + "/" + name, {h, w});
    EXPECT_GT(p.size(), 30u) << name;
    for (const SparsePoint& q : p.points) {
      ASSERT_GE(q.u, w / 4.0f);
      // Depth: the ground truth at the feature's pixel (row int(v), column int(u)).
      EXPECT_NEAR(q.depth_m, 2.0 + 0.01 * std::floor(q.u), 1e-5) << name << " u " << q.u;
    }
  }
  // Depth from stereo instead (f = 500 px, B = 100 mm): 5 m for every point.
  WriteBytesAtomically(dir + "/calib.txt", "cam0=[500 0 159.5; 0 500 119.5; 0 0 1]\ncam1=[500 0 159.5; 0 500 119.5; 0 0 1]\n"
                                           "doffs=0\nbaseline=100\nwidth=320\nheight=240\nndisp=64\n");
  const auto st = RunSpade("--from tracks --frames " + dir + "/frames --right-dir " + dir + "/right --calib " + dir +
                           "/calib.txt --t-unit 0.001 --out-dir " + out);
  ASSERT_EQ(st.exit_code, 0) << st.output;
  EXPECT_NE(st.output.find("depth from stereo"), std::string::npos) << st.output;
  const SparsePoints sp = ReadCsv(out + "/f002.csv", {h, w});
  ASSERT_GT(sp.size(), 30u);
  std::vector<float> z;
  for (const SparsePoint& q : sp.points) z.push_back(q.depth_m);
  std::sort(z.begin(), z.end());
  EXPECT_NEAR(z[z.size() / 2], 5.0, 0.05);
  // A frame whose ground truth holds no depth where the features are: no empty CSV, and the earlier run's f001.csv
  // is removed rather than left to pass for this run's; the run exits 3 (a frame failed).
  ASSERT_TRUE(FileExists(out + "/f001.csv"));
  DepthMap corner(ImageSize{h, w});
  corner.Set(0, 0, 2.0f);
  WriteDepth(dir + "/gt/f001_depth.tiff", corner);
  const auto empty = RunSpade("--from tracks --frames " + dir + "/frames --depth-dir " + dir + "/gt --out-dir " + out);
  EXPECT_EQ(empty.exit_code, 3) << empty.output;
  EXPECT_NE(empty.output.find("f001: "), std::string::npos) << empty.output;
  EXPECT_NE(empty.output.find("no point, " + out + "/f001.csv not written"), std::string::npos) << empty.output;
  EXPECT_NE(empty.output.find("tracks: wrote 2 CSVs"), std::string::npos) << empty.output;
  EXPECT_FALSE(FileExists(out + "/f001.csv"));
  // A frame without a depth map is named.
  std::remove((dir + "/gt/f001_depth.tiff").c_str());
  const auto gap = RunSpade("--from tracks --frames " + dir + "/frames --depth-dir " + dir + "/gt --out-dir " + out);
  EXPECT_EQ(gap.exit_code, 2);
  EXPECT_NE(gap.output.find("no depth map for frame 'f001'"), std::string::npos) << gap.output;
}

}  // namespace
}  // namespace spade
