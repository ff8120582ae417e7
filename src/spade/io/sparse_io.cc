#include "spade/io/sparse_io.h"

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <iomanip>
#include <set>
#include <sstream>
#include <utility>
#include <vector>

#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

bool IsDepthImageExtension(const std::string& ext) {
  return ext == ".png" || ext == ".tif" || ext == ".tiff" || ext == ".npy" || ext == ".pfm" || ext == ".exr";
}

bool IsIntegerEncoding(DepthEncoding e) {
  return e == DepthEncoding::kMillimetresU16 || e == DepthEncoding::kKittiU16 || e == DepthEncoding::kMetresU16;
}

// The usual camera frames (height x width) SuggestSparseFrame chooses from.
constexpr ImageSize kUsualFrames[] = {{120, 160},  {240, 320},  {480, 640},   {600, 800},   {720, 1280},
                                      {768, 1024}, {960, 1280}, {1080, 1920}, {1200, 1600}, {1536, 2048}};
// SparseFrameWarning: the "all points in the top-left corner" test needs this many points, and the corner is
// this fraction of the frame's height and width.
constexpr long long kMinPointsForCornerTest = 20;
// No frame is suggested for coordinates beyond this many pixels (not a camera frame; garbage or another unit).
constexpr int kLargestSuggestedSide = 1 << 16;
constexpr double kCornerFraction = 0.7;  // catches a 1.5x smaller frame (points reach 67 % of each side)
// Points of a correct frame all lie in it: this share outside it (dropped) is worth a word even when most fit (row
// and column swapped drops those beyond the shorter side); so is this share of depths <= 0 in memory.
constexpr double kDroppedShareWarned = 0.05;
// The UTF-8 byte-order mark Excel's "CSV UTF-8" and some Windows editors put before the first line.
constexpr char kUtf8ByteOrderMark[] = "\xEF\xBB\xBF";

std::string Number(double v) {
  std::ostringstream s;
  s << std::setprecision(4) << v;
  return s.str();
}

// "--sparse-frame 240x320" or, for the Python module, "frame=(240, 320)".
std::string FrameHint(const SparseReadReport& report, ImageSize frame) {
  if (report.hints == SparseReadReport::HintSyntax::kPython)
    return StrCat("frame=(", frame.height, ", ", frame.width, ")");
  if (report.hints == SparseReadReport::HintSyntax::kCpp)
    return StrCat("SparsePoints.frame = {", frame.height, ", ", frame.width, "}");
  return "--sparse-frame " + frame.ToString();
}

// Adds a point's coordinates to the report's extent (finite ones only): count, largest and smallest row and
// column, rows with a negative coordinate.
void NoteCoordinates(const SparsePoint& p, SparseReadReport* report) {
  if (!std::isfinite(p.u) || !std::isfinite(p.v)) return;
  ++report->finite_coordinates;
  report->max_v = std::max(report->max_v, p.v);
  report->max_u = std::max(report->max_u, p.u);
  report->min_v = std::min(report->min_v, p.v);
  report->min_u = std::min(report->min_u, p.u);
  report->negative_coordinates += p.v < 0 || p.u < 0;
}

// strtod on the whole (trimmed) field; accepts nan/inf so they are counted as non-finite, not unparsable.
bool ParseField(const std::string& field, float* value) {
  const std::string t = Trim(field);
  if (t.empty()) return false;
  char* end = nullptr;
  const double v = std::strtod(t.c_str(), &end);
  if (end != t.c_str() + t.size()) return false;
  *value = static_cast<float>(v);
  return true;
}

std::vector<std::string> SplitFields(const std::string& line, bool comma) {
  return comma ? Split(line, ',') : SplitWhitespace(line);
}

// Kept points at the same (u, v) as an earlier kept point: exact duplicates are already gone, so each has another
// depth than that point, and rasterising keeps only the last of them.
long long CountConflictingDepths(const SparsePoints& points) {
  std::set<std::pair<float, float>> seen;
  long long conflicting = 0;
  for (const SparsePoint& p : points.points) conflicting += !seen.insert({p.u, p.v}).second;
  return conflicting;
}

SparsePoints ReadSparseImage(const std::string& path, const SparseReadOptions& options,
                             SparseRejections* rejections, SparseReadReport* report) {
  DepthReadReport depth_report;
  const DepthMap depth = ReadDepth(path, options.image, &depth_report);
  SparsePoints points;
  points.frame = depth.size;
  points.own_frame = true;
  for (int r = 0; r < depth.size.height; ++r)
    for (int c = 0; c < depth.size.width; ++c)
      if (depth.IsValid(r, c)) points.points.push_back({c + 0.5f, r + 0.5f, depth.at(r, c)});
  SparseRejections local;
  local.non_finite = depth_report.non_finite;
  local.non_positive = depth_report.negative;
  if (rejections != nullptr) *rejections = local;
  if (report != nullptr) {
    *report = SparseReadReport();
    report->format = "depth image (" + depth_report.format + ")";
    report->rows = depth_report.valid + depth_report.non_finite + depth_report.negative;
    report->kept = static_cast<long long>(points.size());
    report->frame = depth.size;
    report->encoding = options.image.encoding;
  }
  return points;
}

}  // namespace

void SparseReadOptions::Check() const {
  image.Check();
  SPADE_CHECK(std::isfinite(depth_scale) && depth_scale > 0, "SparseReadOptions.depth_scale must be finite and > 0, got ",
              depth_scale);
}

SparsePoints ReadSparsePoints(const std::string& path, ImageSize frame, const SparseReadOptions& options,
                              SparseRejections* rejections, SparseReadReport* report) {
  options.Check();
  if (IsDepthImageExtension(FileExtension(path))) return ReadSparseImage(path, options, rejections, report);

  SPADE_CHECK(!frame.Empty(), path, ": sparse text points need the pixel frame they refer to (e.g. 240x320 for ",
              "FLSea), got ", frame.ToString());
  std::string text = ReadFileToString(path);
  if (text.rfind(kUtf8ByteOrderMark, 0) == 0) text.erase(0, sizeof(kUtf8ByteOrderMark) - 1);
  SPADE_CHECK(!text.empty(), path, ": empty file, no sparse points");
  SPADE_CHECK(text.find('\0') == std::string::npos, path,
              ": binary file, not a text point list (sparse depth images need a .png/.tif/.npy/.pfm/.exr name)");
  // Classic Mac OS line endings (CR only): one line per CR, as CRLF and LF files.
  if (text.find('\n') == std::string::npos) std::replace(text.begin(), text.end(), '\r', '\n');

  SparsePoints raw;
  raw.frame = frame;
  SparseReadReport local;
  local.text = true;
  local.frame = frame;
  local.encoding = options.image.encoding;
  const float depth_factor = static_cast<float>(MetresPerUnit(options.image.encoding)) * options.depth_scale;
  bool first = true, comma = false, header = false;
  size_t row_col = 0, col_col = 1, depth_col = 2, needed = 3;
  std::istringstream lines(text);
  std::string line;
  long long line_number = 0;
  while (std::getline(lines, line)) {
    ++line_number;
    // '#' starts a comment, on a line of its own or after the fields ("120.5,200.25,3.1  # from the DVL").
    const std::string trimmed = Trim(line.substr(0, line.find('#')));
    if (trimmed.empty()) continue;
    if (first) {
      first = false;
      comma = trimmed.find(',') != std::string::npos;
      const auto fields = SplitFields(trimmed, comma);
      float probe;
      if (!fields.empty() && !ParseField(fields[0], &probe)) {
        header = true;
        // Names by role, most specific first: a SLAM export with pixel and camera-frame columns
        // (u,v,depth,x,y,z) takes u, v and depth; z outranks d (disparity in stereo exports u,v,d,x,y,z); two
        // columns of one rank (depth and depth_m) are ambiguous and refused.
        static const std::vector<std::vector<std::string>> kNames[3] = {
            {{"row"}, {"v"}, {"y"}}, {{"column", "col"}, {"u"}, {"x"}}, {{"depth", "depth_m"}, {"z"}, {"d"}}};
        size_t found[3] = {SIZE_MAX, SIZE_MAX, SIZE_MAX};
        size_t found_rank[3] = {SIZE_MAX, SIZE_MAX, SIZE_MAX};
        for (size_t i = 0; i < fields.size(); ++i) {
          const std::string name = ToLower(Trim(fields[i]));
          for (int role = 0; role < 3; ++role) {
            for (size_t rank = 0; rank < kNames[role].size(); ++rank) {
              const auto& names = kNames[role][rank];
              if (std::find(names.begin(), names.end(), name) == names.end()) continue;
              SPADE_CHECK(rank != found_rank[role], path, ": line ", line_number, ": header '",
                          AbbreviateMiddle(trimmed, 200), "' names the ", role == 0 ? "row" : role == 1 ? "column" : "depth",
                          " twice ('", Trim(fields[found[role]]), "' and '", Trim(fields[i]),
                          "'): keep one, or rename the other");
              if (rank < found_rank[role]) {
                found[role] = i;
                found_rank[role] = rank;
              }
            }
          }
        }
        SPADE_CHECK(found[0] != SIZE_MAX && found[1] != SIZE_MAX && found[2] != SIZE_MAX, path, ": line ",
                    line_number, ": header '", AbbreviateMiddle(trimmed, 200),
                    "' must name a row (row/v/y), a column (column/col/u/x) and a depth (depth/depth_m/z/d) column");
        row_col = found[0];
        col_col = found[1];
        depth_col = found[2];
        needed = std::max({row_col, col_col, depth_col}) + 1;
        continue;
      }
    }
    ++local.rows;
    const auto fields = SplitFields(trimmed, comma);
    SparsePoint p;
    if (fields.size() < needed || !ParseField(fields[row_col], &p.v) || !ParseField(fields[col_col], &p.u) ||
        !ParseField(fields[depth_col], &p.depth_m)) {
      ++local.unparsable;
      continue;
    }
    p.depth_m *= depth_factor;
    NoteCoordinates(p, &local);
    raw.points.push_back(p);
  }
  local.format = std::string(comma ? "csv" : "whitespace text") + (header ? " with header" : " without header");

  SparseRejections rejected;
  SparsePoints points = CleanSparsePoints(raw, &rejected);
  local.kept = static_cast<long long>(points.size());
  local.conflicting_depths = CountConflictingDepths(points);
  if (rejections != nullptr) *rejections = rejected;
  if (report != nullptr) *report = local;
  if (points.points.empty()) {
    const std::string advice = SparseFrameWarning(local, rejected, options.image_size);
    SPADE_THROW(path, ": no valid sparse point (", local.rows, " data rows, ", local.unparsable, " unparsable; ",
                rejected.Summary(frame), ")", advice.empty() ? "" : ": ", advice);
  }
  return points;
}

std::string SparseReadSummary(const SparseReadReport& report, const SparseRejections& rejections) {
  std::string dropped = rejections.Summary(report.frame);  // "3 dropped: 1 NaN/inf, 2 duplicates" or "none dropped"
  if (report.unparsable > 0) {
    const size_t colon = dropped.find(':');
    dropped = StrCat(rejections.Total() + report.unparsable, " dropped:",
                     colon == std::string::npos ? std::string() : dropped.substr(colon + 1) + ",", " ",
                     report.unparsable, " unparsable");
  }
  std::string summary = StrCat(report.rows, report.text ? " rows read, " : " non-empty pixels read, ", report.kept,
                               " kept (", dropped, ")");
  if (report.conflicting_depths > 0) {
    summary += StrCat("; ", report.conflicting_depths,
                      " share their coordinates with an earlier point of another depth (the last one is used)");
  }
  return summary;
}

bool IsSparseDepthImagePath(const std::string& path) { return IsDepthImageExtension(FileExtension(path)); }

ImageSize SuggestSparseFrame(float max_v, float max_u, ImageSize image, ImageSize within) {
  const auto fits = [&](ImageSize f) {
    return !f.Empty() && max_v < f.height && max_u < f.width &&
           (within.Empty() || (f != within && f.height <= within.height && f.width <= within.width));
  };
  ImageSize best;
  for (const ImageSize& f : kUsualFrames) {
    if (fits(f) && (best.Empty() || f.NumPixels() < best.NumPixels())) best = f;
  }
  if (fits(image) && (best.Empty() || image.NumPixels() <= best.NumPixels())) best = image;
  if (!best.Empty()) return best;
  const auto round_up = [](float extent) {
    // Clamped first: a garbage coordinate (1e12) must not overflow the int conversion.
    const float clamped = std::min(std::max(extent, 0.0f), static_cast<float>(kLargestSuggestedSide));
    const int n = static_cast<int>(std::floor(clamped)) + 1;  // pixels needed
    return (n + 15) / 16 * 16;
  };
  return ImageSize{round_up(max_v), round_up(max_u)};
}

std::string SparseFrameWarning(const SparseReadReport& report, const SparseRejections& rejections, ImageSize image) {
  if (!report.text || report.finite_coordinates == 0 || report.frame.Empty()) return "";
  const std::string frame = report.frame.ToString();
  const std::string extent = StrCat("rows reach ", Number(report.max_v), ", columns ", Number(report.max_u));
  // Row and column swapped (x, y order): rows reach past the height but stay within the width, columns within
  // the height.
  const bool swapped_fits = report.max_v >= report.frame.height && report.max_v < report.frame.width &&
                            report.max_u < report.frame.height && report.min_v >= 0 && report.min_u >= 0;
  const char* swapped_hint = ": row and column swapped? the columns are row, column, depth (y before x); swapped, "
                             "every point would fit";
  if (2 * rejections.outside_frame > report.finite_coordinates) {
    // Most of those outside are negative: no frame fits, the origin is not the top-left corner (one stray -0.3
    // among points of a larger frame keeps the frame advice below).
    if (2 * report.negative_coordinates > rejections.outside_frame) {
      return StrCat(rejections.outside_frame, " of ", report.finite_coordinates, " points lie outside the ", frame,
                    " frame they were read in (smallest row ", Number(report.min_v), ", smallest column ",
                    Number(report.min_u), "): coordinates are "
                    "pixels from the top-left corner, never negative; measured from the image centre or the "
                    "principal point? add cy to rows and cx to columns");
    }
    if (std::max(report.max_v, report.max_u) > kLargestSuggestedSide) {
      return StrCat(rejections.outside_frame, " of ", report.finite_coordinates, " points lie outside the ", frame,
                    " frame they were read in (", extent, "), far beyond any camera frame: are the columns row, ",
                    "column, depth in pixels?");
    }
    if (swapped_fits) {
      return StrCat(rejections.outside_frame, " of ", report.finite_coordinates, " points lie outside the ", frame,
                    " frame they were read in (", extent, ")", swapped_hint);
    }
    return StrCat(rejections.outside_frame, " of ", report.finite_coordinates, " points lie outside the ", frame,
                  " frame they were read in (", extent, "): their coordinates refer to a larger frame; give it, ",
                  "e.g. ", FrameHint(report, SuggestSparseFrame(report.max_v, report.max_u, image)));
  }
  if (rejections.outside_frame > 0 &&
      static_cast<double>(rejections.outside_frame) >= kDroppedShareWarned * report.finite_coordinates) {
    return StrCat(rejections.outside_frame, " of ", report.finite_coordinates, " points lie outside the ", frame,
                  " frame they were read in and are dropped (", extent, ")", swapped_fits ? swapped_hint : "");
  }
  if (report.finite_coordinates >= kMinPointsForCornerTest && report.max_v < kCornerFraction * report.frame.height &&
      report.max_u < kCornerFraction * report.frame.width) {
    const auto percent = [](double part, int whole) { return Number(std::round(100.0 * (part + 1) / whole)); };
    return StrCat("all ", report.finite_coordinates, " points lie in the top-left ", percent(report.max_v, report.frame.height),
                  "% x ", percent(report.max_u, report.frame.width), "% of the ", frame, " frame they were read in (",
                  extent, "): their coordinates probably refer to a smaller frame; give it, e.g. ",
                  FrameHint(report, SuggestSparseFrame(report.max_v, report.max_u, image, report.frame)));
  }
  return "";
}

namespace {

// What a depth beyond one end of the valid range (min_m, max_m) most likely means, given how the file was read.
// Too deep when read as metres: a median below min_m in millimetres (0.1 m: 100) is centimetres; up to max_m in
// centimetres (12 m: 1200) either fits (following a millimetre-only hint gave a 10x error, silently).
std::string UnitHint(const SparseReadReport& report, bool above, double median, double min_m, double max_m) {
  const DepthEncoding e = report.encoding;
  const bool metres = e == DepthEncoding::kAuto || e == DepthEncoding::kMetresFloat;
  if (above && metres && median < max_m * 100) {
    const bool both = median >= min_m * 1000;
    const std::string unit = both ? "millimetres or centimetres? " : "centimetres? ";
    if (report.hints == SparseReadReport::HintSyntax::kPython)
      return unit + (both ? "give metres (points[:, 2] / 1000 or / 100)" : "give metres (points[:, 2] / 100)");
    if (report.hints == SparseReadReport::HintSyntax::kCpp) return unit + "SparsePoint.depth_m is metres";
    if (report.text)
      return unit + (both ? "give metres, or --sparse-encoding mm for millimetres (centimetres: the depths / 100)"
                          : "give metres (the depths / 100; --sparse-encoding has no cm)");
    return unit + "the file must hold metres";
  }
  if (report.hints == SparseReadReport::HintSyntax::kPython)
    return above ? "millimetres? give metres (points[:, 2] / 1000)" : "the depths must be metres";
  if (report.hints == SparseReadReport::HintSyntax::kCpp)
    return above ? "millimetres? SparsePoint.depth_m is metres" : "SparsePoint.depth_m must be metres";
  if (report.text) {
    switch (e) {
      case DepthEncoding::kMillimetresU16:
        return above ? "the depths must be millimetres with --sparse-encoding mm"
                     : "metres already? drop --sparse-encoding mm";
      case DepthEncoding::kKittiU16:
        return above ? "millimetres? use --sparse-encoding mm" : "metres already? drop --sparse-encoding kitti";
      default:
        return above ? "millimetres? give metres or --sparse-encoding mm" : "the depths must be metres";
    }
  }
  if (!IsIntegerEncoding(e)) return above ? "millimetres? the file must hold metres" : "the file must hold metres";
  switch (e) {
    case DepthEncoding::kMillimetresU16:
      return above ? "check the file's unit (--sparse-encoding mm, kitti or m16)"
                   : "metres x 256 or whole metres? try --sparse-encoding kitti or m16";
    case DepthEncoding::kKittiU16:
      return above ? "millimetres? use --sparse-encoding mm" : "whole metres? try --sparse-encoding m16";
    default:
      return above ? "millimetres or metres x 256? use --sparse-encoding mm or kitti"
                   : "check the file's unit (--sparse-encoding mm, kitti or m16)";
  }
}

}  // namespace

InMemoryPointsCheck CheckPointsForImage(const SparsePoints& sparse, ImageSize image,
                                        SparseReadReport::HintSyntax hints, bool own_frame, double min_m,
                                        double max_m) {
  SparseReadReport report;
  report.hints = hints;
  report.text = !own_frame;  // coordinates in a frame the caller names (a sparse depth map's are its own)
  report.frame = sparse.frame;
  report.kept = static_cast<long long>(sparse.size());
  for (const SparsePoint& p : sparse.points) NoteCoordinates(p, &report);
  SparseRejections rejections;  // outside_frame counted as the file readers count it
  CleanSparsePoints(sparse, &rejections);
  InMemoryPointsCheck c;
  c.fit = FitFrameToImage(sparse.frame, image, &c.fit_message, own_frame ? "map" : "frame");
  if (std::string w = SparseFrameWarning(report, rejections, image); !w.empty()) c.warnings.push_back(std::move(w));
  // The file readers print what they dropped; points in memory had no such line.
  if (!own_frame && rejections.non_positive > 0 &&
      static_cast<double>(rejections.non_positive) >= kDroppedShareWarned * static_cast<double>(sparse.size())) {
    c.warnings.push_back(StrCat(rejections.non_positive, " of ", sparse.size(), " points have a depth <= 0 and are "
                                "dropped (a depth is metres in front of the camera)"));
  }
  if (c.fit == FrameFit::kStretched) c.warnings.push_back(c.fit_message);
  const SparseRangeCheck depths = CheckSparseDepthRange(sparse, report, min_m, max_m);
  if (!depths.message.empty()) c.warnings.push_back(depths.message);
  return c;
}

SparseRangeCheck CheckSparseDepthRange(const SparsePoints& points, const SparseReadReport& report, double min_m,
                                       double max_m) {
  SparseRangeCheck c;
  std::vector<float> depths;
  depths.reserve(points.size());
  for (const SparsePoint& p : points.points) {
    depths.push_back(p.depth_m);
    if (p.depth_m <= min_m) {
      ++c.below;
    } else if (p.depth_m >= max_m) {
      ++c.above;
    } else {
      ++c.inside;
    }
  }
  c.points = static_cast<long long>(depths.size());
  if (c.points == 0 || 2 * c.inside > c.points) return c;
  std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
  const double median_m = depths[depths.size() / 2];
  const std::string median = "median " + Number(median_m) + " m";
  const std::string range = "(" + Number(min_m) + ", " + Number(max_m) + ") m";
  const std::string above = "at or above " + Number(max_m) + " m", below = "at or below " + Number(min_m) + " m";
  if (c.above == c.points) {
    c.message = StrCat("all ", c.points, " depths are ", above, " (", median, "): ",
                       UnitHint(report, true, median_m, min_m, max_m));
  } else if (c.below == c.points) {
    c.message = StrCat("all ", c.points, " depths are ", below, " (", median, "): ",
                       UnitHint(report, false, median_m, min_m, max_m));
  } else if (c.inside == 0) {
    c.message = StrCat("none of the ", c.points, " depths is inside ", range, " (", c.above, " ", above, ", ",
                       c.below, " ", below, "; ", median, ")");
  } else if (c.below == 0 || c.above == 0) {
    const bool high = c.above > 0;
    c.message = StrCat(high ? c.above : c.below, " of ", c.points, " depths are ", high ? above : below, " (",
                       median, "): ", UnitHint(report, high, median_m, min_m, max_m), "; only the ", c.inside,
                       " inside ", range, " are used");
  } else {
    c.message = StrCat(c.above, " of ", c.points, " depths are ", above, " and ", c.below, " ", below, " (", median,
                       "); only the ", c.inside, " inside ", range, " are used");
  }
  return c;
}

void CheckSparseTextPath(const std::string& path) {
  SPADE_CHECK(!IsSparseDepthImagePath(path), path, ": sparse points are written as text (row,column,depth): give "
              "a .csv name (a '", FileExtension(path), "' file is read back as a sparse depth image)");
}

void WriteSparsePointsCsv(const std::string& path, const SparsePoints& points) {
  CheckSparseTextPath(path);
  std::string out = "row,column,depth\n";
  char buffer[96];
  for (const auto& p : points.points) {
    std::snprintf(buffer, sizeof(buffer), "%.9g,%.9g,%.9g\n", p.v, p.u, p.depth_m);
    out += buffer;
  }
  WriteBytesAtomically(path, out);
}

}  // namespace spade
