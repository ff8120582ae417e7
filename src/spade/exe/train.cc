// `spade train`: trains SPADE's refinement network from a config file (train/trainer.h).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

#include "spade/exe/run_functions.h"
#include "spade/train/trainer.h"
#include "spade/util/logging.h"
#include "spade/util/progress.h"

namespace spade {

int RunTrain(int argc, char** argv) {
  std::string config, out_dir, backbone;
  bool resume = false;
  long long steps = 0;
  CLI::App app{"Train the SPADE refinement network (frozen Depth Anything V2 backbone; SPEC §6). The config (JSON, or "
               "YAML for other extensions) sets every option; defaults: AdamW lr 2e-4 for 6 epochs then 5e-5 for 4 "
               "(10 epochs), weight decay 0.01, batch 16, gradient-norm clip 0.1, input 336x448, loss "
               "RMSE + SiLog(lambda 0.85) + 0.5 grad on 100 x inverse depth (1/m), valid GT 0.1 < d < 20 m; "
               "see docs/training.md.",
               "spade train"};
  app.add_option("--config", config, "training config (.json, or YAML)")->required();
  app.add_flag("--resume", resume, "continue from OUT/checkpoint_last.pt (same config) to the same result");
  app.add_option("--out", out_dir, "output folder (overrides the config's out_dir; default runs/spade)");
  app.add_option("--steps", steps, "stop after N optimiser steps in total (overrides max_steps; 0 = all epochs)");
  app.add_option("--backbone", backbone,
                 "DA V2 Small checkpoint (.pth), or 'hashinit' / 'random-init' (smoke tests only); overrides the "
                 "config");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    TrainOptions options = LoadTrainOptions(config);
    if (!out_dir.empty()) options.out_dir = out_dir;
    if (steps > 0) options.max_steps = steps;
    if (!backbone.empty()) options.backbone = backbone;
    options.resume = options.resume || resume;
    options.Check();
    if (options.backbone == "random-init" || options.backbone == "hashinit")
      LogWarning("backbone: ", options.backbone, " (for smoke tests only: the relative depth is not meaningful)");

    std::unique_ptr<ProgressBar> bar;
    double rate_window = 0;
    TrainCallbacks cb;
    cb.on_message = [](const std::string& m) { LogInfo(m); };
    cb.on_step = [&](const StepStats& s) {
      if (!bar) bar = std::make_unique<ProgressBar>("train", 0, "step");
      rate_window = rate_window == 0 ? s.seconds : 0.9 * rate_window + 0.1 * s.seconds;
      char suffix[160];
      std::snprintf(suffix, sizeof suffix, "step %lld epoch %lld loss %.4f (rmse %.3f silog %.3f grad %.3f) lr %.2e %.2f s/step",
                    static_cast<long long>(s.step), static_cast<long long>(s.epoch), s.loss, s.rmse, s.silog, s.grad,
                    s.lr, rate_window);
      bar->SetSuffix(suffix);
      bar->Advance();
    };
    cb.on_validation = [](const ValidationStats& v) {
      LogInfo("validation at step ", v.step, " (", v.frames, " frames): loss ", v.loss, "; MAE ", v.mae, " m, RMSE ",
              v.rmse, " m, AbsRel ", v.abs_rel, " | GA only MAE ", v.ga_mae, " m | GA + JBF MAE ", v.jbf_mae, " m");
    };
    cb.on_checkpoint = [](const std::string& path) { LogInfo("checkpoint ", path); };
    Trainer trainer(options, cb);
    const TrainResult r = trainer.Run();
    if (bar) bar->Finish();
    LogInfo("done: ", r.steps, " steps, final loss ", r.final_loss, "; weights ", r.weights_path, ", checkpoint ",
            r.checkpoint_path, ", loss plot ", r.plot_path);
    return 0;
  } catch (const Error& e) {
    LogError(e.what());
    return 1;
  }
}

}  // namespace spade
