// OpenCV FileStorage XML calibration files (YAML goes through yaml-cpp in intrinsics_io.cc).
#include <opencv2/core.hpp>

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "spade/io/intrinsics_io.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade::internal {

std::map<std::string, CalibrationField> ReadCalibrationFieldsXml(const std::string& path) {
  SPADE_CHECK(!Trim(ReadFileToString(path)).empty(), path, ": empty file, no calibration");
  cv::FileStorage fs;
  try {
    fs.open(path, cv::FileStorage::READ | cv::FileStorage::FORMAT_XML);
  } catch (const cv::Exception& e) {
    SPADE_THROW(path, ": malformed XML (", e.what(), ")");
  }
  SPADE_CHECK(fs.isOpened(), path, ": cannot parse as OpenCV FileStorage XML");
  std::map<std::string, CalibrationField> fields;
  const cv::FileNode root = fs.root();
  for (cv::FileNodeIterator it = root.begin(); it != root.end(); ++it) {
    const cv::FileNode node = *it;
    CalibrationField f;
    try {
      if (node.isInt() || node.isReal()) {
        f.values = {static_cast<double>(node)};
        f.rows = f.cols = 1;
        f.scalar = true;
      } else if (node.isSeq()) {
        bool numbers = true, nested = false;
        for (cv::FileNodeIterator c = node.begin(); c != node.end() && numbers; ++c) {
          const cv::FileNode item = *c;
          if (item.isSeq()) {
            nested = true;
            for (cv::FileNodeIterator v = item.begin(); v != item.end() && numbers; ++v) {
              numbers = (*v).isInt() || (*v).isReal();
              if (numbers) f.values.push_back(static_cast<double>(*v));
            }
          } else {
            numbers = item.isInt() || item.isReal();
            if (numbers) f.values.push_back(static_cast<double>(item));
          }
        }
        if (!numbers) continue;  // not a calibration field
        f.rows = static_cast<int>(nested ? node.size() : f.values.size());
        f.cols = f.rows > 0 ? static_cast<int>(f.values.size()) / f.rows : 0;
        SPADE_CHECK(static_cast<size_t>(f.rows) * f.cols == f.values.size(), path, ": field '", node.name(),
                    "': rows of unequal length");
      } else if (node.isMap() && !node["data"].empty()) {
        cv::Mat m;
        node >> m;
        if (m.empty()) continue;
        cv::Mat d;
        m.reshape(1).convertTo(d, CV_64F);
        f.rows = d.rows;
        f.cols = d.cols;
        f.values.assign(d.ptr<double>(), d.ptr<double>() + d.total());
      } else {
        continue;
      }
    } catch (const cv::Exception& e) {
      SPADE_THROW(path, ": field '", node.name(), "' is malformed (", e.what(), ")");
    }
    fields[node.name()] = std::move(f);
  }
  return fields;
}

}  // namespace spade::internal
