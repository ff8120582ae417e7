#include "spade/io/intrinsics_io.h"
#include "spade/config.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <utility>
#include <vector>

#include "spade/util/atomic_file.h"
#include "spade/util/check.h"
#include "spade/util/string_util.h"

namespace spade {
namespace internal {
// intrinsics_io_opencv.cc (or the stub below without OpenCV).
std::map<std::string, CalibrationField> ReadCalibrationFieldsXml(const std::string& path);
}  // namespace internal

namespace {

// Fills fx, fy, cx, cy from a row-major 3x3 K after checking its pinhole form.
void SetFromMatrix(const std::vector<double>& k, const std::string& where, Intrinsics* out) {
  SPADE_CHECK(k.size() == 9, where, ": camera matrix needs 9 values, got ", k.size());
  for (double v : k) SPADE_CHECK(std::isfinite(v), where, ": camera matrix has a non-finite value");
  SPADE_CHECK(k[1] == 0, where, ": camera matrix skew K[0][1] = ", k[1], " is not supported (must be 0)");
  SPADE_CHECK(k[3] == 0 && k[6] == 0 && k[7] == 0 && k[8] == 1, where,
              ": camera matrix must be [fx 0 cx; 0 fy cy; 0 0 1]");
  out->fx = k[0];
  out->cx = k[2];
  out->fy = k[4];
  out->cy = k[5];
}

// An image side read as a number: an integer >= 0 (0 = unknown) that fits an int (the cast of a larger double
// is undefined and printed -2147483648), else an error naming where it came from.
int ImageSide(double value, const std::string& where) {
  SPADE_CHECK(std::isfinite(value) && value == std::floor(value) && value >= 0 &&
                  value <= static_cast<double>(std::numeric_limits<int>::max()),
              where, " ", value, " must be a whole number of pixels, at most ", std::numeric_limits<int>::max());
  return static_cast<int>(value);
}

// Validates the assembled intrinsics, naming the file.
Intrinsics Finish(const std::string& path, Intrinsics k) {
  try {
    k.Check();
  } catch (const Error& e) {
    SPADE_THROW(path, ": ", e.what());
  }
  SPADE_CHECK(k.size.height >= 0 && k.size.width >= 0 && (k.size.height > 0) == (k.size.width > 0), path,
              ": image size ", k.size.width, "x", k.size.height, " (width x height) is invalid");
  return k;
}

std::vector<double> YamlNumbers(const YAML::Node& node, const std::string& where) {
  std::vector<double> values;
  const YAML::Node list = node.IsMap() ? node["data"] : node;
  SPADE_CHECK(list && list.IsSequence(), where, " must be a list of numbers or a map with 'data'");
  for (const auto& item : list) {
    if (item.IsSequence()) {  // nested 3x3
      for (const auto& v : item) values.push_back(v.as<double>());
    } else {
      values.push_back(item.as<double>());
    }
  }
  if (node.IsMap() && node["rows"] && node["cols"]) {
    const long long n = node["rows"].as<long long>() * node["cols"].as<long long>();
    SPADE_CHECK(n == static_cast<long long>(values.size()), where, ": rows x cols = ", n, " but data has ",
                values.size(), " values");
  }
  return values;
}

// The first of `names` present in root; false when none is.
bool FirstKey(const YAML::Node& root, std::initializer_list<const char*> names, std::string* found,
              YAML::Node* value) {
  for (const char* n : names) {
    const YAML::Node v = root[n];
    if (v.IsDefined()) {
      *found = n;
      *value = v;
      return true;
    }
  }
  return false;
}

// The parsed file; `what` names the expected content in the empty-file message.
YAML::Node LoadYaml(const std::string& path, const char* what) {
  std::string text = ReadFileToString(path);
  SPADE_CHECK(!Trim(text).empty(), path, ": empty file, no ", what);
  // OpenCV writes "%YAML:1.0", which is not a valid YAML directive for yaml-cpp.
  if (StartsWith(text, "%YAML:")) text = text.substr(std::min(text.size(), text.find('\n')));
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    SPADE_THROW(path, ": malformed YAML (", e.what(), ")");
  }
  // yaml-cpp keeps both entries of a repeated key and a lookup takes the first: which one was meant is unknown.
  if (root.IsMap()) {
    std::set<std::string> names;
    for (const auto& kv : root) {
      if (!kv.first.IsScalar()) continue;
      const std::string name = kv.first.Scalar();
      SPADE_CHECK(names.insert(name).second, path, ": field '", AbbreviateMiddle(name, 200), "' is given twice");
    }
  }
  return root;
}

bool YamlNumber(const YAML::Node& node, double* value) {
  if (!node.IsScalar()) return false;
  try {
    *value = node.as<double>();
    return true;
  } catch (const YAML::Exception&) {
    return false;
  }
}

// Numbers of a flat or nested list; false (values unspecified) when an element is not a number.
bool YamlList(const YAML::Node& list, std::vector<double>* values, bool* nested) {
  *nested = false;
  double x = 0;
  for (const auto& item : list) {
    if (item.IsSequence()) {
      *nested = true;
      for (const auto& v : item) {
        if (!YamlNumber(v, &x)) return false;
        values->push_back(x);
      }
    } else {
      if (!YamlNumber(item, &x)) return false;
      values->push_back(x);
    }
  }
  return true;
}

std::map<std::string, CalibrationField> ReadYamlFields(const std::string& path) {
  const YAML::Node root = LoadYaml(path, "calibration");
  SPADE_CHECK(root.IsMap(), path, ": expected a YAML map of calibration fields");
  std::map<std::string, CalibrationField> fields;
  for (const auto& kv : root) {
    const std::string name = kv.first.as<std::string>();
    const YAML::Node& node = kv.second;
    const std::string where = path + ": field '" + name + "'";
    CalibrationField f;
    double x = 0;
    bool nested = false;
    if (YamlNumber(node, &x)) {
      f.values = {x};
      f.rows = f.cols = 1;
      f.scalar = true;
    } else if (node.IsSequence()) {
      if (!YamlList(node, &f.values, &nested)) continue;  // not numbers: not a calibration field
      f.rows = static_cast<int>(nested ? node.size() : f.values.size());
      f.cols = f.rows > 0 ? static_cast<int>(f.values.size()) / f.rows : 0;
      SPADE_CHECK(static_cast<size_t>(f.rows) * f.cols == f.values.size(), where, ": rows of unequal length");
    } else if (node.IsMap() && node["data"]) {
      try {
        f.values = YamlNumbers(node, where);
        f.rows = node["rows"] ? node["rows"].as<int>() : static_cast<int>(f.values.size());
        f.cols = node["cols"] ? node["cols"].as<int>() : 1;
      } catch (const YAML::Exception& e) {
        SPADE_THROW(where, " is not a matrix of numbers (", e.what(), ")");
      }
      SPADE_CHECK(static_cast<size_t>(f.rows) * f.cols == f.values.size(), where, ": ", f.rows, " x ", f.cols,
                  " does not match its ", f.values.size(), " values");
    } else {
      continue;
    }
    fields[name] = std::move(f);
  }
  return fields;
}

// OpenCV FileStorage intrinsics from the fields of an XML file.
Intrinsics IntrinsicsFromFields(const std::string& path, const std::map<std::string, CalibrationField>& fields) {
  auto find = [&](std::initializer_list<const char*> names, std::string* found) -> const CalibrationField* {
    for (const char* n : names) {
      auto it = fields.find(n);
      if (it != fields.end() && !it->second.values.empty()) {
        *found = n;
        return &it->second;
      }
    }
    return nullptr;
  };
  Intrinsics k;
  std::string field;
  const CalibrationField* matrix = find({"camera_matrix", "K"}, &field);
  SPADE_CHECK(matrix, path, ": no camera_matrix or K field");
  SetFromMatrix(matrix->values, path + ": field '" + field + "'", &k);
  if (const CalibrationField* d = find({"distortion_coefficients", "D"}, &field)) k.distortion = d->values;
  const CalibrationField* w = find({"image_width"}, &field);
  const CalibrationField* h = find({"image_height"}, &field);
  k.size = {h ? ImageSide(h->values[0], path + ": image_height") : 0,
            w ? ImageSide(w->values[0], path + ": image_width") : 0};
  return k;
}

Intrinsics ReadYaml(const std::string& path) {
  const YAML::Node root = LoadYaml(path, "intrinsics");
  SPADE_CHECK(root.IsMap(), path, ": expected a YAML map with camera_matrix / K or fx, fy, cx, cy");
  Intrinsics k;
  std::string field;
  try {
    YAML::Node matrix, dist, w, h;
    if (FirstKey(root, {"camera_matrix", "K", "k", "cameraMatrix", "intrinsics"}, &field, &matrix)) {
      SetFromMatrix(YamlNumbers(matrix, path + ": field '" + field + "'"), path + ": field '" + field + "'", &k);
    } else {
      for (const char* name : {"fx", "fy", "cx", "cy"})
        SPADE_CHECK(root[name].IsDefined(), path, ": no camera_matrix, K or ", name, " field");
      k.fx = root["fx"].as<double>();
      k.fy = root["fy"].as<double>();
      k.cx = root["cx"].as<double>();
      k.cy = root["cy"].as<double>();
    }
    if (FirstKey(root, {"distortion_coefficients", "D", "d", "dist_coeffs", "distortion"}, &field, &dist) &&
        !dist.IsNull())
      k.distortion = YamlNumbers(dist, path + ": field '" + field + "'");
    const bool has_w = FirstKey(root, {"image_width", "width"}, &field, &w);
    const bool has_h = FirstKey(root, {"image_height", "height"}, &field, &h);
    SPADE_CHECK(has_w == has_h, path, ": give both image width and height or neither");
    if (has_w) {
      field = "image_width";
      k.size.width = w.as<int>();
      field = "image_height";
      k.size.height = h.as<int>();
    }
  } catch (const YAML::Exception& e) {
    SPADE_THROW(path, ": field '", field, "' is not a number or list of numbers (", e.what(), ")");
  }
  return k;
}

// The left camera of a Middlebury calib.txt, with its image size.
Intrinsics FromMiddlebury(const std::string& path) {
  const MiddleburyCalibration m = ReadMiddleburyCalibration(path);
  Intrinsics k;
  SetFromMatrix(std::vector<double>(m.cam0.begin(), m.cam0.end()), path + ": `cam0`", &k);
  k.size = m.size;
  return k;
}

Intrinsics ReadText(const std::string& path) {
  const std::string text = ReadFileToString(path);
  SPADE_CHECK(!Trim(text).empty(), path, ": empty file, no intrinsics");
  if (IsMiddleburyCalibrationText(text)) return FromMiddlebury(path);
  std::istringstream lines(text);
  std::string line;
  std::vector<std::vector<double>> rows;
  int number = 0;
  while (std::getline(lines, line)) {
    ++number;
    std::string t = Trim(line);
    if (t.empty() || t[0] == '#') continue;
    for (char& c : t)
      if (c == ',' || c == ';' || c == '[' || c == ']') c = ' ';
    std::vector<double> row;
    for (const auto& field : SplitWhitespace(t)) {
      try {
        row.push_back(ParseDouble(field, "value"));
      } catch (const Error&) {
        SPADE_THROW(path, ": line ", number, ": '", field, "' is not a number (expected a 3x3 matrix)");
      }
    }
    if (!row.empty()) rows.push_back(row);
  }
  std::vector<double> values;
  size_t used = 0;
  Intrinsics k;
  // One line "fx fy cx cy" (optionally then "width height"); a 3x4 P or a 4x4 matrix also starts with 4 numbers.
  if (!rows.empty() && rows[0].size() == 4 && (rows.size() == 1 || (rows.size() == 2 && rows[1].size() == 2))) {
    const std::vector<double>& r = rows[0];
    SetFromMatrix({r[0], 0, r[2], 0, r[1], r[3], 0, 0, 1}, path, &k);
    used = 1;
  } else {
    while (used < rows.size() && values.size() < 9) values.insert(values.end(), rows[used].begin(), rows[used].end()), ++used;
    SetFromMatrix(values, path, &k);
  }
  if (used < rows.size()) {
    SPADE_CHECK(used + 1 == rows.size() && rows[used].size() == 2, path,
                ": after the camera matrix expected one line 'width height'");
    SPADE_CHECK(rows[used][0] == std::floor(rows[used][0]) && rows[used][1] == std::floor(rows[used][1]) &&
                    rows[used][0] > 0 && rows[used][1] > 0,
                path, ": width and height must be positive integers");
    k.size = {ImageSide(rows[used][1], path + ": height"), ImageSide(rows[used][0], path + ": width")};
  }
  return k;
}

}  // namespace

Intrinsics ReadIntrinsics(const std::string& path) {
  const std::string ext = FileExtension(path);
  if (ext == ".yaml" || ext == ".yml" || ext == ".json") return Finish(path, ReadYaml(path));
  if (ext == ".xml") return Finish(path, IntrinsicsFromFields(path, internal::ReadCalibrationFieldsXml(path)));
  return Finish(path, ReadText(path));
}

std::map<std::string, CalibrationField> ReadCalibrationFields(const std::string& path) {
  const std::string ext = FileExtension(path);
  if (ext == ".xml") return internal::ReadCalibrationFieldsXml(path);
  SPADE_CHECK(ext == ".yaml" || ext == ".yml" || ext == ".json", path,
              ": unknown calibration file format (expected .yaml, .yml, .json or .xml)");
  return ReadYamlFields(path);
}

bool IsMiddleburyCalibrationText(const std::string& text) {
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    const size_t eq = line.find('=');
    if (eq != std::string::npos && Trim(line.substr(0, eq)) == "cam0") return true;
  }
  return false;
}

MiddleburyCalibration ReadMiddleburyCalibration(const std::string& path) {
  const std::string text = ReadFileToString(path);
  SPADE_CHECK(!Trim(text).empty(), path, ": empty file, no Middlebury calibration");
  std::map<std::string, std::string> kv;
  std::istringstream lines(text);
  std::string line;
  while (std::getline(lines, line)) {
    const size_t eq = line.find('=');
    if (eq == std::string::npos) continue;
    const std::string key = Trim(line.substr(0, eq));
    // The last of two values won before: a pasted `baseline=200` under the real one made every depth 3.6 % off.
    SPADE_CHECK(kv.emplace(key, Trim(line.substr(eq + 1))).second, path, ": Middlebury calibration gives `", key,
                "` twice");
  }
  auto value = [&](const char* key) -> const std::string& {
    auto it = kv.find(key);
    SPADE_CHECK(it != kv.end(), path, ": Middlebury calibration without `", key, "`");
    return it->second;
  };
  auto number = [&](const char* key) { return ParseDouble(value(key), path + ": `" + key + "`"); };
  auto matrix = [&](const char* key) {
    std::string s = value(key);
    for (char& ch : s)
      if (ch == '[' || ch == ']' || ch == ';' || ch == ',') ch = ' ';
    std::vector<double> v;
    for (const std::string& field : SplitWhitespace(s)) v.push_back(ParseDouble(field, path + ": `" + key + "`"));
    SPADE_CHECK(v.size() == 9, path, ": `", key, "` must be a 3x3 matrix, got ", v.size(), " numbers");
    std::array<double, 9> out{};
    std::copy(v.begin(), v.end(), out.begin());
    return out;
  };
  auto pixels = [&](const char* key) {
    const double x = number(key);
    SPADE_CHECK(x >= 1 && x == std::floor(x) && x <= 1e9, path, ": `", key, "` must be a positive integer, got ",
                value(key));
    return static_cast<int>(x);
  };
  MiddleburyCalibration m;
  m.cam0 = matrix("cam0");
  m.cam1 = matrix("cam1");
  // A rectified pair's cameras: [f 0 cx; 0 f cy; 0 0 1] with one f and one cy (only f, cx, cy are read: a skew or
  // a second focal length would be dropped silently).
  for (const char* key : {"cam0", "cam1"}) {
    const std::array<double, 9>& k = key[3] == '0' ? m.cam0 : m.cam1;
    Intrinsics pinhole;
    SetFromMatrix(std::vector<double>(k.begin(), k.end()), StrCat(path, ": `", key, "`"), &pinhole);
    SPADE_CHECK(std::abs(pinhole.fx - pinhole.fy) <= 1e-6 * std::abs(pinhole.fx), path, ": `", key, "` has fx ",
                pinhole.fx, " and fy ", pinhole.fy, ": a rectified Middlebury camera has one focal length");
  }
  SPADE_CHECK(std::abs(m.cam0[0] - m.cam1[0]) <= 1e-6 * m.cam0[0] && std::abs(m.cam0[5] - m.cam1[5]) <= 1e-3, path,
              ": cam0 and cam1 differ in focal length (", m.cam0[0], ", ", m.cam1[0], ") or cy (", m.cam0[5], ", ",
              m.cam1[5], "): not a rectified pair");
  m.doffs_px = kv.count("doffs") ? number("doffs") : m.cam1[2] - m.cam0[2];
  // doffs is cam1's cx − cam0's, given twice over: a contradiction is a wrong depth for every point (Z = B·f/(d +
  // doffs)), never a rounding (Middlebury writes both to 3 decimals).
  SPADE_CHECK(std::abs(m.doffs_px - (m.cam1[2] - m.cam0[2])) <= 0.01, path, ": `doffs` ", m.doffs_px,
              " contradicts cam1's cx − cam0's = ", m.cam1[2] - m.cam0[2], " px");
  m.baseline_mm = number("baseline");
  m.size.width = pixels("width");
  m.size.height = pixels("height");
  return m;
}

void WriteIntrinsicsYaml(const std::string& path, const Intrinsics& k) {
  k.Check();
  std::ostringstream out;
  out.precision(17);
  out << "%YAML:1.0\n---\n";
  if (!k.size.Empty()) out << "image_width: " << k.size.width << "\nimage_height: " << k.size.height << "\n";
  out << "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ " << k.fx << ", 0., " << k.cx
      << ", 0., " << k.fy << ", " << k.cy << ", 0., 0., 1. ]\n";
  out << "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: " << k.distortion.size()
      << "\n   dt: d\n   data: [";
  for (size_t i = 0; i < k.distortion.size(); ++i) out << (i ? ", " : " ") << k.distortion[i];
  out << " ]\n";
  WriteBytesAtomically(path, out.str());
}

#ifndef SPADE_HAVE_OPENCV
namespace internal {
std::map<std::string, CalibrationField> ReadCalibrationFieldsXml(const std::string& path) {
  SPADE_THROW(path, ": XML calibration files need a build with OpenCV (SPADE_WITH_OPENCV); use YAML or K.txt");
}
}  // namespace internal
#endif

}  // namespace spade
