#include "spade/eval/methods.h"

#include <algorithm>
#include <map>
#include <mutex>

#include "spade/nn/preprocess_options.h"
#include "spade/util/atomic_file.h"
#include "spade/util/check.h"

namespace spade {
namespace internal {
// The geometry baselines, defined in baseline_methods.cc.
void RegisterBuiltinBaselines(std::map<std::string, DepthMethodFactory>& factories);
void RegisterNetworkMethods(std::map<std::string, DepthMethodFactory>& factories);
}  // namespace internal

namespace {

// "files, ga, ..." for messages that list the choices.
std::string RegisteredNames() {
  std::string names;
  for (const std::string& n : RegisteredDepthMethods()) names += (names.empty() ? "" : ", ") + n;
  return names;
}

bool IsRegistered(const std::string& name) {
  const std::vector<std::string> names = RegisteredDepthMethods();
  return std::find(names.begin(), names.end(), name) != names.end();
}

// The extensions "files" tries, in order; its messages list them from here.
constexpr const char* kPredictionExtensions[] = {".npy", ".tif", ".tiff", ".png", ".pfm", ".exr"};
// `spade infer --list --out-dir` names its outputs <id>_depth<ext>: "files" finds those too.
constexpr char kInferDepthSuffix[] = "_depth";

// "<stem>.npy/.tif/.tiff/.png/.pfm/.exr".
std::string PredictionNames(const std::string& stem) {
  std::string names = stem;
  for (const char* ext : kPredictionExtensions) names += (names.size() == stem.size() ? "" : "/") + std::string(ext);
  return names;
}

}  // namespace

void MethodOptions::Check() const {
  SPADE_CHECK(!name.empty(), "MethodOptions.name (--method) is empty: choose a method (", RegisteredNames(), ")");
  // Checked here, not only when the method is made, so that a command refuses a misspelt name before it starts.
  SPADE_CHECK(IsRegistered(name), "unknown method '", name, "'; available: ", RegisteredNames());
  CheckNetworkSize(network_size, "MethodOptions.network_size (--size)");
  SPADE_CHECK(num_threads >= 0 && num_threads <= kMaxCpuThreads, "MethodOptions.num_threads (--threads) must be in 0..",
              kMaxCpuThreads, ", got ", num_threads);
  if (name == "files") {
    SPADE_CHECK(!pred_dir.empty(), "MethodOptions.pred_dir: method 'files' needs the prediction folder (--pred)");
    SPADE_CHECK(IsDirectory(pred_dir), "MethodOptions.pred_dir: '", pred_dir, "' is not a folder");
  }
  pred_read.Check();
}

std::string FindPredictionFile(const std::string& pred_dir, const std::string& id) {
  const std::string infer_stem = id + kInferDepthSuffix;
  for (const std::string& stem : {id, infer_stem}) {  // <id>.<ext> first: it wins over <id>_depth.<ext>
    std::vector<std::string> found;
    for (const char* ext : kPredictionExtensions) {
      const std::string path = pred_dir + "/" + stem + ext;
      if (FileExists(path)) found.push_back(path);
    }
    SPADE_CHECK(found.size() <= 1, pred_dir, ": several predictions for frame ", id, " (", found[0], ", ", found[1],
                "); keep one");
    if (!found.empty()) return found[0];
  }
  SPADE_THROW(pred_dir, ": no prediction for frame ", id, " (looked for ", PredictionNames(id), " and, as `spade ",
              "infer --out-dir` names them, ", PredictionNames(infer_stem), ")");
}

namespace {

class FilesMethod : public DepthMethod {
 public:
  explicit FilesMethod(const MethodOptions& options) : dir_(options.pred_dir), read_(options.pred_read) {
    read_.keep_positive_infinity = true;  // a +inf prediction scores as the range cap r (SPEC §7)
  }
  std::string Name() const override { return "files"; }
  DepthMap Predict(const EvalFrame& frame) override { return ReadDepth(FindPredictionFile(dir_, frame.id), read_); }

 private:
  std::string dir_;
  DepthReadOptions read_;
};

struct Registry {
  std::mutex mutex;
  std::map<std::string, DepthMethodFactory> factories;
};

Registry& GetRegistry() {
  static Registry* registry = [] {
    auto* r = new Registry;
    r->factories["files"] = [](const MethodOptions& o) { return MakeFilesMethod(o); };
    internal::RegisterBuiltinBaselines(r->factories);
    internal::RegisterNetworkMethods(r->factories);
    return r;
  }();
  return *registry;
}

}  // namespace

std::unique_ptr<DepthMethod> MakeFilesMethod(const MethodOptions& options) {
  MethodOptions o = options;
  o.name = "files";
  o.Check();
  return std::make_unique<FilesMethod>(o);
}

void RegisterDepthMethod(const std::string& name, DepthMethodFactory factory) {
  SPADE_CHECK(!name.empty(), "RegisterDepthMethod: empty method name");
  SPADE_CHECK(static_cast<bool>(factory), "RegisterDepthMethod: no factory for '", name, "'");
  Registry& r = GetRegistry();
  std::lock_guard<std::mutex> lock(r.mutex);
  r.factories[name] = std::move(factory);
}

std::vector<std::string> RegisteredDepthMethods() {
  Registry& r = GetRegistry();
  std::lock_guard<std::mutex> lock(r.mutex);
  std::vector<std::string> names;
  for (const auto& [name, factory] : r.factories) names.push_back(name);
  return names;
}

std::unique_ptr<DepthMethod> MakeDepthMethod(const MethodOptions& options) {
  options.Check();
  DepthMethodFactory factory;
  {
    Registry& r = GetRegistry();
    std::lock_guard<std::mutex> lock(r.mutex);
    auto it = r.factories.find(options.name);
    if (it != r.factories.end()) factory = it->second;
  }
  SPADE_CHECK(static_cast<bool>(factory), "unknown method '", options.name, "'; available: ", RegisteredNames());
  std::unique_ptr<DepthMethod> method = factory(options);
  SPADE_CHECK(method != nullptr, "the factory of method '", options.name, "' returned nothing");
  return method;
}

}  // namespace spade
