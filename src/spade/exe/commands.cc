#include "spade/exe/commands.h"

#include "spade/exe/run_functions.h"

namespace spade {

std::vector<Command> AllCommands() {
  return {
      {"version", "print the version and the build's LibTorch, OpenCV and BLAS", RunVersion},
      {"infer", "metric depth from an image + sparse points (one frame, a folder list); writes npy/tiff/png, colour, PLY",
       RunInfer},
      {"relative", "Depth Anything V2 relative inverse depth of an image (.npy)", RunRelative},
      {"eval", "evaluate depth methods on a frame list (metrics per range, sparsity sweeps)", RunEval},
      {"inspect-checkpoint", "list a checkpoint's tensors, parameter count, format and model", RunInspectCheckpoint},
      {"stereo", "sparse metric depth points (CSV) from a stereo pair or a folder of pairs (SIFT, ORB, AKAZE, BRISK)", RunStereo},
      {"sparse", "sparse metric depth points (CSV) from feature tracks or an emulated sonar / DVL / laser scaler",
       RunSparse},
      {"demo", "the main job: the whole pipeline on a real stereo pair and a synthetic scene, with ground truth",
       RunDemo},
      {"models", "the pretrained models SPADE knows, which are present; verify or download one", RunModels},
      {"train", "train the refinement network from a config (checkpoints, --resume, loss plot)", RunTrain},
      {"bench", "speed of each pipeline stage (median, spread), CPU/CUDA, fp32/bf16/fp16; JSON", RunBench},
      {"stream", "folder of stereo pairs through the streaming pipeline: throughput and latency", RunStream},
  };
}

}  // namespace spade
