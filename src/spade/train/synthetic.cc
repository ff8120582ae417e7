#include "spade/train/synthetic.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "spade/geometry/random.h"
#include "spade/util/check.h"

namespace spade {

void SyntheticSceneOptions::Check() const {
  SPADE_CHECK(size.height >= 8 && size.width >= 8, "SyntheticSceneOptions.size must be at least 8x8, got ",
              size.ToString());
  SPADE_CHECK(fov_x_min_deg > 1 && fov_x_min_deg <= fov_x_max_deg && fov_x_max_deg < 170,
              "SyntheticSceneOptions.fov_x_min_deg/fov_x_max_deg must satisfy 1 < min <= max < 170");
  SPADE_CHECK(camera_height_min_m > 0 && camera_height_min_m <= camera_height_max_m,
              "SyntheticSceneOptions.camera_height_min_m/max_m must satisfy 0 < min <= max");
  SPADE_CHECK(seabed_amplitude_max_m >= 0 && seabed_amplitude_max_m < camera_height_min_m,
              "SyntheticSceneOptions.seabed_amplitude_max_m must be in [0, camera_height_min_m)");
  SPADE_CHECK(pitch_min_deg >= 0 && pitch_min_deg <= pitch_max_deg && pitch_max_deg < 90,
              "SyntheticSceneOptions.pitch_min_deg/pitch_max_deg must satisfy 0 <= min <= max < 90");
  SPADE_CHECK(max_range_m > 0.5, "SyntheticSceneOptions.max_range_m must be > 0.5 m");
  SPADE_CHECK(rocks_min >= 0 && rocks_min <= rocks_max, "SyntheticSceneOptions.rocks_min/rocks_max: 0 <= min <= max");
  SPADE_CHECK(rock_radius_min_m > 0 && rock_radius_min_m <= rock_radius_max_m,
              "SyntheticSceneOptions.rock_radius_min_m/max_m: 0 < min <= max");
  SPADE_CHECK(pipes_max >= 0, "SyntheticSceneOptions.pipes_max must be >= 0");
  SPADE_CHECK(pipe_radius_min_m > 0 && pipe_radius_min_m <= pipe_radius_max_m,
              "SyntheticSceneOptions.pipe_radius_min_m/max_m: 0 < min <= max");
  SPADE_CHECK(ropes_max >= 0, "SyntheticSceneOptions.ropes_max must be >= 0");
  SPADE_CHECK(rope_radius_min_m > 0 && rope_radius_min_m <= rope_radius_max_m,
              "SyntheticSceneOptions.rope_radius_min_m/max_m: 0 < min <= max");
  for (int c = 0; c < 3; ++c) {
    SPADE_CHECK(attenuation_min[c] >= 0 && attenuation_min[c] <= attenuation_max[c],
                "SyntheticSceneOptions.attenuation_min/max[", c, "]: 0 <= min <= max (1/m)");
    SPADE_CHECK(backscatter_min[c] >= 0 && backscatter_min[c] <= backscatter_max[c] && backscatter_max[c] <= 1,
                "SyntheticSceneOptions.backscatter_min/max[", c, "]: 0 <= min <= max <= 1");
  }
  SPADE_CHECK(points_min >= 0 && points_min <= points_max, "SyntheticSceneOptions.points_min/points_max: 0 <= min <= max");
  SPADE_CHECK(point_min_distance_px >= 0, "SyntheticSceneOptions.point_min_distance_px must be >= 0");
  SPADE_CHECK(point_max_depth_m > 0, "SyntheticSceneOptions.point_max_depth_m must be > 0");
  SPADE_CHECK(point_depth_noise >= 0 && point_depth_noise < 0.5, "SyntheticSceneOptions.point_depth_noise must be in [0, 0.5)");
  SPADE_CHECK(point_pixel_noise_px >= 0, "SyntheticSceneOptions.point_pixel_noise_px must be >= 0");
}

namespace {

struct Vec3 {
  double x = 0, y = 0, z = 0;
};
Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
Vec3 operator*(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
double Dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
Vec3 Normalize(Vec3 a) {
  const double n = std::sqrt(Dot(a, a));
  return n > 0 ? (1.0 / n) * a : Vec3{0, -1, 0};
}

double Uniform(SplitMix64& rng, double lo, double hi) { return lo + (hi - lo) * rng.Uniform(); }
int UniformInt(SplitMix64& rng, int lo, int hi) {  // inclusive
  return lo + static_cast<int>(rng.Below(static_cast<std::uint64_t>(hi - lo + 1)));
}

// 3-D value noise in [0, 1): hashed lattice values, smooth trilinear interpolation.
double LatticeValue(std::int64_t x, std::int64_t y, std::int64_t z, std::uint64_t seed) {
  SplitMix64 h(seed ^ (static_cast<std::uint64_t>(x) * 0x9E3779B97F4A7C15ull) ^
               (static_cast<std::uint64_t>(y) * 0xC2B2AE3D27D4EB4Full) ^
               (static_cast<std::uint64_t>(z) * 0x165667B19E3779F9ull));
  return h.Uniform();
}
double ValueNoise(Vec3 p, std::uint64_t seed) {
  const double fx = std::floor(p.x), fy = std::floor(p.y), fz = std::floor(p.z);
  const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy), iz = static_cast<std::int64_t>(fz);
  auto smooth = [](double t) { return t * t * (3 - 2 * t); };
  const double tx = smooth(p.x - fx), ty = smooth(p.y - fy), tz = smooth(p.z - fz);
  double v = 0;
  for (int a = 0; a < 2; ++a)
    for (int b = 0; b < 2; ++b)
      for (int c = 0; c < 2; ++c) {
        const double w = (a ? tx : 1 - tx) * (b ? ty : 1 - ty) * (c ? tz : 1 - tz);
        v += w * LatticeValue(ix + a, iy + b, iz + c, seed);
      }
  return v;
}
double Fbm(Vec3 p, std::uint64_t seed) {
  double v = 0, amp = 0.5, norm = 0;
  for (int o = 0; o < 3; ++o) {
    v += amp * ValueNoise(p, seed + o);
    norm += amp;
    p = 2.03 * p;
    amp *= 0.5;
  }
  return v / norm;
}

struct Material {
  std::array<double, 3> colour{};
  double texture_frequency = 1;  // 1/m
  double texture_contrast = 0.4;
};

struct Ellipsoid {
  Vec3 centre, radii;
  Material material;
};
struct Capsule {
  Vec3 a, b;
  double radius = 0;
  Material material;
};

struct Wave {
  double amplitude, kx, kz, phase;
};

struct Scene {
  double camera_height = 1;
  std::vector<Wave> waves;
  Material seabed;
  std::vector<Ellipsoid> rocks;
  std::vector<Capsule> capsules;  // pipes and rope segments
  std::uint64_t texture_seed = 0;

  // Seabed depth below the camera (world Y, down) at (X, Z), and its slopes.
  double SeabedY(double x, double z) const {
    double y = camera_height;
    for (const Wave& w : waves) y += w.amplitude * std::sin(w.kx * x + w.kz * z + w.phase);
    return y;
  }
  Vec3 SeabedNormal(double x, double z) const {
    double dx = 0, dz = 0;
    for (const Wave& w : waves) {
      const double c = w.amplitude * std::cos(w.kx * x + w.kz * z + w.phase);
      dx += c * w.kx;
      dz += c * w.kz;
    }
    return Normalize({dx, -1.0, dz});  // up, towards the camera
  }
};

// Smallest positive t of the ray o + t·d (|d| = 1) with the ellipsoid; < 0 when none.
double IntersectEllipsoid(Vec3 o, Vec3 d, const Ellipsoid& e) {
  const Vec3 oc{(o.x - e.centre.x) / e.radii.x, (o.y - e.centre.y) / e.radii.y, (o.z - e.centre.z) / e.radii.z};
  const Vec3 dc{d.x / e.radii.x, d.y / e.radii.y, d.z / e.radii.z};
  const double a = Dot(dc, dc), b = Dot(oc, dc), c = Dot(oc, oc) - 1;
  const double h = b * b - a * c;
  if (h < 0) return -1;
  const double t = (-b - std::sqrt(h)) / a;
  return t > 1e-6 ? t : -1;
}
Vec3 EllipsoidNormal(Vec3 p, const Ellipsoid& e) {
  return Normalize({(p.x - e.centre.x) / (e.radii.x * e.radii.x), (p.y - e.centre.y) / (e.radii.y * e.radii.y),
                    (p.z - e.centre.z) / (e.radii.z * e.radii.z)});
}

// Ray–capsule (segment a–b swept by a sphere of radius r); < 0 when none.
double IntersectCapsule(Vec3 o, Vec3 d, const Capsule& cap) {
  const Vec3 ba = cap.b - cap.a, oa = o - cap.a;
  const double baba = Dot(ba, ba), bard = Dot(ba, d), baoa = Dot(ba, oa), rdoa = Dot(d, oa), oaoa = Dot(oa, oa);
  const double r2 = cap.radius * cap.radius;
  const double a = baba - bard * bard;
  double y = 0;
  if (a > 1e-12) {
    const double b = baba * rdoa - baoa * bard;
    const double c = baba * oaoa - baoa * baoa - r2 * baba;
    const double h = b * b - a * c;
    if (h < 0) return -1;  // the infinite cylinder is missed, so are the caps
    const double t = (-b - std::sqrt(h)) / a;
    y = baoa + t * bard;
    if (y > 0 && y < baba) return t > 1e-6 ? t : -1;
  } else {
    y = baoa;
  }
  const Vec3 oc = y <= 0 ? oa : o - cap.b;
  const double b = Dot(d, oc), c = Dot(oc, oc) - r2;
  const double h = b * b - c;
  if (h <= 0) return -1;
  const double t = -b - std::sqrt(h);
  return t > 1e-6 ? t : -1;
}
Vec3 CapsuleNormal(Vec3 p, const Capsule& cap) {
  const Vec3 ba = cap.b - cap.a;
  const double s = std::clamp(Dot(p - cap.a, ba) / std::max(Dot(ba, ba), 1e-12), 0.0, 1.0);
  return Normalize(p - (cap.a + s * ba));
}

// First crossing of the seabed along the ray within (0, t_max); < 0 when none.
double IntersectSeabed(Vec3 d, const Scene& s, double t_max) {
  auto g = [&](double t) { return t * d.y - s.SeabedY(t * d.x, t * d.z); };  // >= 0: below the seabed
  double t0 = 0.02, g0 = g(t0);
  if (g0 >= 0) return t0;
  while (t0 < t_max) {
    const double t1 = std::min(t_max, t0 + 0.02 + 0.01 * t0);
    const double g1 = g(t1);
    if (g1 >= 0) {
      double lo = t0, hi = t1;
      for (int i = 0; i < 20; ++i) {
        const double mid = 0.5 * (lo + hi);
        (g(mid) >= 0 ? hi : lo) = mid;
      }
      return 0.5 * (lo + hi);
    }
    t0 = t1;
    g0 = g1;
  }
  return -1;
}

Material RandomMaterial(SplitMix64& rng, std::array<double, 3> base, double spread, double freq_lo, double freq_hi) {
  Material m;
  for (int c = 0; c < 3; ++c) m.colour[c] = std::clamp(base[c] * Uniform(rng, 1 - spread, 1 + spread), 0.0, 1.0);
  m.texture_frequency = Uniform(rng, freq_lo, freq_hi);
  m.texture_contrast = Uniform(rng, 0.3, 0.6);
  return m;
}

// A random point on the seabed inside the view: forward distance z, lateral x within the field of view.
void ViewPoint(SplitMix64& rng, double tan_half_fov, double z_lo, double z_hi, double* x, double* z) {
  *z = Uniform(rng, z_lo, z_hi);
  *x = Uniform(rng, -0.8, 0.8) * tan_half_fov * *z;
}

}  // namespace

SyntheticScene GenerateSyntheticScene(const SyntheticSceneOptions& o) {
  o.Check();
  SplitMix64 rng(o.seed ^ 0x5A17E5CE4E5EEDull);
  SyntheticScene out;
  const int h = o.size.height, w = o.size.width;

  // Camera.
  const double fov = Uniform(rng, o.fov_x_min_deg, o.fov_x_max_deg) * M_PI / 180.0;
  const double tan_half = std::tan(fov / 2);
  const double f = (w / 2.0) / tan_half;
  out.intrinsics.fx = out.intrinsics.fy = f;
  out.intrinsics.cx = w / 2.0 - 0.5;
  out.intrinsics.cy = h / 2.0 - 0.5;
  out.intrinsics.size = o.size;
  Scene s;
  s.camera_height = Uniform(rng, o.camera_height_min_m, o.camera_height_max_m);
  const double pitch = Uniform(rng, o.pitch_min_deg, o.pitch_max_deg) * M_PI / 180.0;
  out.camera_height_m = s.camera_height;
  out.pitch_deg = pitch * 180.0 / M_PI;
  const double cp = std::cos(pitch), sp = std::sin(pitch);
  // world_from_camera: pitch the optical axis (0, 0, 1) down to (0, sin θ, cos θ) (world Y points down).
  auto world_from_camera = [&](Vec3 c) { return Vec3{c.x, c.y * cp + c.z * sp, -c.y * sp + c.z * cp}; };

  // Water.
  for (int c = 0; c < 3; ++c) {
    out.attenuation[c] = Uniform(rng, o.attenuation_min[c], o.attenuation_max[c]);
    out.backscatter[c] = Uniform(rng, o.backscatter_min[c], o.backscatter_max[c]);
  }

  // Seabed: four sinusoids, longer waves carry more of the amplitude.
  const double amplitude = Uniform(rng, 0.0, o.seabed_amplitude_max_m);
  for (int i = 0; i < 4; ++i) {
    const double k = Uniform(rng, 0.3, 2.5) * (1 + i), dir = Uniform(rng, 0, 2 * M_PI);
    s.waves.push_back({amplitude / (1 << i) / 1.875, k * std::cos(dir), k * std::sin(dir), Uniform(rng, 0, 2 * M_PI)});
  }
  s.seabed = RandomMaterial(rng, {0.78, 0.70, 0.52}, 0.25, 1.5, 6.0);
  s.texture_seed = rng.Next();

  // Rocks: ellipsoids whose centres sit between a third and two thirds of their height above the seabed.
  const double z_far = std::min(o.max_range_m * 0.7, s.camera_height / std::tan(std::max(pitch - fov / 3, 0.05)));
  const double z_near = std::max(0.3, s.camera_height / std::tan(std::min(pitch + fov / 4, 1.5)));
  const double z_hi = std::max(z_near + 0.5, z_far);
  out.num_rocks = UniformInt(rng, o.rocks_min, o.rocks_max);
  for (int i = 0; i < out.num_rocks; ++i) {
    double x, z;
    ViewPoint(rng, tan_half, z_near, z_hi, &x, &z);
    Ellipsoid e;
    const double r = Uniform(rng, o.rock_radius_min_m, o.rock_radius_max_m);
    e.radii = {r * Uniform(rng, 0.7, 1.4), r * Uniform(rng, 0.4, 0.9), r * Uniform(rng, 0.7, 1.4)};
    e.centre = {x, s.SeabedY(x, z) - e.radii.y * Uniform(rng, 0.3, 0.7), z};
    e.material = RandomMaterial(rng, {0.42, 0.40, 0.36}, 0.3, 2.0, 8.0);
    s.rocks.push_back(e);
  }
  // Pipes: long capsules lying on the seabed.
  out.num_pipes = UniformInt(rng, 0, o.pipes_max);
  for (int i = 0; i < out.num_pipes; ++i) {
    double x, z;
    ViewPoint(rng, tan_half, z_near, z_hi, &x, &z);
    const double r = Uniform(rng, o.pipe_radius_min_m, o.pipe_radius_max_m);
    const double dir = Uniform(rng, 0, M_PI), half = Uniform(rng, 1.5, 6.0);
    const double y = s.SeabedY(x, z) - 0.8 * r;
    Capsule c;
    c.a = {x - half * std::cos(dir), y, z - half * std::sin(dir)};
    c.b = {x + half * std::cos(dir), y, z + half * std::sin(dir)};
    c.radius = r;
    const bool painted = rng.Uniform() < 0.5;
    c.material = RandomMaterial(rng, painted ? std::array<double, 3>{0.90, 0.62, 0.15}
                                             : std::array<double, 3>{0.55, 0.55, 0.55},
                                0.2, 3.0, 10.0);
    s.capsules.push_back(c);
  }
  // Ropes: thin curves rising from the seabed, a sagging arc of capsule segments.
  out.num_ropes = UniformInt(rng, 0, o.ropes_max);
  for (int i = 0; i < out.num_ropes; ++i) {
    double x, z;
    ViewPoint(rng, tan_half, z_near, z_hi, &x, &z);
    const double r = Uniform(rng, o.rope_radius_min_m, o.rope_radius_max_m);
    const Vec3 p0{x, s.SeabedY(x, z), z};
    const Vec3 p1{x + Uniform(rng, -1.5, 1.5), p0.y - Uniform(rng, 0.5, s.camera_height * 0.9),
                  z + Uniform(rng, -1.0, 1.0)};
    const Vec3 sag{Uniform(rng, -0.4, 0.4), 0.0, Uniform(rng, -0.4, 0.4)};
    const Material m = RandomMaterial(rng, rng.Uniform() < 0.5 ? std::array<double, 3>{0.85, 0.35, 0.10}
                                                               : std::array<double, 3>{0.18, 0.16, 0.14},
                                      0.2, 20.0, 40.0);
    const int segments = 12;
    for (int k = 0; k < segments; ++k) {
      auto at = [&](double t) { return p0 + t * (p1 - p0) + std::sin(M_PI * t) * sag; };
      Capsule c;
      c.a = at(static_cast<double>(k) / segments);
      c.b = at(static_cast<double>(k + 1) / segments);
      c.radius = r;
      c.material = m;
      s.capsules.push_back(c);
    }
  }

  // Render.
  const Vec3 light = Normalize({0.3, -1.0, 0.2});
  out.image = ImageU8(o.size, 3);
  out.depth = DepthMap(o.size);
  out.range_m = ImageF(o.size, 1, 0.0f);
  std::vector<float> grey(static_cast<size_t>(h) * w);
  for (int row = 0; row < h; ++row) {
    for (int col = 0; col < w; ++col) {
      const Vec3 dc = Normalize({(col - out.intrinsics.cx) / f, (row - out.intrinsics.cy) / f, 1.0});
      const Vec3 d = world_from_camera(dc);
      double best = o.max_range_m;
      int kind = -1, index = -1;  // 0 seabed, 1 rock, 2 capsule
      for (size_t i = 0; i < s.rocks.size(); ++i) {
        const double t = IntersectEllipsoid({0, 0, 0}, d, s.rocks[i]);
        if (t > 0 && t < best) best = t, kind = 1, index = static_cast<int>(i);
      }
      for (size_t i = 0; i < s.capsules.size(); ++i) {
        const double t = IntersectCapsule({0, 0, 0}, d, s.capsules[i]);
        if (t > 0 && t < best) best = t, kind = 2, index = static_cast<int>(i);
      }
      const double ts = IntersectSeabed(d, s, best);
      if (ts > 0 && ts < best) best = ts, kind = 0;
      std::array<double, 3> colour{};
      if (kind < 0) {
        colour = out.backscatter;  // open water: pure veiling light
      } else {
        const Vec3 p = best * d;
        Vec3 n;
        const Material* m;
        if (kind == 0) {
          n = s.SeabedNormal(p.x, p.z);
          m = &s.seabed;
        } else if (kind == 1) {
          n = EllipsoidNormal(p, s.rocks[index]);
          m = &s.rocks[index].material;
        } else {
          n = CapsuleNormal(p, s.capsules[index]);
          m = &s.capsules[index].material;
        }
        const double tex = Fbm(m->texture_frequency * p, s.texture_seed + kind * 7919 + index);
        const double shade = 0.35 + 0.65 * std::max(0.0, Dot(n, light));
        const double albedo = 1 - m->texture_contrast + 2 * m->texture_contrast * tex * 0.75;
        for (int c = 0; c < 3; ++c) {
          const double j = std::clamp(m->colour[c] * albedo * shade, 0.0, 1.0);
          const double tr = std::exp(-out.attenuation[c] * best);
          colour[c] = j * tr + out.backscatter[c] * (1 - tr);
        }
        out.depth.Set(row, col, static_cast<float>(best * dc.z));
        out.range_m.at(row, col) = static_cast<float>(best);
      }
      for (int c = 0; c < 3; ++c)
        out.image.at(row, col, c) = static_cast<std::uint8_t>(std::lround(std::clamp(colour[c], 0.0, 1.0) * 255.0));
      grey[static_cast<size_t>(row) * w + col] =
          static_cast<float>(0.299 * colour[0] + 0.587 * colour[1] + 0.114 * colour[2]);
    }
  }

  // Sparse points: strongest Shi–Tomasi corners with valid depth, spread by non-maximum suppression.
  out.sparse.frame = o.size;
  std::vector<double> gx(grey.size(), 0), gy(grey.size(), 0);
  auto G = [&](int r, int c) { return static_cast<double>(grey[static_cast<size_t>(r) * w + c]); };
  for (int r = 1; r + 1 < h; ++r)
    for (int c = 1; c + 1 < w; ++c) {
      const size_t i = static_cast<size_t>(r) * w + c;
      gx[i] = (G(r - 1, c + 1) + 2 * G(r, c + 1) + G(r + 1, c + 1)) - (G(r - 1, c - 1) + 2 * G(r, c - 1) + G(r + 1, c - 1));
      gy[i] = (G(r + 1, c - 1) + 2 * G(r + 1, c) + G(r + 1, c + 1)) - (G(r - 1, c - 1) + 2 * G(r - 1, c) + G(r - 1, c + 1));
    }
  struct Candidate {
    double response;
    int index;
  };
  std::vector<Candidate> candidates;
  for (int r = 2; r + 2 < h; ++r)
    for (int c = 2; c + 2 < w; ++c) {
      if (!out.depth.IsValid(r, c) || out.depth.at(r, c) >= o.point_max_depth_m) continue;
      double a = 0, b = 0, cc = 0;
      for (int dr = -1; dr <= 1; ++dr)
        for (int dcol = -1; dcol <= 1; ++dcol) {
          const size_t i = static_cast<size_t>(r + dr) * w + c + dcol;
          a += gx[i] * gx[i], b += gx[i] * gy[i], cc += gy[i] * gy[i];
        }
      const double lambda_min = 0.5 * (a + cc) - std::sqrt(0.25 * (a - cc) * (a - cc) + b * b);
      if (lambda_min > 1e-9) candidates.push_back({lambda_min, r * w + c});
    }
  std::stable_sort(candidates.begin(), candidates.end(),
                   [](const Candidate& x, const Candidate& y) { return x.response > y.response; });
  const int wanted = UniformInt(rng, o.points_min, o.points_max);
  std::vector<std::uint8_t> blocked(grey.size(), 0);
  const int rad = o.point_min_distance_px;
  for (const Candidate& cand : candidates) {
    if (static_cast<int>(out.sparse.points.size()) >= wanted) break;
    if (blocked[cand.index]) continue;
    const int r = cand.index / w, c = cand.index % w;
    for (int dr = -rad; dr <= rad; ++dr)
      for (int dcol = -rad; dcol <= rad; ++dcol) {
        const int rr = r + dr, cc = c + dcol;
        if (rr >= 0 && rr < h && cc >= 0 && cc < w) blocked[static_cast<size_t>(rr) * w + cc] = 1;
      }
    SparsePoint p;
    p.u = static_cast<float>(c + 0.5);
    p.v = static_cast<float>(r + 0.5);
    p.depth_m = out.depth.at(r, c);
    if (o.point_pixel_noise_px > 0) {
      p.u = static_cast<float>(std::clamp(p.u + o.point_pixel_noise_px * rng.Normal(), 0.0, w - 1e-3));
      p.v = static_cast<float>(std::clamp(p.v + o.point_pixel_noise_px * rng.Normal(), 0.0, h - 1e-3));
    }
    if (o.point_depth_noise > 0)
      p.depth_m = static_cast<float>(p.depth_m * std::max(0.05, 1 + o.point_depth_noise * rng.Normal()));
    out.sparse.points.push_back(p);
  }
  return out;
}

}  // namespace spade
