#include "spade/io/frame_list.h"

#include <filesystem>
#include <sstream>

#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {

std::vector<FrameEntry> ReadFrameList(const std::string& path, const std::string& root) {
  const std::string text = ReadFileToString(path);
  const std::filesystem::path base =
      root.empty() ? std::filesystem::path(path).parent_path() : std::filesystem::path(root);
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
    const auto fields = SplitWhitespace(trimmed);
    SPADE_CHECK(fields.size() <= 3, path, ": line ", number, ": expected 'rgb [gt [sparse]]', got ", fields.size(),
                " fields: ", trimmed);
    FrameEntry e;
    e.rgb = resolve(fields[0]);
    e.id = std::filesystem::path(fields[0]).stem().string();
    if (fields.size() > 1) e.gt = resolve(fields[1]);
    if (fields.size() > 2) e.sparse = resolve(fields[2]);
    entries.push_back(std::move(e));
  }
  SPADE_CHECK(!entries.empty(), path, ": frame list has no frames");
  return entries;
}

}  // namespace spade
