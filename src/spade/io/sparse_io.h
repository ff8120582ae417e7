// Sparse metric depth point files.
//
// Text formats (.csv, .txt, .tsv, .dat, or any other extension not listed below):
//   CSV with a header naming the columns, e.g. "row,column,depth" (FLSea, SPADE authors); accepted names:
//   row = "row" | "v" | "y", column = "column" | "col" | "u" | "x", depth = "depth" | "depth_m" | "z" | "d"
//   (case-insensitive, any order, extra columns ignored). Values are floats (sub-pixel), spaces around fields
//   and CRLF line ends are fine.
//   Whitespace-separated text with the same header ("row column depth", TartanAir) or without a header, in
//   which case the columns are row, column, depth in that order.
//   Blank lines and lines starting with '#' are skipped.
// Depth images (.png, .tif, .tiff, .npy, .pfm, .exr, any format ReadDepth takes): every valid pixel (r, c) is a
// point at its centre (u = c + 0.5, v = r + 0.5) in the image's own frame; 0 = empty.
// Coordinates use core's corner-origin pixel frame (sparse_points.h): u = column, v = row, in pixels of `frame`.
#pragma once

#include <string>

#include "spade/core/sparse_points.h"
#include "spade/io/depth_io.h"

namespace spade {

struct SparseReadOptions {
  DepthReadOptions image;  // unit convention for sparse depth images (16-bit PNGs need mm or kitti)
  float depth_scale = 1.0f;  // multiplies depths read from text files (e.g. 0.001 for millimetres)

  // Throws naming the bad field.
  void Check() const;
};

// What ReadSparsePoints saw, beyond core's rejection counts.
struct SparseReadReport {
  std::string format;        // "csv with header", "whitespace text without header", "depth image (float32 TIFF)"
  long long rows = 0;        // data lines (text) or non-empty pixels (image) before cleaning
  long long unparsable = 0;  // text lines that are not three numbers (counted, dropped)
  long long kept = 0;        // points returned
};

// Reads sparse points; bad rows (NaN/inf, depth <= 0, outside the frame, exact duplicates) are dropped with
// CleanSparsePoints and counted in *rejections; unparsable text lines are counted in report->unparsable.
// `frame`: the pixel frame text coordinates refer to (FLSea CSVs: 240x320); required for text files, ignored
// for depth images (their frame is their own size). Throws spade::Error naming the file when it is missing,
// empty, binary, has a header without row/column/depth columns, or yields no valid point.
SparsePoints ReadSparsePoints(const std::string& path, ImageSize frame, const SparseReadOptions& options = {},
                              SparseRejections* rejections = nullptr, SparseReadReport* report = nullptr);

// Writes "row,column,depth" (row = v, column = u, depth in metres; 9 significant digits, exact for float)
// atomically.
void WriteSparsePointsCsv(const std::string& path, const SparsePoints& points);

}  // namespace spade
