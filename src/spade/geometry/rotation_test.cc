#include "spade/geometry/rotation.h"

#include <gtest/gtest.h>

#include <cmath>

namespace spade {
namespace {

TEST(Rotation, RodriguesQuarterTurnAboutZ) {
  const std::array<double, 9> r = RotationFromVector({0, 0, std::acos(0.0)});  // 90° about z: x → y
  const std::array<double, 9> expected = {0, -1, 0, 1, 0, 0, 0, 0, 1};
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(r[i], expected[i], 1e-15) << i;
  EXPECT_EQ(RotationFromVector({0, 0, 0}), (std::array<double, 9>{1, 0, 0, 0, 1, 0, 0, 0, 1}));
}

TEST(Rotation, MeasureTellsRotationsFromOtherMatrices) {
  const RotationDeviation good = MeasureRotation(RotationFromVector({0.3, -1.2, 0.7}));
  EXPECT_LT(good.orthonormality, 1e-14);
  EXPECT_NEAR(good.determinant, 1.0, 1e-14);
  const RotationDeviation mirror = MeasureRotation({-1, 0, 0, 0, 1, 0, 0, 0, 1});
  EXPECT_EQ(mirror.orthonormality, 0.0);
  EXPECT_EQ(mirror.determinant, -1.0);
  EXPECT_EQ(MeasureRotation({2, 0, 0, 0, 1, 0, 0, 0, 1}).orthonormality, 3.0);  // 2² − 1
}

}  // namespace
}  // namespace spade
