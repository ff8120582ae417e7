// `spade train`: trains SPADE's refinement network from a config file (train/trainer.h).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <limits>
#include <string>

#include "spade/exe/cli.h"
#include "spade/exe/run_functions.h"
#include "spade/train/communicator.h"
#include "spade/train/distributed.h"
#include "spade/train/trainer.h"
#include "spade/util/logging.h"
#include "spade/util/progress.h"

namespace spade {

int RunTrain(int argc, char** argv) {
  std::string config, out_dir, backbone;
  bool resume = false;
  long long steps = 0;
  // Data-parallel group: environment first (WORLD_SIZE, RANK, MASTER_ADDR, MASTER_PORT; Slurm's SLURM_NTASKS,
  // SLURM_PROCID), flags override.
  // Errors, here and below, reach spade.cc, which prints them as every command's ("spade train: error: ...").
  DistributedOptions dist = DistributedOptionsFromEnvironment(CurrentEnvironment());
  std::string master;
  CLI::App app{"Train the SPADE refinement network (frozen Depth Anything V2 backbone; SPEC §6). The config (JSON, or "
               "YAML for other extensions) sets every option; defaults: AdamW lr 2e-4 for 6 epochs then 5e-5 for 4 "
               "(10 epochs), weight decay 0.01, batch 16, gradient-norm clip 0.1, input 336x448, loss "
               "RMSE + SiLog(lambda 0.85) + 0.5 grad on 100 x inverse depth (1/m), valid GT 0.1 < d < 20 m; "
               "see docs/training.md.",
               "spade train"};
  app.add_option("--config", config, "training config (.json, or YAML)")->required();
  app.add_flag("--resume", resume, "continue from OUT/checkpoint_last.pt (same config) to the same result");
  app.add_option("--out", out_dir, "output folder (overrides the config's out_dir; default runs/spade)");
  app.add_option("--steps", steps, "stop after N optimiser steps in total (overrides max_steps; 0 = all epochs)")
      ->check(CLI::Range(0LL, std::numeric_limits<long long>::max()));
  app.add_option("--backbone", backbone,
                 "DA V2 Small checkpoint (.pth), or 'hashinit' / 'random-init' (smoke tests only); overrides the "
                 "config");
  app.add_option("--world-size", dist.world_size,
                 "processes in the data-parallel group (env WORLD_SIZE, else SLURM_NTASKS; default 1); the global "
                 "batch is batch_size x micro_batches x world size")
      ->capture_default_str();
  app.add_option("--rank", dist.rank, "this process's rank, 0 .. world size - 1 (env RANK, else SLURM_PROCID)")
      ->capture_default_str();
  app.add_option("--master", master,
                 "ADDR:PORT of rank 0, which hosts the rendezvous store (env MASTER_ADDR and MASTER_PORT; default "
                 "127.0.0.1:29500)");
  app.add_option("--dist-timeout", dist.timeout_s,
                 "seconds to wait for the other ranks at rendezvous and in every collective before failing (env "
                 "SPADE_DIST_TIMEOUT)")
      ->capture_default_str();
  app.add_option("--backend", dist.backend, "process-group backend: auto, gloo or nccl (CUDA builds only)")
      ->capture_default_str();
  SPADE_PARSE_COMMAND_LINE(app, argc, argv);
  TrainOptions options = LoadTrainOptions(config, [&](TrainOptions* o) {
    if (!out_dir.empty()) o->out_dir = out_dir;
    if (steps > 0) o->max_steps = steps;
    if (!backbone.empty()) o->backbone = backbone;
    o->resume = o->resume || resume;
  });
  if (!master.empty()) ParseMasterAddress(master, &dist);
  dist.Check();
  const bool rank0 = dist.rank == 0;
  std::shared_ptr<Communicator> comm;
  if (dist.world_size > 1) comm = ConnectProcessGroup(dist, GroupConfigJson(options));

  std::unique_ptr<ProgressBar> bar;
  double rate_window = 0;
  const Trainer* trainer_for_bar = nullptr;  // set once made: the bar's total is the steps left to train
  // Only rank 0 reports; the other ranks speak only through their errors.
  TrainCallbacks cb;
  if (rank0) cb.on_message = [](const std::string& m) { LogInfo(m); };
  if (rank0) cb.on_warning = [](const std::string& m) { LogWarning(m); };
  if (rank0) cb.on_step = [&](const StepStats& s) {
    if (!bar) {  // at the first step of this run (a resumed run starts past 1): the rest, with rate and ETA
      const long long left = trainer_for_bar ? trainer_for_bar->total_steps() - s.step + 1 : 0;
      bar = std::make_unique<ProgressBar>("train", std::max(left, 0LL), "step");
    }
    rate_window = rate_window == 0 ? s.seconds : 0.9 * rate_window + 0.1 * s.seconds;
    char suffix[160];
    std::snprintf(suffix, sizeof suffix, "step %lld epoch %lld loss %.4f (rmse %.3f silog %.3f grad %.3f) lr %.2e %.2f s/step",
                  static_cast<long long>(s.step), static_cast<long long>(s.epoch), s.loss, s.rmse, s.silog, s.grad,
                  s.lr, rate_window);
    bar->SetSuffix(suffix);
    bar->Advance();
  };
  if (rank0) cb.on_validation = [](const ValidationStats& v) {
    LogInfo("validation at step ", v.step, " (", v.frames, " frames): loss ", v.loss, "; MAE ", v.mae, " m, RMSE ",
            v.rmse, " m, AbsRel ", v.abs_rel, " | GA only MAE ", v.ga_mae, " m | GA + JBF MAE ", v.jbf_mae, " m");
  };
  if (rank0) cb.on_checkpoint = [](const std::string& path) { LogInfo("checkpoint ", path); };
  Trainer trainer(options, cb, comm);
  trainer_for_bar = &trainer;
  const TrainResult r = trainer.Run();
  if (bar) bar->Finish();
  if (rank0)
    LogInfo("done: ", r.steps, " steps, final loss ", r.final_loss, "; weights ", r.weights_path, ", checkpoint ",
            r.checkpoint_path, ", loss plot ", r.plot_path);
  return 0;
}

}  // namespace spade
