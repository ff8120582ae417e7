// Rotation matrices (row-major 3x3, torch-free): the project's one Rodrigues formula and rotation check.
#pragma once

#include <array>

namespace spade {

// The rotation of a rotation vector w = θ·k̂ (unit axis k̂, angle θ = |w| radians), Rodrigues' formula:
//   R = cos θ·I + sin θ·[k̂]× + (1 − cos θ)·k̂·k̂ᵀ
// (the identity for θ < 1e-15). Same convention as cv::Rodrigues.
std::array<double, 9> RotationFromVector(const std::array<double, 3>& w);

// How far a row-major 3x3 matrix is from a rotation: max |(RᵀR − I)_ij| and det R (a rotation: 0 and +1).
struct RotationDeviation {
  double orthonormality = 0;  // max |(RᵀR − I)_ij|
  double determinant = 0;
};
RotationDeviation MeasureRotation(const std::array<double, 9>& r);

}  // namespace spade
