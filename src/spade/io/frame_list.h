// Frame lists: one frame a line, "rgb gt sparse" (the FLSea / SPADE authors' format).
//
//   # comment
//   rgb/16233044541765633.tiff gt_depth/16233044541765633_SeaErra_abs_depth.tif sparse_csv/16233044541765633_features.csv
//
// Fields are separated by spaces or tabs; blank lines and lines starting with '#' are skipped. Relative paths
// are resolved against `root` when given, else against the list file's folder; absolute paths are kept.
// A line may hold only "rgb" or "rgb gt"; the missing fields are empty.
#pragma once

#include <string>
#include <vector>

namespace spade {

struct FrameEntry {
  std::string id;      // the RGB file name without folder and extension ("16233044541765633")
  std::string rgb;     // resolved paths
  std::string gt;      // "" when absent
  std::string sparse;  // "" when absent
};

// Throws spade::Error naming the list file and the line number for a line with more than three fields, and
// naming the file when it cannot be read or lists no frame. Does not check that the listed files exist.
std::vector<FrameEntry> ReadFrameList(const std::string& path, const std::string& root = "");

}  // namespace spade
