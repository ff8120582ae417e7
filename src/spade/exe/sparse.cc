// `spade sparse`: sparse metric depth points (row,column,depth CSV) from feature tracks along a monocular sequence
// (SPEC §8, depth from ground truth or stereo) or from an emulated range sensor (sonar fan, DVL, laser scaler)
// intersected with a dense depth map.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "spade/config.h"
#include "spade/exe/cli.h"
#include "spade/exe/run_functions.h"
#include "spade/util/check.h"
#include "spade/util/error_message.h"

#ifdef SPADE_HAVE_OPENCV
#include <algorithm>
#include <array>
#include <filesystem>
#include <memory>

#include "spade/geometry/patterns.h"
#include "spade/io/depth_io.h"
#include "spade/io/frame_list.h"
#include "spade/io/image_io.h"
#include "spade/io/image_pairs.h"
#include "spade/io/intrinsics_io.h"
#include "spade/io/sparse_io.h"
#include "spade/stereo/feature_tracks.h"
#include "spade/stereo/stereo_calibration.h"
#include "spade/util/atomic_file.h"
#include "spade/util/logging.h"
#include "spade/util/string_util.h"
#endif

namespace spade {

#ifndef SPADE_HAVE_OPENCV
int RunSparse(int, char**) {
  std::fprintf(stderr, "spade sparse: this build has no OpenCV (SPADE_WITH_OPENCV=OFF)\n");
  return 1;
}
#else
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;

// One frame of a monocular sequence and where its depth comes from.
struct SequenceFrame {
  std::string name;   // output name: the image's file name without extension
  std::string image;  // the (left) image
  std::string depth;  // ground-truth depth map ("" in stereo mode)
  std::string right;  // right image (stereo mode)
};

std::string Stem(const std::string& path) { return fs::path(path).stem().string(); }

std::vector<std::string> SortedImages(const std::string& dir) {
  SPADE_CHECK(IsDirectory(dir), dir, ": not a folder");
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_regular_file() && IsImageFileName(e.path().string())) out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  SPADE_CHECK(!out.empty(), dir, ": no image file (", ImageFileExtensionsText(), ")");
  return out;
}

// The depth map of frame `stem` in `dir`: the file named <stem>.<ext>, else the only file named <stem>_*.
std::string FindDepthFor(const std::string& dir, const std::string& stem) {
  std::vector<std::string> prefixed;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    const std::string name = e.path().filename().string();
    if (e.path().stem().string() == stem) return e.path().string();
    if (name.rfind(stem + "_", 0) == 0) prefixed.push_back(e.path().string());
  }
  SPADE_CHECK(prefixed.size() == 1, dir, ": ", prefixed.empty() ? "no" : "more than one",
              " depth map for frame '", stem, "' (expected ", stem, ".<ext> or a single ", stem, "_*)");
  return prefixed[0];
}

std::vector<SequenceFrame> ListSequence(const std::string& frames_dir, const std::string& list,
                                        const std::string& depth_dir, const std::string& right_dir) {
  std::vector<SequenceFrame> out;
  if (!list.empty()) {
    for (const FrameEntry& e : ReadFrameList(list)) {
      SPADE_CHECK(!e.gt.empty() || !right_dir.empty(), list, ": line ", e.line,
                  " names no ground-truth depth (second field) and no --right-dir is given");
      SequenceFrame f{e.id, e.rgb, right_dir.empty() ? e.gt : "", ""};
      if (!right_dir.empty()) f.right = right_dir + "/" + fs::path(e.rgb).filename().string();
      out.push_back(f);
    }
    return out;
  }
  if (!right_dir.empty()) {
    for (const ImagePair& p : ListStereoPairs(frames_dir, right_dir)) out.push_back({Stem(p.name), p.left_path, "", p.right_path});
    return out;
  }
  SPADE_CHECK(IsDirectory(depth_dir), depth_dir, ": not a folder (--depth-dir)");
  for (const std::string& image : SortedImages(frames_dir)) {
    out.push_back({Stem(image), image, FindDepthFor(depth_dir, Stem(image)), ""});
  }
  return out;
}

int RunTracks(const std::vector<SequenceFrame>& frames, const TrackingOptions& tracking, const std::string& calib,
              double t_unit, const std::string& out_dir, const ImageReadOptions& image_read,
              const DepthReadOptions& depth_read) {
  FeatureTracker tracker(tracking);
  std::unique_ptr<StereoRectifier> rig;
  StereoSparseOptions stereo;
  stereo.sift = tracking.sift;
  stereo.min_depth_m = tracking.min_depth_m;
  stereo.max_depth_m = tracking.max_depth_m;
  if (!calib.empty()) {
    StereoCalibrationReadOptions ro;
    ro.translation_unit_m = t_unit;
    rig = std::make_unique<StereoRectifier>(ReadStereoCalibration(calib, ro));
    std::printf("calibration: %s\n", rig->rectified().Summary().c_str());
  }
  CreateDirectories(out_dir);
  long long points = 0, longest = 0, written = 0, empty_frames = 0;
  ImageSize frame;
  for (const SequenceFrame& f : frames) {
    const TrackedFrame t = rig ? tracker.TrackStereo(ReadRgbImage(f.image, image_read),
                                                     ReadRgbImage(f.right, image_read), *rig, stereo)
                               : tracker.Track(ReadRgbImage(f.image, image_read), ReadDepth(f.depth, depth_read));
    const std::string out = out_dir + "/" + f.name + ".csv";
    if (t.points.points.empty()) {  // every reader refuses a file without a point: none is written
      std::error_code ignored;
      std::filesystem::remove(out, ignored);  // nor is an earlier run's left to pass for this one's
      std::printf("%s: %s; no point, %s not written\n", f.name.c_str(), t.Summary().c_str(), out.c_str());
      ++empty_frames;
      continue;
    }
    WriteSparsePointsCsv(out, t.points);
    ++written;
    std::printf("%s: %s\n", f.name.c_str(), t.Summary().c_str());
    points += static_cast<long long>(t.points.size());
    for (int n : t.track_lengths) longest = std::max<long long>(longest, n);
    frame = t.points.frame;
  }
  std::printf("tracks: wrote %lld CSVs to %s (%lld points, longest track %lld frames, frame %s, depth from %s)%s\n",
              written, out_dir.c_str(), points, longest, frame.ToString().c_str(), rig ? "stereo" : "ground truth",
              empty_frames > 0 ? StrCat("; ", empty_frames, " frames without a point not written").c_str() : "");
  return empty_frames > 0 ? kExitSomeFailed : kExitSuccess;
}

RigidTransform PoseFrom(const std::vector<double>& rotation_deg, const std::vector<double>& translation_m) {
  std::array<double, 3> w{}, t{};
  for (int i = 0; i < 3; ++i) {
    w[i] = rotation_deg[i] * kPi / 180.0;
    t[i] = translation_m[i];
  }
  RigidTransform pose = RigidTransform::FromRotationVector(w, t);
  pose.Check();
  return pose;
}

}  // namespace

int RunSparse(int argc, char** argv) {
  CLI::App app{
      "Sparse metric depth points (row,column,depth CSV in metres, corner-origin pixels of the image / depth map):\n"
      "  --from tracks: SIFT features tracked along a monocular sequence (--frames DIR or --list FILE), depth\n"
      "                 from ground truth (--depth-dir, or the list's second field) or from stereo (--right-dir +\n"
      "                 --calib; points in the left rectified frame); one <frame>.csv per frame in --out-dir;\n"
      "  --from sonar|dvl|laser: the sensor's beams (pose --sensor-rotation/--sensor-translation, camera frame)\n"
      "                 intersected with a dense depth map (--depth, metres) seen through --intrinsics; --out CSV."};
  std::string from, out, out_dir, depth_path, intrinsics_path, frames_dir, list, depth_dir, right_dir, calib;
  std::string depth_encoding = "auto";
  double t_unit = 1.0, max_range = 0;
  std::vector<double> rotation_deg{0, 0, 0}, translation_m{0, 0, 0};
  SonarOptions sonar;
  DvlOptions dvl;
  LaserAlignmentOptions laser;
  RayMarchOptions march;
  TrackingOptions tracking;
  app.add_option("--from", from, "source: tracks, sonar, dvl or laser")
      ->required()
      ->check(CLI::IsMember({"tracks", "sonar", "dvl", "laser"}));
  app.add_option("--out", out, "sonar/dvl/laser: output CSV (row,column,depth in metres), written atomically");
  app.add_option("--out-dir", out_dir, "tracks: output folder, <frame>.csv per frame");
  app.add_option("--depth-encoding", depth_encoding, "depth maps read: auto, m, mm, kitti, m16 (integer files)")
      ->capture_default_str();
  // Sensors.
  app.add_option("--depth", depth_path, "sonar/dvl/laser: dense depth map of the scene (metres; TIFF, npy, PFM, "
                                        "EXR, 16-bit PNG with --depth-encoding)");
  app.add_option("--intrinsics", intrinsics_path, "sonar/dvl/laser: camera intrinsics of the depth map");
  app.add_option("--sensor-rotation", rotation_deg,
                 "sensor pose: rotation vector (axis x angle) of camera_from_sensor, degrees, rx,ry,rz")
      ->expected(3)
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--sensor-translation", translation_m,
                 "sensor pose: sensor origin in the camera frame, metres, x,y,z (x right, y down, z forward)")
      ->expected(3)
      ->delimiter(',')
      ->capture_default_str();
  app.add_option("--max-range", max_range, "beam range, metres (default: sonar 10, dvl 30, laser 3)");
  app.add_option("--beams", sonar.beams, "sonar: beams in the fan")->capture_default_str();
  app.add_option("--fan-angle", sonar.fan_angle_deg, "sonar: total fan opening in the sensor's x-z plane, degrees")
      ->capture_default_str();
  app.add_option("--beam-angle", dvl.beam_angle_deg, "dvl: beam angle from the boresight, degrees")
      ->capture_default_str();
  app.add_option("--azimuth-offset", dvl.azimuth_offset_deg, "dvl: azimuth of the first beam, degrees")
      ->capture_default_str();
  app.add_option("--baseline", laser.baseline_m, "laser: distance between the two parallel beams, metres")
      ->capture_default_str();
  app.add_option("--step-px", march.step_px, "ray march: largest image move between two samples, pixels")
      ->capture_default_str();
  // Tracks.
  app.add_option("--frames", frames_dir, "tracks: folder of the sequence's images (in file-name order)");
  app.add_option("--list", list, "tracks: frame list (\"rgb gt\" lines, io/frame_list.h) instead of --frames");
  app.add_option("--depth-dir", depth_dir, "tracks: ground-truth depth maps, <frame>.<ext> or <frame>_*.<ext>");
  app.add_option("--right-dir", right_dir, "tracks: right images (same file names) for stereo depth");
  app.add_option("--calib", calib, "tracks with --right-dir: stereo calibration (as spade stereo --calib)");
  app.add_option("--t-unit", t_unit, "metres per unit of T in --calib (0.001 for mm)")->capture_default_str();
  app.add_option("--features", tracking.sift.max_features, "tracks: SIFT features per frame (0 = all)")
      ->capture_default_str();
  app.add_option("--ratio", tracking.ratio, "tracks: Lowe's ratio test between frames")->capture_default_str();
  app.add_option("--max-motion", tracking.max_motion_px, "tracks: largest frame-to-frame motion, pixels")
      ->capture_default_str();
  app.add_option("--min-depth", tracking.min_depth_m, "tracks: keep depths >= this, metres")->capture_default_str();
  app.add_option("--max-depth", tracking.max_depth_m, "tracks: keep depths <= this, metres")->capture_default_str();
  ImageReadOptions image_read;
  AddMaxImagePixelsOption(app, &image_read.max_pixels);
  SPADE_PARSE_COMMAND_LINE(app, argc, argv);

  // Options of another source are a mistake, not silently ignored.
  const std::map<std::string, std::vector<std::string>> own = {
      {"tracks", {"--out-dir", "--frames", "--list", "--depth-dir", "--right-dir", "--calib", "--t-unit",
                  "--features", "--ratio", "--max-motion", "--min-depth", "--max-depth"}},
      {"sensor", {"--out", "--depth", "--intrinsics", "--sensor-rotation", "--sensor-translation", "--max-range",
                  "--step-px"}},
      {"sonar", {"--beams", "--fan-angle"}},
      {"dvl", {"--beam-angle", "--azimuth-offset"}},
      {"laser", {"--baseline"}}};
  for (const auto& [group, names] : own) {
    const bool applies = group == from || (group == "sensor" && from != "tracks");
    for (const std::string& name : names) {
      SPADE_CHECK(applies || app.count(name) == 0, name, " does not apply to --from ", from, " (it is for ",
                  group == "sensor" ? "sonar, dvl and laser" : group, ")");
    }
  }
  DepthReadOptions depth_read;
  depth_read.encoding = ParseDepthEncoding(depth_encoding);
  depth_read.max_pixels = image_read.max_pixels;

  if (from == "tracks") {
    SPADE_CHECK(!out_dir.empty(), "--from tracks needs --out-dir");
    SPADE_CHECK(frames_dir.empty() != list.empty(), "--from tracks needs either --frames or --list");
    SPADE_CHECK(right_dir.empty() == calib.empty(), "stereo depth needs both --right-dir and --calib");
    SPADE_CHECK(!(right_dir.empty() && list.empty() && depth_dir.empty()),
                "--from tracks --frames needs the depth source: --depth-dir (ground truth) or --right-dir + --calib");
    SPADE_CHECK(right_dir.empty() || depth_dir.empty(), "give either --depth-dir or --right-dir, not both");
    SPADE_CHECK(list.empty() || depth_dir.empty(), "--list names the ground truth itself; drop --depth-dir");
    tracking.Check();
    return RunTracks(ListSequence(frames_dir, list, depth_dir, right_dir), tracking, calib, t_unit, out_dir,
                     image_read, depth_read);
  }

  SPADE_CHECK(!depth_path.empty() && !intrinsics_path.empty() && !out.empty(), "--from ", from,
              " needs --depth, --intrinsics and --out");
  CheckDistinctPaths({{"--out", out}}, {{"--depth", depth_path}, {"--intrinsics", intrinsics_path}});
  CheckSparseTextPath(out);
  const RigidTransform pose = PoseFrom(rotation_deg, translation_m);
  std::vector<Beam> beams;
  if (from == "sonar") {
    if (app.count("--max-range") > 0) sonar.max_range_m = max_range;
    beams = SonarBeams(sonar);
  } else if (from == "dvl") {
    if (app.count("--max-range") > 0) dvl.max_range_m = max_range;
    beams = DvlBeams(dvl);
  } else {
    if (app.count("--max-range") > 0) laser.max_depth_m = max_range;
    beams = LaserScalerBeams(laser);
  }
  const DepthMap scene = ReadDepth(depth_path, depth_read);
  Intrinsics k = ReadIntrinsics(intrinsics_path);
  // A calibration of another resolution is rescaled to the depth map (Intrinsics::ScaledTo), as infer --ply does;
  // one of another camera (transposed, aspect more than 2x off) is refused.
  if (!k.size.Empty() && k.size != scene.size) {
    const std::string stretched = CheckFrameFits(k.size, scene.size, "calibration", intrinsics_path,
                                                 StrCat(" (", depth_path, "): give the intrinsics of the depth map's camera"));
    if (!stretched.empty()) LogWarning(intrinsics_path, ": ", stretched);
    std::printf("intrinsics: %s rescaled from %s to the depth map's %s\n", intrinsics_path.c_str(),
                k.size.ToString().c_str(), scene.size.ToString().c_str());
    k = k.ScaledTo(scene.size);
  }
  const SensorEmulationResult r = EmulateSensor(beams, pose, scene, k, march);
  // Every reader refuses a file without a point: say so now rather than leave one for the next command.
  SPADE_CHECK(!r.points.points.empty(), from, ": ", r.Summary(), ": no point, ", out,
              " not written (check the pose, --max-range and the depth map)");
  WriteSparsePointsCsv(out, r.points);
  std::printf("%s: %s; wrote %s (%zu points, frame %s)\n", from.c_str(), r.Summary().c_str(), out.c_str(),
              r.points.size(), r.points.frame.ToString().c_str());
  return 0;
}
#endif

}  // namespace spade
