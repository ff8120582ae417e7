// Sparse metric depth point files.
//
// Text formats (.csv, .txt, .tsv, .dat, or any other extension not listed below):
//   CSV with a header naming the columns, e.g. "row,column,depth" (FLSea, SPADE authors); accepted names:
//   row = "row" | "v" | "y", column = "column" | "col" | "u" | "x", depth = "depth" | "depth_m" | "z" | "d"
//   (case-insensitive, any order, extra columns ignored). Where a header has several names of one role, the
//   earlier rank wins (ranks: row; v; y — column, col; u; x — depth, depth_m; z; d), so u,v,depth,x,y,z reads u,
//   v, depth and u,v,d,x,y,z reads z (d is often disparity there); two of one rank (depth and depth_m) are refused.
//   Values are floats (sub-pixel), spaces around fields
//   and CRLF line ends are fine.
//   Whitespace-separated text with the same header ("row column depth", TartanAir) or without a header, in
//   which case the columns are row, column, depth in that order.
//   A UTF-8 byte-order mark (Excel's "CSV UTF-8") is skipped; '#' starts a comment, on a line of its own or
//   after the fields ("120.5,200.25,3.1  # from the DVL"); blank lines are skipped.
// Depth images (.png, .tif, .tiff, .npy, .pfm, .exr, any format ReadDepth takes): every valid pixel (r, c) is a
// point at its centre (u = c + 0.5, v = r + 0.5) in the image's own frame; 0 = empty.
// Coordinates use core's corner-origin pixel frame (sparse_points.h): u = column, v = row, in pixels of `frame`.
#pragma once

#include <string>
#include <vector>

#include "spade/core/sparse_points.h"
#include "spade/io/depth_io.h"

namespace spade {

struct SparseReadOptions {
  // Unit convention (the command line's --sparse-encoding). Sparse depth images: as ReadDepth (16-bit files need
  // mm, kitti or m16; float files hold metres and take auto or m). Text files: auto, m and m16 read metres, mm
  // millimetres, kitti metres x 256.
  DepthReadOptions image;
  float depth_scale = 1.0f;  // multiplies depths read from text files (after the encoding)
  // The RGB image's size, when the caller knows it: the error for text points that all fall outside `frame`
  // then suggests it (SuggestSparseFrame) before the usual camera frames.
  ImageSize image_size;

  // Throws naming the bad field.
  void Check() const;
};

// What ReadSparsePoints saw, beyond core's rejection counts.
struct SparseReadReport {
  std::string format;        // "csv with header", "whitespace text without header", "depth image (float32 TIFF)"
  long long rows = 0;        // data lines (text) or non-empty pixels (image) before cleaning
  long long unparsable = 0;  // text lines that are not three numbers (counted, dropped)
  long long kept = 0;        // points returned
  // Kept points at exactly the same (u, v) as an earlier kept point but with another depth (exact duplicates are
  // dropped): kept, and rasterising lets the last one win, so the summary says how many.
  long long conflicting_depths = 0;
  bool text = false;         // a text file: coordinates in the caller's frame (false: a depth image's own frame)
  ImageSize frame;           // the frame the coordinates were checked against
  DepthEncoding encoding = DepthEncoding::kAuto;  // the unit convention the depths were read with
  // Text files: the rows with finite coordinates (inside the frame or not), their count and the largest row (v)
  // and column (u), pixels; -1 when there is none (and for depth images).
  long long finite_coordinates = 0;
  float max_v = -1, max_u = -1;
  float min_v = 0, min_u = 0;  // the smallest row and column seen (0 when none is negative)
  long long negative_coordinates = 0;  // rows with a negative row or column
  // How the warnings below name the fix: command-line options (--sparse-frame 240x320), the Python module's
  // arguments (frame=(240, 320)), for points given as an array there, or the C++ API's fields
  // (SparsePoints.frame = {240, 320}).
  enum class HintSyntax { kCommandLine, kPython, kCpp };
  HintSyntax hints = HintSyntax::kCommandLine;
};

// "458 rows read, 398 kept (60 dropped: 60 duplicates)"; for a depth image "... non-empty pixels read ...".
// With conflicting depths it goes on "; 12 share their coordinates with an earlier point of another depth (the
// last one is used)".
std::string SparseReadSummary(const SparseReadReport& report, const SparseRejections& rejections);

// Whether ReadSparsePoints reads `path` as a sparse depth image (by extension) rather than as text.
bool IsSparseDepthImagePath(const std::string& path);

// The frame sparse coordinates with largest row max_v and column max_u most likely refer to: the smallest (by
// area) of `image` (when not empty) and the usual camera frames (120x160, 240x320, 480x640, 600x800, 720x1280,
// 768x1024, 960x1280, 1080x1920, 1200x1600, 1536x2048) that holds them and, when `within` is not empty, lies
// within it and differs from it; else their extent rounded up to a multiple of 16.
ImageSize SuggestSparseFrame(float max_v, float max_u, ImageSize image = {}, ImageSize within = {});

// A warning, or "", when text coordinates do not look like pixels of report.frame: most points fall outside it;
// 5 % or more do (with a hint when row and column look swapped); or (with at least 20 points) all lie inside its
// top-left 70 % x 70 %, as FLSea's 240x320 CSVs read against their 608x968 images, or against a 1.5x resize.
// Names the frame that would fit (SuggestSparseFrame; `image` is the RGB image's size). Depth images never warn:
// their points are in their own frame.
std::string SparseFrameWarning(const SparseReadReport& report, const SparseRejections& rejections,
                               ImageSize image = {});

// The checks the readers apply to a file, for points handed over in memory (DepthEstimator, the Python module):
// `fit` / `fit_message` compare sparse.frame with the image (FitFrameToImage; the caller refuses kTransposed and
// kIncompatible in its own words), `warnings` holds SparseFrameWarning's message (coordinates that do not look
// like pixels of sparse.frame; not for points of a sparse depth map, `own_frame`), 5 % or more of the points with
// a depth <= 0 (dropped), a stretched frame's, and
// CheckSparseDepthRange's (depths against min_m < d < max_m, metres), in that order. Hints in `hints` syntax.
struct InMemoryPointsCheck {
  FrameFit fit = FrameFit::kFits;
  std::string fit_message;
  std::vector<std::string> warnings;
};
InMemoryPointsCheck CheckPointsForImage(const SparsePoints& sparse, ImageSize image,
                                        SparseReadReport::HintSyntax hints, bool own_frame, double min_m,
                                        double max_m);

// The read points against the valid depth range (min_m < d < max_m, metres: the alignment's range).
struct SparseRangeCheck {
  long long points = 0, inside = 0, below = 0, above = 0;  // below: d <= min_m, above: d >= max_m
  // "" when most points are inside; otherwise what was seen and the likely unit mistake, e.g. "all 458 depths
  // are at or above 12 m (median 3520 m): millimetres? give metres or --sparse-encoding mm".
  std::string message;
  bool NoneInside() const { return points > 0 && inside == 0; }
};
SparseRangeCheck CheckSparseDepthRange(const SparsePoints& points, const SparseReadReport& report, double min_m,
                                       double max_m);

// Reads sparse points; bad rows (NaN/inf, depth <= 0, outside the frame, exact duplicates) are dropped with
// CleanSparsePoints and counted in *rejections; unparsable text lines are counted in report->unparsable.
// `frame`: the pixel frame text coordinates refer to (FLSea CSVs: 240x320); required for text files, ignored
// for depth images (their frame is their own size). Throws spade::Error naming the file when it is missing,
// empty, binary, has a header without row/column/depth columns, or yields no valid point.
SparsePoints ReadSparsePoints(const std::string& path, ImageSize frame, const SparseReadOptions& options = {},
                              SparseRejections* rejections = nullptr, SparseReadReport* report = nullptr);

// Throws naming `path` when its extension is one ReadSparsePoints reads as a sparse depth image (.png, .npy,
// ...): text points written there could not be read back. Lets commands refuse such an --out before any work.
void CheckSparseTextPath(const std::string& path);

// Writes "row,column,depth" (row = v, column = u, depth in metres; 9 significant digits, exact for float)
// atomically. Throws for a path CheckSparseTextPath refuses.
void WriteSparsePointsCsv(const std::string& path, const SparsePoints& points);

}  // namespace spade
