#include "spade/io/frame_list.h"

#include <filesystem>
#include <sstream>

#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {

std::string FrameListBase(const std::string& list_path, const std::string& root) {
  return root.empty() ? std::filesystem::path(list_path).parent_path().string() : root;
}

std::string DescribeFrameListBase(const std::string& list_path, const std::string& root) {
  if (!root.empty()) return StrCat("--root '", root, "'");
  const std::string base = FrameListBase(list_path, root);
  return StrCat("the list's folder '", base.empty() ? "." : base, "' (--root changes it)");
}

std::vector<FrameEntry> ReadFrameList(const std::string& path, const std::string& root) {
  const std::string text = ReadFileToString(path);
  const std::filesystem::path base(FrameListBase(path, root));
  const auto resolve = [&](const std::string& p) -> std::string {
    const std::filesystem::path q(p);
    return q.is_absolute() || base.empty() ? q.string() : (base / q).string();
  };
  std::vector<FrameEntry> entries;
  std::istringstream lines(text);
  std::string line;
  int number = 0;
  while (std::getline(lines, line)) {
    ++number;
    SPADE_CHECK(line.find('\0') == std::string::npos, path, ": line ", number, ": binary data, not a frame list");
    const std::string trimmed = Trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    auto fields = SplitWhitespace(trimmed);
    // An end-of-line comment: a field that starts with '#' ends the line (a '#' inside a path is kept).
    for (size_t i = 0; i < fields.size(); ++i) {
      if (fields[i][0] == '#') {
        fields.resize(i);
        break;
      }
    }
    SPADE_CHECK(fields.size() <= 3, path, ": line ", number, ": expected 'rgb [gt [sparse]]', got ", fields.size(),
                " fields: ", trimmed);
    FrameEntry e;
    e.line = number;
    e.rgb = resolve(fields[0]);
    e.id = std::filesystem::path(fields[0]).stem().string();
    if (fields.size() > 1) e.gt = resolve(fields[1]);
    if (fields.size() > 2) e.sparse = resolve(fields[2]);
    entries.push_back(std::move(e));
  }
  SPADE_CHECK(!entries.empty(), path, ": frame list has no frames");
  return entries;
}

MissingListFiles FindMissingListFiles(const std::vector<FrameEntry>& entries, const std::string& list_path,
                                      const std::string& root, ListField gt, ListField sparse) {
  MissingListFiles m;
  m.listed = static_cast<long long>(entries.size());
  std::string first;
  bool first_missing_file = false;  // the first problem is a file that does not exist (not an absent field)
  for (const FrameEntry& e : entries) {
    std::string problem;
    bool missing_file = false;
    const auto check = [&](const std::string& what, const std::string& path, ListField use) {
      if (!problem.empty() || use == ListField::kUnused) return;
      if (path.empty()) {
        if (use == ListField::kRequired) problem = StrCat("line ", e.line, " lists no ", what, " file");
        return;
      }
      std::error_code ec;
      if (!std::filesystem::is_regular_file(path, ec)) {
        problem = StrCat("line ", e.line, ", ", what, " ", path,
                         std::filesystem::is_directory(path, ec) ? " is a folder" : "");
        missing_file = true;
      }
    };
    check("rgb", e.rgb, ListField::kRequired);
    check("gt", e.gt, gt);
    check("sparse", e.sparse, sparse);
    if (problem.empty()) continue;
    if (m.frames++ == 0) {
      first = problem;
      first_missing_file = missing_file;
    }
  }
  if (m.frames == 0) return m;
  m.message = StrCat(list_path, ": ", m.frames, " of ", m.listed, " frames ",
                     first_missing_file ? "name files that do not exist" : "cannot be used", " (first: ", first,
                     "); relative paths are resolved against ", DescribeFrameListBase(list_path, root));
  return m;
}

}  // namespace spade
