// `spade stereo`: sparse metric depth points from a stereo pair (stereo/stereo_sparse.h), one pair or a folder.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

#include "spade/config.h"
#include "spade/exe/cli.h"
#include "spade/exe/run_functions.h"
#include "spade/util/check.h"
#include "spade/util/error_message.h"

#ifdef SPADE_HAVE_OPENCV
#include <filesystem>
#include <vector>

#include "spade/io/image_io.h"
#include "spade/io/image_pairs.h"
#include "spade/io/intrinsics_io.h"
#include "spade/io/sparse_io.h"
#include "spade/stereo/sparse_overlay.h"
#include "spade/stereo/stereo_calibration.h"
#include "spade/stereo/stereo_sparse.h"
#include "spade/util/atomic_file.h"
#include "spade/util/batch.h"
#include "spade/util/progress.h"
#include "spade/util/string_util.h"
#endif

namespace spade {

#ifndef SPADE_HAVE_OPENCV
int RunStereo(int, char**) {
  std::fprintf(stderr, "spade stereo: this build has no OpenCV (SPADE_WITH_OPENCV=OFF)\n");
  return 1;
}
#else
namespace {

void PrintResult(const std::string& name, const StereoSparseResult& r) {
  if (!r.notice.empty()) std::fprintf(stderr, "%s\n", r.notice.c_str());
  std::printf("%s: %s; %.1f ms (detect %.1f, match %.1f, filter %.1f)%s%s\n", name.c_str(),
              r.counts.Summary().c_str(), r.timings.total_ms, r.timings.detect_ms, r.timings.match_ms,
              r.timings.filter_ms, r.too_few_matches ? "; " : "", r.message.c_str());
}

// The library checks the sizes too, but only the command knows the files.
void CheckPairSizes(const std::string& left_path, const ImageU8& left, const std::string& right_path,
                    const ImageU8& right, const StereoRectifier& rig, const std::string& calib_path) {
  SPADE_CHECK(left.size == right.size, "the left image ", left_path, " is ", left.size.ToString(),
              " but the right image ", right_path, " is ", right.size.ToString(),
              ": a rectified pair has one size");
  const ImageSize calibrated = rig.rectified().size;
  // A --focal/--baseline rig takes the first left image's size; a --calib rig the file's.
  SPADE_CHECK(left.size == calibrated, "the images ", left_path, " and ", right_path, " are ", left.size.ToString(),
              calib_path.empty() ? StrCat(", the first pair (and so the --focal/--cx/--cy rig) ", calibrated.ToString(),
                                          ": a folder run needs one image size")
                                 : StrCat(", the calibration ", calib_path, " is for ", calibrated.ToString(),
                                          ": calibrate the rig at the size of its images"));
}

}  // namespace

int RunStereo(int argc, char** argv) {
  CLI::App app{
      "Sparse metric depth points from a stereo pair: SIFT (or --detector orb|akaze|brisk) on both (rectified)\n"
      "images, row-band matching (ratio test, cross-check, |dy| <= --epipolar-px, disparity within the\n"
      "--min/--max-depth range), d > 0, optional sub-pixel refinement and RANSAC;\n"
      "depth = f*B/(d + doffs) in metres. Points are in the LEFT RECTIFIED image's frame (row,column,depth CSV,\n"
      "corner-origin pixels: column = x_opencv + 0.5). A pair with fewer than --min-matches points is skipped."};
  std::string left, right, calib, out, overlay, left_dir, right_dir, out_dir, overlay_dir;
  double focal = 0, baseline = 0, cx = -1, cy = -1, doffs = 0, t_unit = 1.0;
  StereoSparseOptions o;
  app.add_option("--left", left, "left image (PNG, JPEG, TIFF)");
  app.add_option("--right", right, "right image");
  app.add_option("--left-dir", left_dir, "folder of left images (pairs matched by file name in --right-dir)");
  app.add_option("--right-dir", right_dir, "folder of right images");
  app.add_option("--calib", calib,
                 "stereo calibration: OpenCV YAML/XML (K1 D1 K2 D2 R T + size, or focal/baseline) or Middlebury "
                 "calib.txt");
  app.add_option("--t-unit", t_unit, "metres per unit of T in --calib (0.001 for mm)")->capture_default_str();
  app.add_option("--focal", focal, "rectified pair: focal length f, pixels");
  app.add_option("--baseline", baseline, "rectified pair: baseline B, metres");
  app.add_option("--cx", cx, "rectified pair: left principal point x, pixels (OpenCV centre convention; default "
                             "image centre)");
  app.add_option("--cy", cy, "rectified pair: principal point y, pixels (default image centre)");
  app.add_option("--doffs", doffs, "rectified pair: cx_right - cx_left, pixels (Middlebury doffs)")
      ->capture_default_str();
  app.add_option("--out", out, "output CSV (row,column,depth in metres), written atomically");
  app.add_option("--out-dir", out_dir, "folder mode: output folder, <name>.csv per pair");
  app.add_option("--overlay", overlay,
                 "also write the points coloured by depth (turbo) over the left image, with a depth legend in metres "
                 "(format by the extension: .png, .jpg, .tif, .ppm)");
  app.add_option("--overlay-dir", overlay_dir, "folder mode: overlays as <name>.png");
  std::string rectified_left, rectified_intrinsics;
  app.add_option("--rectified-left", rectified_left,
                 "also write the left image in the points' frame: rectified (raw calibrations; else the input "
                 "itself), for infer --image (.png, .jpg, .tif, .ppm)");
  app.add_option("--rectified-intrinsics", rectified_intrinsics,
                 "also write that image's camera (OpenCV YAML: fx = fy = f, cx, cy, size), for infer --ply with "
                 "--intrinsics");
  app.add_option("--min-depth", o.min_depth_m, "keep depths >= this, metres")->capture_default_str();
  app.add_option("--max-depth", o.max_depth_m, "keep depths <= this, metres")->capture_default_str();
  app.add_option("--ratio", o.ratio,
                 "Lowe's ratio test threshold of --matcher global (the band matcher, the default, has --band-ratio)")
      ->capture_default_str();
  app.add_option("--epipolar-px", o.epipolar_px, "max |y_left - y_right|, pixels")->capture_default_str();
  app.add_flag("--ransac", o.ransac, "RANSAC on the essential matrix (p 0.999, 1 px)");
  app.add_option("--ransac-px", o.ransac_threshold_px, "RANSAC inlier threshold, pixels")->capture_default_str();
  app.add_flag("--subpixel,!--no-subpixel", o.subpixel,
               "sub-pixel disparity (ZNCC + parabola along the row); needed by the binary detectors (--detector orb "
               "--subpixel is the real-time option)")
      ->capture_default_str();
  app.add_option("--features", o.sift.max_features, "SIFT features per image (0 = all)")->capture_default_str();
  std::string detector = StereoDetectorName(o.detector), matcher = StereoMatcherName(o.matcher);
  app.add_option("--detector", detector,
                 "features: sift (SPEC §8; the paper's exact setting adds --matcher global --features 2000 "
                 "--contrast 0.04), orb (with --subpixel: 5-10x faster), akaze or brisk (docs/stereo.md)")
      ->capture_default_str();
  app.add_option("--binary-features", o.binary_max_features, "ORB/AKAZE/BRISK features per image (0 = all but ORB)")
      ->capture_default_str();
  app.add_option("--matcher", matcher,
                 "band: each left feature against the right features of its rows, best within the disparity range "
                 "of --min-depth/--max-depth; global: whole-image brute force")
      ->capture_default_str();
  app.add_option("--band-ratio", o.band_ratio, "ratio test of the band matcher")->capture_default_str();
  app.add_option("--grid-px", o.grid_cell_px, "grid bucketing: cell size, pixels (0 = off)")->capture_default_str();
  app.add_option("--grid-max", o.grid_max_per_cell, "grid bucketing: points kept per cell, best matches first")
      ->capture_default_str();
  app.add_option("--contrast", o.sift.contrast_threshold, "SIFT DoG contrast threshold (OpenCV's default: 0.04)")
      ->capture_default_str();
  app.add_option("--min-matches", o.min_matches, "fewer points: the pair is reported as too few and skipped")
      ->capture_default_str();
  app.add_option("--sift-max-pixels", o.sift_detection_max_pixels,
                 "SIFT: a larger image is detected on a coarser pyramid level (halved until at most this many "
                 "pixels) and each match refined at full resolution (ZNCC); 0 = detect at full resolution")
      ->capture_default_str();
  app.add_option("--max-working-pixels", o.max_working_pixels,
                 "a larger pair is detected on a copy downscaled to this many pixels; points, disparities and "
                 "depths stay in the input frame (0 = no limit)")
      ->capture_default_str();
  ImageReadOptions image_read;
  AddMaxImagePixelsOption(app, &image_read.max_pixels);
  SPADE_PARSE_COMMAND_LINE(app, argc, argv);
  o.detector = ParseStereoDetector(detector);
  o.matcher = ParseStereoMatcher(matcher);
  // Each matcher has its own ratio test: the other's option would be ignored, silently.
  SPADE_CHECK(o.matcher == StereoMatcher::kGlobal || app.count("--ratio") == 0,
              "--ratio is the ratio test of --matcher global; the band matcher (the default) takes --band-ratio");
  SPADE_CHECK(o.matcher == StereoMatcher::kBand || app.count("--band-ratio") == 0,
              "--band-ratio is the band matcher's ratio test; --matcher global takes --ratio");

  const bool folder = !left_dir.empty() || !right_dir.empty();
  if (folder) {
    SPADE_CHECK(!left_dir.empty() && !right_dir.empty() && !out_dir.empty(),
                "folder mode needs --left-dir, --right-dir and --out-dir");
    SPADE_CHECK(left.empty() && right.empty() && out.empty(), "use either --left/--right/--out or the folder options");
    SPADE_CHECK(overlay.empty(), "--overlay is for one pair (--left/--right); in folder mode use --overlay-dir");
    SPADE_CHECK(rectified_left.empty() && rectified_intrinsics.empty(),
                "--rectified-left / --rectified-intrinsics are for one pair (--left/--right)");
  } else {
    SPADE_CHECK(overlay_dir.empty(), "--overlay-dir is for folder mode (--left-dir/--right-dir); for one pair use "
                "--overlay");
    SPADE_CHECK(!left.empty() && !right.empty() && !out.empty(), "need --left, --right and --out (or --left-dir ...)");
  }
  const bool has_focal = app.count("--focal") > 0, has_baseline = app.count("--baseline") > 0;
  SPADE_CHECK(calib.empty() != (!has_focal && !has_baseline), "give either --calib or --focal and --baseline");
  SPADE_CHECK(!calib.empty() || has_baseline, "--focal needs --baseline (the stereo baseline B, metres)");
  SPADE_CHECK(!calib.empty() || has_focal, "--baseline needs --focal (the rectified focal length f, pixels)");
  o.Check();
  // Refused before any work: an output on an input (it would be destroyed) or on another output, and an overlay
  // the image writer cannot write.
  if (folder) {
    CheckDistinctPaths({{"--overlay-dir", overlay_dir}}, {{"--left-dir", left_dir}, {"--right-dir", right_dir}});
  } else {
    CheckDistinctPaths({{"--out", out}, {"--overlay", overlay}, {"--rectified-left", rectified_left},
                        {"--rectified-intrinsics", rectified_intrinsics}},
                       {{"--left", left}, {"--right", right}, {"--calib", calib}});
    CheckSparseTextPath(out);
    CheckOutputFile(out);  // its folder exists and is writable: found before the matching, not after
    for (const std::string* image_out : {&overlay, &rectified_left}) {
      if (image_out->empty()) continue;
      CheckWritableImagePath(*image_out);
      CheckOutputFile(*image_out);
    }
    if (!rectified_intrinsics.empty()) {
      const std::string ext = FileExtension(rectified_intrinsics);
      SPADE_CHECK(ext == ".yaml" || ext == ".yml", rectified_intrinsics,
                  ": --rectified-intrinsics is written as OpenCV YAML (.yaml / .yml)");
      CheckOutputFile(rectified_intrinsics);
    }
  }

  // The image size is needed for a rectified rig given on the command line: take it from the first left image.
  std::vector<ImagePair> pairs;
  std::vector<std::string> unpaired;  // left images without a right one: named, no CSV, exit 3
  if (folder) {
    pairs = ListStereoPairs(left_dir, right_dir, &unpaired);
    // Outputs are named <stem>.csv / <stem>.png: a.png and a.jpg would overwrite each other's, silently.
    CheckDistinctOutputNames(pairs, left_dir, ".csv");
    CreateDirectories(out_dir);
    if (!overlay_dir.empty()) CreateDirectories(overlay_dir);
  }
  const std::string first_left = folder ? pairs.front().left_path : left;
  StereoCalibration calibration;
  if (!calib.empty()) {
    StereoCalibrationReadOptions ro;
    ro.translation_unit_m = t_unit;
    calibration = ReadStereoCalibration(calib, ro);
  } else {
    calibration = StereoCalibration::FromRectified(ReadRgbImage(first_left, image_read).size, focal, baseline, cx, cy, doffs);
    calibration.Check();
  }
  const StereoRectifier rig(calibration);
  std::printf("calibration: %s\n", rig.rectified().Summary().c_str());

  if (!folder) {
    const ImageU8 left_image = ReadRgbImage(left, image_read), right_image = ReadRgbImage(right, image_read);
    CheckPairSizes(left, left_image, right, right_image, rig, calib);
    const StereoSparseResult r = ComputeStereoSparse(left_image, right_image, rig, o);
    PrintResult(left, r);
    // No point at all (--min-matches 0): a file every reader refuses is not written either. A failed run: exit 2
    // (3 is for folder runs with some failed pairs).
    if (r.too_few_matches || r.points.points.empty()) {
      std::fprintf(stderr, "spade stereo: error: %s; %s not written\n",
                   r.too_few_matches ? r.message.c_str() : "no point", out.c_str());
      return kExitError;
    }
    WriteSparsePointsCsv(out, r.points);
    std::printf("wrote %s (%zu points, frame %s)\n", out.c_str(), r.points.size(),
                r.points.frame.ToString().c_str());
    ImageU8 rectified, rectified_right;
    if (!overlay.empty() || !rectified_left.empty()) rig.Rectify(left_image, right_image, &rectified, &rectified_right);
    if (!overlay.empty()) {
      WriteRgbImage(overlay, DrawSparseOverlay(rectified, r.points));
      std::printf("wrote %s\n", overlay.c_str());
    }
    if (!rectified_left.empty()) {
      WriteRgbImage(rectified_left, rectified);
      std::printf("wrote %s (the left image in the points' frame)\n", rectified_left.c_str());
    }
    if (!rectified_intrinsics.empty()) {
      WriteIntrinsicsYaml(rectified_intrinsics, rig.rectified().LeftIntrinsics());
      std::printf("wrote %s (its camera)\n", rectified_intrinsics.c_str());
    }
    // A raw calibration was rectified: the points do not refer to the input left image's pixels (used with it,
    // 86 % of Motorcycle's points were within 5 % of the ground truth instead of 96 %).
    if (rig.needs_remap() && rectified_left.empty()) {
      std::printf("note: the points are in the rectified left frame, not %s's: --rectified-left writes that image "
                  "(and --rectified-intrinsics its camera) for spade infer\n",
                  left.c_str());
    }
    return 0;
  }

  const long long missing = static_cast<long long>(unpaired.size());
  const size_t total = pairs.size() + unpaired.size();
  long long skipped = 0, failed = 0, points = 0;
  bool noticed = false;
  // Every left image that gets no CSV is named, with its reason (a later `infer --list` would miss its points).
  for (const std::string& name : unpaired)
    std::fprintf(stderr, "spade stereo: %s: no right image of that name in %s: skipped\n", name.c_str(),
                 right_dir.c_str());
  ProgressBar bar("stereo", static_cast<long long>(total), "pair");
  if (missing > 0) bar.Advance(missing);
  for (const ImagePair& pair : pairs) {
    const std::string& name = pair.name;
    const std::string stem = std::filesystem::path(name).stem().string();
    // One bad pair (unreadable, wrong size, out of memory, an OpenCV error, ...) does not stop the folder.
    const bool ok = RunBatchItem(
        name,
        [&] {
          const ImageU8 li = ReadRgbImage(pair.left_path, image_read);
          const ImageU8 ri = ReadRgbImage(pair.right_path, image_read);
          CheckPairSizes(pair.left_path, li, pair.right_path, ri, rig, calib);
          const StereoSparseResult res = ComputeStereoSparse(li, ri, rig, o);
          if (!res.notice.empty() && !noticed) {  // the rig's pairs share one size: said once
            std::fprintf(stderr, "\n%s\n", res.notice.c_str());
            noticed = true;
          }
          if (res.too_few_matches || res.points.points.empty()) {
            ++skipped;
            std::fprintf(stderr, "\nspade stereo: %s: %s\n", name.c_str(),
                         res.too_few_matches ? res.message.c_str() : "no point: frame skipped");
          } else {
            WriteSparsePointsCsv(out_dir + "/" + stem + ".csv", res.points);
            points += static_cast<long long>(res.points.size());
            if (!overlay_dir.empty()) {
              ImageU8 lr, rr;
              rig.Rectify(li, ri, &lr, &rr);
              WriteRgbImage(overlay_dir + "/" + stem + ".png", DrawSparseOverlay(lr, res.points));
            }
          }
          bar.SetSuffix(name + ": " + res.counts.Summary());
        },
        [](const std::string& message) { std::fprintf(stderr, "\nspade stereo: %s\n", message.c_str()); });
    if (!ok) ++failed;
    bar.Advance();
  }
  bar.Finish();
  std::printf("%zu pairs: %lld written to %s (%lld points), %lld skipped (too few matches or the same image twice), "
              "%lld without a right image, %lld failed\n",
              total, static_cast<long long>(total) - skipped - missing - failed, out_dir.c_str(), points,
              skipped, missing, failed);
  return failed + skipped + missing > 0 ? kExitSomeFailed : kExitSuccess;
}
#endif

}  // namespace spade
