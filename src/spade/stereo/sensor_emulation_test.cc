#include "spade/stereo/sensor_emulation.h"

#include <gtest/gtest.h>

#include <cmath>

namespace spade {
namespace {

constexpr double kPi = 3.14159265358979323846;

Intrinsics Camera() {
  Intrinsics k;
  k.fx = 500;
  k.fy = 480;
  k.cx = 319.5;
  k.cy = 239.5;
  k.size = {480, 640};
  return k;
}

// The plane n·X = c seen by the camera: depth at pixel (r, col) is c / (n · K⁻¹ [col, r, 1]).
DepthMap PlaneDepth(const Intrinsics& k, std::array<double, 3> n, double c) {
  DepthMap d(k.size);
  for (int r = 0; r < k.size.height; ++r)
    for (int col = 0; col < k.size.width; ++col) {
      const double x = (col - k.cx) / k.fx, y = (r - k.cy) / k.fy;
      d.Set(r, col, static_cast<float>(c / (n[0] * x + n[1] * y + n[2])));
    }
  return d;
}

TEST(SensorEmulation, DvlOnAFrontoParallelPlane) {
  const Intrinsics k = Camera();
  const DepthMap scene = PlaneDepth(k, {0, 0, 1}, 2.0);
  const DvlOptions dvl;  // 30° Janus, beams on the diagonals
  const SensorEmulationResult r = EmulateSensor(DvlBeams(dvl), RigidTransform{}, scene, k);
  ASSERT_EQ(r.points.size(), 4u) << r.Summary();
  EXPECT_EQ(r.missed, 0);
  const double t = 30 * kPi / 180;
  for (size_t i = 0; i < 4; ++i) {
    const double phi = (45 + 90.0 * r.hits[i].beam) * kPi / 180;
    const double x = 2 * std::tan(t) * std::cos(phi), y = 2 * std::tan(t) * std::sin(phi);
    EXPECT_NEAR(r.hits[i].range_m, 2 / std::cos(t), 1e-6);
    EXPECT_NEAR(r.points.points[i].depth_m, 2.0, 1e-6);
    EXPECT_NEAR(r.points.points[i].u, k.fx * x / 2 + k.cx + 0.5, 1e-3);
    EXPECT_NEAR(r.points.points[i].v, k.fy * y / 2 + k.cy + 0.5, 1e-3);
  }
}

TEST(SensorEmulation, LaserScalerOnATiltedPlaneWithAnOffsetSensor) {
  const Intrinsics k = Camera();
  const double len = std::sqrt(0.2 * 0.2 + 0.1 * 0.1 + 1.0);
  const std::array<double, 3> n{0.2 / len, -0.1 / len, 1 / len};
  const double c = 1.5;
  const DepthMap scene = PlaneDepth(k, n, c);
  // Sensor 5 cm right of, 3 cm below and 10 cm behind the camera, rotated 3° about y.
  const RigidTransform pose = RigidTransform::FromRotationVector({0, 3 * kPi / 180, 0}, {0.05, 0.03, -0.10});
  const std::vector<Beam> beams = LaserScalerBeams();  // 10 cm apart, trusted to 3 m
  const SensorEmulationResult r = EmulateSensor(beams, pose, scene, k);
  ASSERT_EQ(r.points.size(), 2u) << r.Summary();
  for (size_t i = 0; i < 2; ++i) {
    const Beam& b = beams[r.hits[i].beam];
    const std::array<double, 3> o = pose.Apply(b.origin_m), d = pose.ApplyRotation(b.direction);
    // Exact ray–plane intersection.
    const double s = (c - (n[0] * o[0] + n[1] * o[1] + n[2] * o[2])) / (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]);
    const double z = o[2] + s * d[2];
    EXPECT_NEAR(r.hits[i].range_m, s, 1e-4 * s);
    EXPECT_NEAR(r.points.points[i].depth_m, z, 1e-4 * z);  // bilinear depth between pixel centres of a slanted plane
    EXPECT_NEAR(r.points.points[i].u, k.fx * (o[0] + s * d[0]) / z + k.cx + 0.5, 1e-2);
    EXPECT_NEAR(r.points.points[i].v, k.fy * (o[1] + s * d[1]) / z + k.cy + 0.5, 1e-2);
  }
  // Both spots are a baseline apart in 3D (parallel beams).
  const auto& a = r.hits[0].point_camera_m;
  const auto& b = r.hits[1].point_camera_m;
  const std::array<double, 3> axis = pose.ApplyRotation({1, 0, 0});
  const double along = (b[0] - a[0]) * axis[0] + (b[1] - a[1]) * axis[1] + (b[2] - a[2]) * axis[2];
  EXPECT_NEAR(along, 0.10, 1e-4);  // the range difference is along the beams, perpendicular to the axis
}

TEST(SensorEmulation, SonarFanOnAPlaneAndMisses) {
  const Intrinsics k = Camera();
  const DepthMap scene = PlaneDepth(k, {0, 0, 1}, 3.0);
  SonarOptions sonar;
  sonar.beams = 31;
  sonar.fan_angle_deg = 60;  // inside the 65° horizontal field of view
  const SensorEmulationResult r = EmulateSensor(SonarBeams(sonar), RigidTransform{}, scene, k);
  ASSERT_EQ(r.points.size(), 31u) << r.Summary();
  for (size_t i = 0; i < r.points.size(); ++i) {
    const double a = 60 * kPi / 180 * (static_cast<double>(i) / 30 - 0.5);
    EXPECT_NEAR(r.points.points[i].v, k.cy + 0.5, 1e-6);  // the fan plane contains the optical axis
    EXPECT_NEAR(r.points.points[i].u, k.fx * std::tan(a) + k.cx + 0.5, 1e-3);
    EXPECT_NEAR(r.points.points[i].depth_m, 3.0, 1e-6);
  }
  // A wider fan: the outer beams leave the image; a short range: nothing is reached.
  sonar.fan_angle_deg = 120;
  const SensorEmulationResult wide = EmulateSensor(SonarBeams(sonar), RigidTransform{}, scene, k);
  EXPECT_GT(wide.missed, 0);
  EXPECT_EQ(static_cast<long long>(wide.points.size()) + wide.missed, 31);
  sonar.max_range_m = 2.5;
  EXPECT_EQ(EmulateSensor(SonarBeams(sonar), RigidTransform{}, scene, k).points.size(), 0u);
  // A hole in the depth map (invalid pixels) is passed through: no hit there.
  DepthMap holed = scene;
  std::fill(holed.valid.begin(), holed.valid.end(), 0);
  EXPECT_EQ(EmulateSensor(DvlBeams({}), RigidTransform{}, holed, k).missed, 4);
}

TEST(SensorEmulation, BadInput) {
  const Intrinsics k = Camera();
  const DepthMap scene = PlaneDepth(k, {0, 0, 1}, 2.0);
  RigidTransform bad;
  bad.rotation[0] = 2;
  EXPECT_THROW(EmulateSensor(DvlBeams({}), bad, scene, k), Error);
  EXPECT_THROW(EmulateSensor(DvlBeams({}), RigidTransform{}, DepthMap(ImageSize{10, 10}), k), Error);
  std::vector<Beam> zero(1);
  zero[0].direction = {0, 0, 0};
  EXPECT_THROW(EmulateSensor(zero, RigidTransform{}, scene, k), Error);
  DvlOptions dvl;
  dvl.beam_angle_deg = 95;
  EXPECT_THROW(DvlBeams(dvl), Error);
  SonarOptions sonar;
  sonar.beams = 0;
  EXPECT_THROW(SonarBeams(sonar), Error);
}

}  // namespace
}  // namespace spade
