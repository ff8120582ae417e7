#include "spade/io/image_pairs.h"

#include <algorithm>
#include <filesystem>
#include <map>

#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {

bool IsImageFileName(const std::string& path) {
  const std::string e = FileExtension(path);
  return std::find(kImageFileExtensions.begin(), kImageFileExtensions.end(), e) != kImageFileExtensions.end();
}

std::string ImageFileExtensionsText() {
  std::string text;
  for (const char* e : kImageFileExtensions) text += (text.empty() ? "" : ", ") + std::string(e);
  return text;
}

std::vector<ImagePair> ListStereoPairs(const std::string& left_dir, const std::string& right_dir,
                                       std::vector<std::string>* unpaired) {
  SPADE_CHECK(IsDirectory(left_dir), left_dir, ": not a folder");
  SPADE_CHECK(IsDirectory(right_dir), right_dir, ": not a folder");
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(left_dir))
    if (e.is_regular_file() && IsImageFileName(e.path().filename().string()))
      names.push_back(e.path().filename().string());
  SPADE_CHECK(!names.empty(), left_dir, ": no images (", ImageFileExtensionsText(), ")");
  std::sort(names.begin(), names.end());  // directory order is unspecified

  std::vector<ImagePair> pairs;
  for (const std::string& name : names) {
    ImagePair p{name, left_dir + "/" + name, right_dir + "/" + name};
    if (FileExists(p.right_path)) {
      pairs.push_back(std::move(p));
    } else {
      SPADE_CHECK(unpaired != nullptr, p.left_path, ": no right image of the same name (", p.right_path,
                  " does not exist)");
      unpaired->push_back(name);
    }
  }
  SPADE_CHECK(!pairs.empty(), left_dir, ": no image with a same-named pair in ", right_dir);
  return pairs;
}

void CheckDistinctOutputNames(const std::vector<ImagePair>& pairs, const std::string& left_dir,
                              const std::string& output_suffix) {
  std::map<std::string, std::string> by_output;
  for (const ImagePair& p : pairs) {
    const std::string output = std::filesystem::path(p.name).stem().string() + output_suffix;
    const auto [it, fresh] = by_output.emplace(output, p.name);
    SPADE_CHECK(fresh, left_dir, ": ", it->second, " and ", p.name, " would both write ", output,
                ": rename one (outputs are named by the file name without its extension)");
  }
}

}  // namespace spade
