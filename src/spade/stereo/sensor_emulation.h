// Emulated range sensors (SPEC §8 "other sensors"): the beams of a sonar fan, a DVL or a laser scaler are
// intersected with a scene given as a metric depth map + pinhole intrinsics, and the hits are projected into the
// camera as sparse points.
//
// Frames: the sensor frame has z along the sensor's boresight, x right, y down (camera-like). The sensor's pose is
// camera_from_sensor: X_camera = R·X_sensor + t (metres). A beam is a ray X(s) = o + s·d̂ in the sensor frame,
// s = range in metres.
// Scene surface: depth D(x, y) bilinearly interpolated between pixel centres of the depth map (OpenCV
// convention, see core/intrinsics.h); a ray point X = (X, Y, Z) in the camera frame lies in front of the surface
// when Z < D(fx·X/Z + cx, fy·Y/Z + cy). The hit is the first range where the ray passes behind the surface:
// marched in steps that move the projection <= step_px (and <= max_step_m), then bisected. Pixels next to an
// invalid depth (0) are holes the ray passes through.
// Output: u = fx·X/Z + cx + 0.5, v = fy·Y/Z + cy + 0.5 (core/sparse_points.h frame), depth_m = Z.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/intrinsics.h"
#include "spade/core/sparse_points.h"
#include "spade/geometry/alignment_options.h"

namespace spade {

// X_target = rotation·X_source + translation.
struct RigidTransform {
  std::array<double, 9> rotation{1, 0, 0, 0, 1, 0, 0, 0, 1};  // row-major, a rotation matrix
  std::array<double, 3> translation_m{};                      // metres
  // From a rotation vector (axis · angle, radians; Rodrigues) and a translation.
  static RigidTransform FromRotationVector(std::array<double, 3> rotation_vector, std::array<double, 3> translation_m);
  // Throws when the rotation is not orthonormal with det +1 or a value is not finite.
  void Check() const;
  std::array<double, 3> Apply(const std::array<double, 3>& x) const;        // R·x + t
  std::array<double, 3> ApplyRotation(const std::array<double, 3>& x) const;  // R·x
};

struct Beam {
  std::array<double, 3> origin_m{};              // in the sensor frame, metres
  std::array<double, 3> direction{0, 0, 1};      // in the sensor frame, any non-zero length
  double max_range_m = 30;                       // no hit beyond this range, metres
};

// A sonar fan: `beams` rays from the origin in the sensor's x–z plane, directions (sin a, 0, cos a) for
// a evenly spaced in [−fan_angle/2, +fan_angle/2].
struct SonarOptions {
  int beams = 64;               // number of beams (>= 1; 1 beam points along z)
  double fan_angle_deg = 90;    // total opening of the fan, degrees, in [0, 180)
  double max_range_m = 10;      // sonar range, metres
  void Check() const;
};
std::vector<Beam> SonarBeams(const SonarOptions& options);

// A DVL in Janus configuration: 4 beams at beam_angle from the boresight z, azimuths φ_k = azimuth_offset +
// k·90°: directions (sin θ·cos φ, sin θ·sin φ, cos θ).
struct DvlOptions {
  double beam_angle_deg = 30;      // θ, degrees from the boresight, in (0, 90)
  double azimuth_offset_deg = 45;  // φ_0, degrees (45 = beams in the diagonals, the common "X" layout)
  double max_range_m = 30;         // bottom-lock range, metres
  void Check() const;
};
std::vector<Beam> DvlBeams(const DvlOptions& options);

// A laser scaler: 2 parallel beams along z from (±baseline/2, 0, 0), baseline and trusted range from the laser
// alignment's options (one place for SPEC's 10 cm and 3 m).
std::vector<Beam> LaserScalerBeams(const LaserAlignmentOptions& options = {});

struct RayMarchOptions {
  double step_px = 0.5;        // largest projection move between two samples, pixels
  double max_step_m = 0.02;    // largest range step, metres (rays along the optical axis barely move in the image)
  double min_depth_m = 1e-3;   // ray points with camera Z below this are not projected, metres
  int bisection_iterations = 40;  // refinement of the crossing range
  void Check() const;
};

struct BeamHit {
  int beam = 0;                        // index into the beams
  double range_m = 0;                  // s along the beam, metres
  std::array<double, 3> point_camera_m{};  // hit point in the camera frame, metres
};

struct SensorEmulationResult {
  SparsePoints points;          // hits in the depth map's pixel frame, depth = camera Z
  std::vector<BeamHit> hits;    // one per point, same order
  long long missed = 0;         // beams with no hit within their range (outside the image, holes, sky)
  std::string Summary() const;  // "4 of 4 beams hit"
};

// Intersects each beam (sensor frame, placed by camera_from_sensor) with the depth surface. `intrinsics.size`
// must be the depth map's size (or unknown, then the depth map's size is used). Throws on a bad pose, options,
// intrinsics, a zero beam direction or a size mismatch.
SensorEmulationResult EmulateSensor(const std::vector<Beam>& beams, const RigidTransform& camera_from_sensor,
                                    const DepthMap& scene, const Intrinsics& intrinsics,
                                    const RayMarchOptions& options = {});

}  // namespace spade
