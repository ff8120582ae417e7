// `spade demo`: the main job on a fresh machine (app/demo.h): the whole pipeline on a real stereo pair with ground
// truth and on a synthetic underwater scene; metrics table, depth files, colour views, point clouds, figures.
#include <CLI/CLI.hpp>

#include <cstdio>

#include "spade/config.h"
#include "spade/exe/cli.h"
#include "spade/exe/run_functions.h"
#include "spade/util/check.h"

#ifdef SPADE_HAVE_OPENCV
#include "spade/app/demo.h"
#endif

namespace spade {

int RunDemo(int argc, char** argv) {
#ifndef SPADE_HAVE_OPENCV
  (void)argc;
  (void)argv;
  std::fprintf(stderr, "spade demo: this build has no OpenCV (SPADE_WITH_OPENCV=OFF); rebuild with it\n");
  return 1;
#else
  CLI::App app{
      "Run SPADE end to end on scenes with ground truth and report the errors:\n"
      "  motorcycle: the real Middlebury 2014 Motorcycle stereo pair (python3-skimage): stereo sparse\n"
      "              points (metres) -> metric depth, scored against the dense ground-truth disparity;\n"
      "  synthetic:  one synthetic underwater scene with SLAM-like sparse points.\n"
      "With pretrained weights (--weights/--backbone, or found in --models-dir, $SPADE_MODELS_DIR, ./models) the\n"
      "network runs; without them the demo says which files to download and runs the weight-free baselines\n"
      "(nn, linear, guided, edge-aware), writing files for 'edge-aware'. Metrics: MAE/RMSE in metres, ground truth < 10 m.",
      "spade demo"};
  DemoOptions o;
  bool no_weights = false, only_synthetic = false;
  app.add_option("--out", o.out_dir, "output folder (created)")->capture_default_str();
  app.add_option("--weights", o.weights_path,
                 "SPADE checkpoint (underwater_depth_pipeline.pt, or refinement-only weights_final.pt); default: "
                 "search the models folders");
  app.add_option("--backbone", o.backbone_path,
                 "Depth Anything V2 Small checkpoint (depth_anything_v2_vits.pth or .safetensors); default: search "
                 "the models folders");
  app.add_option("--models-dir", o.models_dir, "models folder searched before $SPADE_MODELS_DIR and ./models");
  app.add_flag("--no-weights", no_weights, "ignore any weights found: weight-free baselines only");
  app.add_option("--skimage-dir", o.skimage_dir, "folder with motorcycle_left.png, motorcycle_right.png, "
                                                 "motorcycle_disp.npz")
      ->capture_default_str();
  app.add_flag("--synthetic-only", only_synthetic, "skip the Motorcycle case (no python3-skimage needed)");
  app.add_option("--seed", o.synthetic.seed, "seed of the synthetic scene")->capture_default_str();
  app.add_option("--device", o.device, "network device: cpu, cuda or cuda:N")->capture_default_str();
  app.add_option("--threads", o.num_threads,
                 "CPU threads for LibTorch, at most 1024 (0 = OMP_NUM_THREADS or all cores)")
      ->check(CpuThreadCount())
      ->capture_default_str();
  SPADE_PARSE_COMMAND_LINE(app, argc, argv);
  o.use_weights = !no_weights;
  o.run_motorcycle = !only_synthetic;

  DemoResult r = RunDemo(o, [](const std::string& line) { std::fprintf(stderr, "demo: %s\n", line.c_str()); });
  if (r.network) {
    std::printf("Network: %s\n%s\n", r.network_name.c_str(), r.weights_summary.c_str());
    if (r.network_name != "spade")
      std::printf("Only the backbone was found: stage 1 + the filtered scale map. For the full SPADE path "
                  "(refinement network) fetch the authors' weights with:\n  spade models download spade\n");
    std::printf("\n");
  } else {
    std::printf("%s\n", o.use_weights ? MissingWeightsNote(r.searched_dirs).c_str()
                                      : "Weights ignored (--no-weights).\n");
    std::printf("Running the weight-free methods instead.\n\n");
  }
  std::printf("%s\n", FormatDemoTable(r).c_str());
  std::printf("Files:\n");
  for (const std::string& p : r.written) std::printf("  %s\n", p.c_str());
  std::printf("\nSummary figures (RGB | sparse points | predicted depth | ground truth | error map):\n");
  for (const DemoCase& c : r.cases) std::printf("  %s\n", c.figure_path.c_str());
  return 0;
#endif
}

}  // namespace spade
