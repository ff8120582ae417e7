// Stereo pairs from two folders: every image file in the left folder, paired with the file of the same name in
// the right folder (the layout `spade stereo --left-dir` and `spade stream` read).
//
//   left/0001.png  right/0001.png   -> {"0001.png", "left/0001.png", "right/0001.png"}
//
// Image files are regular files (symbolic links followed) whose lower-case extension is one of
// kImageFileExtensions; anything else in the left folder is ignored. Nothing is decoded here.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace spade {

// The extensions of colour image files in a folder, with the dot. PGM / PPM are what builds without OpenCV's
// image codecs read (io/pnm.h).
inline constexpr std::array<const char*, 9> kImageFileExtensions = {".png", ".jpg", ".jpeg", ".tif", ".tiff",
                                                                     ".bmp", ".ppm", ".pgm", ".pnm"};
// ".png, .jpg, ..., .pnm", for messages.
std::string ImageFileExtensionsText();

struct ImagePair {
  std::string name;        // file name, the same in both folders ("0001.png")
  std::string left_path;   // left_dir + "/" + name
  std::string right_path;  // right_dir + "/" + name
};

// True for kImageFileExtensions (by name only; the file is not opened).
bool IsImageFileName(const std::string& path);

// The pairs, sorted by file name (byte order). A left image whose right partner does not exist is an error
// naming both paths, unless `unpaired` is given: then its name is appended there (sorted too) and it is left out.
// Throws spade::Error naming the folder when either folder is missing or not a folder, when the left folder
// holds no image, and when no left image has a partner.
std::vector<ImagePair> ListStereoPairs(const std::string& left_dir, const std::string& right_dir,
                                       std::vector<std::string>* unpaired = nullptr);

// Outputs named <file name without its extension><output_suffix> ("a.png" → "a.csv"): throws spade::Error naming
// left_dir and both files when two pairs would write one output (a.png and a.jpg would overwrite each other's).
void CheckDistinctOutputNames(const std::vector<ImagePair>& pairs, const std::string& left_dir,
                              const std::string& output_suffix);

}  // namespace spade
