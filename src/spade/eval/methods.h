// Depth methods the evaluation harness can run, behind one interface, and a registry of them by name.
//
// Built in: the weight-free baselines of geometry/baselines.h ("nn", "linear", "guided"), "files" (reads
// predictions another tool wrote) and the network methods "ga", "ga-scalemap" and "spade" (network_methods.cc:
// every frame through pipeline/DepthEstimator, the same path as `spade infer`). RegisterDepthMethod adds more.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "spade/core/depth_map.h"
#include "spade/core/image.h"
#include "spade/core/intrinsics.h"
#include "spade/core/sparse_points.h"
#include "spade/io/depth_io.h"
#include "spade/nn/inference_options.h"

namespace spade {

// One frame as the harness hands it to a method.
struct EvalFrame {
  std::string id;        // frame id (the RGB file name without folder and extension)
  ImageU8 rgb;           // RGB image, HWC
  DepthMap gt;           // ground truth (metres); methods must not read it except for its size
  SparsePoints sparse;   // sparse points after the harness's subsampling / pattern, in their source frame
                         // (FLSea: 240x320; patterns: the ground-truth frame)
  std::optional<Intrinsics> intrinsics;  // camera intrinsics of the RGB frame when known (pixels)
  bool laser = false;    // the two points are laser-scaler spots: methods that align use the laser formula
};

// Thrown by a method for a frame it cannot be scored on by its nature (a network method given no sparse point
// inside its alignment's range): the harness counts the frame as skipped for that method, with the message as the
// reason, not as failed.
class FrameNotApplicable : public Error {
 public:
  using Error::Error;
};

class DepthMethod {
 public:
  virtual ~DepthMethod() = default;
  // The name results are reported under ("nn", "files", "spade", ...).
  virtual std::string Name() const = 0;
  // Dense metric depth for the frame (metres), any size: the harness resizes it to the ground-truth size
  // (bilinear, align_corners = true) when it differs. Scoring (SPEC §7): an invalid pixel holding +inf counts as
  // the range cap r, any other invalid pixel as NaN (→ 0.01 m); values < 0.01 m → 0.01 m.
  // Throws spade::Error for a frame it cannot handle (missing prediction file, ...).
  virtual DepthMap Predict(const EvalFrame& frame) = 0;
  // Depth and its per-pixel standard deviation estimate σ (metres, the depth's size; invalid where the depth is
  // invalid). Methods without a confidence model return Predict's depth and leave *sigma_m empty (size 0x0).
  // sigma_m must not be null.
  virtual DepthMap PredictWithConfidence(const EvalFrame& frame, DepthMap* sigma_m) {
    *sigma_m = DepthMap();
    return Predict(frame);
  }
};

// Everything any method may need; each method reads the fields it uses.
struct MethodOptions {
  std::string name;                  // registered method name: nn | linear | guided | files | (network methods)
  std::string backbone;              // network methods: relative-depth backbone weights (.pth / .safetensors)
  std::string weights;               // network methods: refinement / full-model weights
  std::string device = "cpu";        // network methods: "cpu", "cuda", "cuda:1"
  Precision precision = Precision::kFloat32;  // network methods: fp32, bf16 (CPUs with AVX-512 BF16), fp16 (CUDA)
  int num_threads = 0;               // network methods: > 0 sets LibTorch's CPU threads (process-wide)
  ImageSize network_size{336, 448};  // network methods: input size (height x width, pixels)
  std::string pred_dir;              // files: folder with one depth file per frame, <id>.<ext> or <id>_depth.<ext>
  DepthReadOptions pred_read;        // files: unit convention (16-bit PNGs need mm or kitti; float = metres)

  // Throws naming the bad field (empty or unregistered name; "files" without pred_dir; ...).
  void Check() const;
};

using DepthMethodFactory = std::function<std::unique_ptr<DepthMethod>(const MethodOptions&)>;

// Registers (or replaces) a factory under `name`. Thread-safe. Throws when the name is empty.
void RegisterDepthMethod(const std::string& name, DepthMethodFactory factory);
// Builds the method named options.name. Throws listing the registered names when it is unknown, or what the
// factory throws (missing weights, bad folder, ...).
std::unique_ptr<DepthMethod> MakeDepthMethod(const MethodOptions& options);
// Registered names, sorted (the built-in ones included).
std::vector<std::string> RegisteredDepthMethods();

// The "files" method on its own (also reachable as MakeDepthMethod with name "files"): reads
// <pred_dir>/<id>.<ext> for the existing ext of .npy, .tif, .tiff, .png, .pfm, .exr, or, when there is none,
// <pred_dir>/<id>_depth.<ext> (what `spade infer --list --out-dir` writes), with ReadDepth and `pred_read`.
// Several extensions existing for the chosen name is an error (ambiguous).
std::unique_ptr<DepthMethod> MakeFilesMethod(const MethodOptions& options);
// The path "files" would read for this frame id; throws naming the folder and the names looked for when none
// exists, or the files when several do.
std::string FindPredictionFile(const std::string& pred_dir, const std::string& id);

}  // namespace spade
