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
  int line = 0;        // line number in the list file (1-based)
};

// Throws spade::Error naming the list file and the line number for a line with more than three fields, and
// naming the file when it cannot be read or lists no frame. Does not check that the listed files exist
// (FindMissingListFiles does).
std::vector<FrameEntry> ReadFrameList(const std::string& path, const std::string& root = "");

// The folder relative list paths are resolved against: `root` when given, else the list file's folder ("" =
// the working directory).
std::string FrameListBase(const std::string& list_path, const std::string& root = "");
// That folder for messages: "the list's folder '/x' (--root changes it)" or "--root '/r'".
std::string DescribeFrameListBase(const std::string& list_path, const std::string& root = "");

// Frames of a list whose files cannot be used: a listed file that does not exist (or is a folder), or a field
// the command needs that the line leaves out.
struct MissingListFiles {
  long long frames = 0;  // frames with a problem
  long long listed = 0;  // frames checked
  // "" when frames == 0, else once for the whole list: "<list>: 15 of 15 frames name files that do not exist
  // (first: line 1, rgb /x/rgb/a.tiff); relative paths are resolved against the list's folder '/x' (--root
  // changes it)".
  std::string message;
  bool All() const { return listed > 0 && frames == listed; }
};
// How a command uses a field of the list's lines.
enum class ListField {
  kUnused,    // not checked (e.g. the gt of `spade infer`, often a placeholder)
  kOptional,  // checked when the line has it
  kRequired,  // a line without it is a problem too
};
// Checks the rgb path of every entry and the gt and sparse paths as `gt` / `sparse` say. `list_path` and `root`
// as given to ReadFrameList (named in the message).
MissingListFiles FindMissingListFiles(const std::vector<FrameEntry>& entries, const std::string& list_path,
                                      const std::string& root, ListField gt, ListField sparse);

}  // namespace spade
