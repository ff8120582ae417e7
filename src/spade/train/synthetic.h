// A synthetic underwater scene generator for tests, demos and smoke training (not photoreal; docs/synthetic.md).
//
// A scene: a seabed height field (sum of random sinusoids), rocks (ellipsoids half buried in the seabed), pipes
// (capsules lying on it) and ropes (thin curves made of capsule segments rising from it), seen by a pinhole
// camera at a random height above the seabed, pitched down. Each pixel's ray is intersected with the scene;
// the nearest hit gives the exact metric depth Z (along the optical axis) and range r (along the ray, metres).
// The colour follows a simple underwater image-formation model, per channel c in RGB:
//
//   I_c = J_c · exp(−β_c · r) + B_c · (1 − exp(−β_c · r))
//
// with J the object radiance (procedural 3-D value-noise texture times Lambert shading from a light above),
// β_c the attenuation (1/m) and B_c the backscatter (veiling light) colour in [0, 1]. Rays that hit nothing
// within max_range_m see pure backscatter and have no valid depth. Sparse points imitate a SLAM front end:
// the strongest Shi–Tomasi corners of the rendered image (min-eigenvalue of the 3x3 structure tensor) with
// valid depth, spread apart by non-maximum suppression, optionally with depth and pixel noise.
//
// Deterministic: the same options (seed included) give the same scene bit for bit on every platform (the random
// stream is geometry/random.h's SplitMix64; no std distributions).
#pragma once

#include <array>
#include <cstdint>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/core/intrinsics.h"
#include "spade/core/sparse_points.h"

namespace spade {

struct SyntheticSceneOptions {
  ImageSize size{240, 320};             // rendered image size (rows x columns, pixels)
  std::uint64_t seed = 0;               // scene seed: everything below is drawn from it
  double fov_x_min_deg = 60.0;          // horizontal field of view range, degrees (fx = W/2 / tan(fov/2))
  double fov_x_max_deg = 80.0;
  double camera_height_min_m = 0.8;     // camera height above the mean seabed, metres
  double camera_height_max_m = 3.0;
  double pitch_min_deg = 15.0;          // downward pitch of the optical axis, degrees
  double pitch_max_deg = 55.0;
  double max_range_m = 15.0;            // rays hitting nothing within this range are open water (invalid)
  double seabed_amplitude_max_m = 0.3;  // largest height-field amplitude, metres
  int rocks_min = 2;                    // number of rocks
  int rocks_max = 8;
  double rock_radius_min_m = 0.15;      // rock semi-axes range, metres
  double rock_radius_max_m = 0.9;
  int pipes_max = 2;                    // number of pipes, 0..pipes_max
  double pipe_radius_min_m = 0.08;      // pipe radius range, metres
  double pipe_radius_max_m = 0.35;
  int ropes_max = 2;                    // number of ropes, 0..ropes_max
  double rope_radius_min_m = 0.01;      // rope radius range, metres
  double rope_radius_max_m = 0.03;
  std::array<double, 3> attenuation_min{0.25, 0.04, 0.03};  // β range per RGB channel, 1/m (red decays fastest)
  std::array<double, 3> attenuation_max{0.70, 0.20, 0.16};
  std::array<double, 3> backscatter_min{0.00, 0.20, 0.25};  // B range per RGB channel, [0, 1]
  std::array<double, 3> backscatter_max{0.12, 0.50, 0.60};
  int points_min = 150;                 // sparse points per scene, drawn uniformly in [min, max]
  int points_max = 200;
  int point_min_distance_px = 4;        // non-maximum suppression radius between points, pixels
  double point_max_depth_m = 20.0;      // points are taken only where the depth is below this, metres
  double point_depth_noise = 0.0;       // relative depth noise: d' = d·(1 + σ·N(0, 1)) (0 = exact)
  double point_pixel_noise_px = 0.0;    // pixel jitter σ of the point coordinates, pixels (0 = pixel centres)
  // Throws spade::Error naming the bad field.
  void Check() const;
};

struct SyntheticScene {
  ImageU8 image;                          // rendered RGB, size x 3
  DepthMap depth;                         // exact metric depth Z along the optical axis, metres; invalid = water
  ImageF range_m;                         // distance along each pixel's ray, metres (0 where no hit), 1 channel
  SparsePoints sparse;                    // SLAM-like sparse points, frame = size
  Intrinsics intrinsics;                  // pinhole camera (OpenCV convention, no distortion)
  std::array<double, 3> attenuation{};    // β per channel used, 1/m
  std::array<double, 3> backscatter{};    // B per channel used, [0, 1]
  double camera_height_m = 0;             // above the mean seabed
  double pitch_deg = 0;                   // downward
  int num_rocks = 0, num_pipes = 0, num_ropes = 0;
};

// Renders the scene of options.seed.
SyntheticScene GenerateSyntheticScene(const SyntheticSceneOptions& options);

}  // namespace spade
