#include "spade/io/sparse_io.h"

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace {

bool IsDepthImageExtension(const std::string& ext) {
  return ext == ".png" || ext == ".tif" || ext == ".tiff" || ext == ".npy" || ext == ".pfm" || ext == ".exr";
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

SparsePoints ReadSparseImage(const std::string& path, const SparseReadOptions& options,
                             SparseRejections* rejections, SparseReadReport* report) {
  DepthReadReport depth_report;
  const DepthMap depth = ReadDepth(path, options.image, &depth_report);
  SparsePoints points;
  points.frame = depth.size;
  for (int r = 0; r < depth.size.height; ++r)
    for (int c = 0; c < depth.size.width; ++c)
      if (depth.IsValid(r, c)) points.points.push_back({c + 0.5f, r + 0.5f, depth.at(r, c)});
  SparseRejections local;
  local.non_finite = depth_report.non_finite;
  local.non_positive = depth_report.negative;
  if (rejections != nullptr) *rejections = local;
  if (report != nullptr) {
    report->format = "depth image (" + depth_report.format + ")";
    report->rows = depth_report.valid + depth_report.non_finite + depth_report.negative;
    report->unparsable = 0;
    report->kept = static_cast<long long>(points.size());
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
  const std::string text = ReadFileToString(path);
  SPADE_CHECK(!text.empty(), path, ": empty file, no sparse points");
  SPADE_CHECK(text.find('\0') == std::string::npos, path,
              ": binary file, not a text point list (sparse depth images need a .png/.tif/.npy/.pfm/.exr name)");

  SparsePoints raw;
  raw.frame = frame;
  SparseReadReport local;
  bool first = true, comma = false, header = false;
  size_t row_col = 0, col_col = 1, depth_col = 2, needed = 3;
  std::istringstream lines(text);
  std::string line;
  long long line_number = 0;
  while (std::getline(lines, line)) {
    ++line_number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string trimmed = Trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    if (first) {
      first = false;
      comma = trimmed.find(',') != std::string::npos;
      const auto fields = SplitFields(trimmed, comma);
      float probe;
      if (!fields.empty() && !ParseField(fields[0], &probe)) {
        header = true;
        size_t found[3] = {SIZE_MAX, SIZE_MAX, SIZE_MAX};
        for (size_t i = 0; i < fields.size(); ++i) {
          const std::string name = ToLower(Trim(fields[i]));
          if (name == "row" || name == "v" || name == "y") found[0] = i;
          else if (name == "column" || name == "col" || name == "u" || name == "x") found[1] = i;
          else if (name == "depth" || name == "depth_m" || name == "z" || name == "d") found[2] = i;
        }
        SPADE_CHECK(found[0] != SIZE_MAX && found[1] != SIZE_MAX && found[2] != SIZE_MAX, path, ": line ",
                    line_number, ": header '", trimmed,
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
    p.depth_m *= options.depth_scale;
    raw.points.push_back(p);
  }
  local.format = std::string(comma ? "csv" : "whitespace text") + (header ? " with header" : " without header");

  SparseRejections rejected;
  SparsePoints points = CleanSparsePoints(raw, &rejected);
  local.kept = static_cast<long long>(points.size());
  if (rejections != nullptr) *rejections = rejected;
  if (report != nullptr) *report = local;
  SPADE_CHECK(!points.points.empty(), path, ": no valid sparse point (", local.rows, " data rows, ", local.unparsable,
              " unparsable; ", rejected.Summary(frame), ")");
  return points;
}

void WriteSparsePointsCsv(const std::string& path, const SparsePoints& points) {
  std::string out = "row,column,depth\n";
  char buffer[96];
  for (const auto& p : points.points) {
    std::snprintf(buffer, sizeof(buffer), "%.9g,%.9g,%.9g\n", p.v, p.u, p.depth_m);
    out += buffer;
  }
  WriteBytesAtomically(path, out);
}

}  // namespace spade
