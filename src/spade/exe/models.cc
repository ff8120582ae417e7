// `spade models`: the pretrained models SPADE knows, where it looks for them, checks and downloads (app/models.h,
// app/http_download.h).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <filesystem>

#include "spade/app/http_download.h"
#include "spade/app/models.h"
#include "spade/exe/run_functions.h"
#include "spade/util/check.h"
#include "spade/util/progress.h"

namespace spade {
namespace {

void PrintList(const std::string& models_dir) {
  const std::vector<std::string> dirs = ModelSearchDirs(models_dir);
  std::printf("Models folders, searched in this order:\n");
  for (const std::string& d : dirs)
    std::printf("  %s%s\n", d.c_str(), std::filesystem::is_directory(d) ? "" : "  (does not exist)");
  std::printf("\n");
  for (const KnownModel& m : KnownModels()) {
    const std::string found = FindModelFile(m, dirs);
    std::printf("%-14s %s\n", m.name.c_str(), found.empty() ? "MISSING" : ("present: " + found).c_str());
    std::printf("               %s\n", m.description.c_str());
    std::string names;
    for (const auto& f : m.file_names) names += (names.empty() ? "" : " or ") + f;
    std::printf("               file: %s  (%s, --%s)\n", names.c_str(), m.licence.c_str(), m.role.c_str());
    std::printf("               from: %s\n", m.url.empty() ? m.source.c_str() : m.url.c_str());
  }
  std::printf("\nCheck a file: spade models verify FILE [--model NAME]. Download over plain HTTP (a mirror): "
              "spade models download NAME --url http://...\n");
}

}  // namespace

int RunModels(int argc, char** argv) {
  CLI::App app{"The pretrained models SPADE knows (Depth Anything V2 Small .pth / Hugging Face safetensors, the "
               "SPADE authors' checkpoint, weights from `spade train`), where it looks for them (--models-dir, "
               "$SPADE_MODELS_DIR, ./models) and which are present.",
               "spade models"};
  app.require_subcommand(0, 1);
  app.fallthrough();  // --models-dir may also follow the sub-command
  std::string models_dir;
  app.add_option("--models-dir", models_dir, "models folder searched first (download target: the first folder)");

  CLI::App* list = app.add_subcommand("list", "list the known models and which are present (the default)");
  CLI::App* verify = app.add_subcommand("verify", "check a model file: readable, tensor count, parameter counts");
  std::string verify_file, verify_model;
  verify->add_option("file", verify_file, "checkpoint file (.pth / .pt / .safetensors)")->required();
  verify->add_option("--model", verify_model,
                     "known model to check against (dav2-small, dav2-small-hf, spade, trained); default: from the "
                     "file name, else any recognised model");

  CLI::App* download = app.add_subcommand(
      "download", "download a known model over plain HTTP into the first models folder, resumable (.part file)");
  std::string name, url;
  DownloadOptions dl;
  download->add_option("name", name, "known model (see `spade models list`)")->required();
  download->add_option("--url", url, "http:// URL (default: the model's known URL; https needs curl, see the error)");
  download->add_option("--attempts", dl.max_attempts, "connections tried, each resuming the last")
      ->capture_default_str();
  download->add_option("--timeout", dl.timeout_s, "socket timeout, seconds")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  (void)list;

  if (verify->parsed()) {
    const KnownModel* expected = nullptr;
    if (!verify_model.empty()) {
      expected = &FindKnownModel(verify_model);
    } else {
      const std::string file = std::filesystem::path(verify_file).filename().string();
      for (const KnownModel& m : KnownModels())
        for (const auto& f : m.file_names)
          if (f == file) expected = &m;
    }
    const ModelVerification v = VerifyModelFile(verify_file, expected);
    std::printf("%s%s: %s\n", verify_file.c_str(), expected ? (" (as " + expected->name + ")").c_str() : "",
                v.Summary().c_str());
    return v.ok ? 0 : 1;
  }
  if (download->parsed()) {
    const KnownModel& m = FindKnownModel(name);
    if (url.empty()) url = m.url;
    SPADE_CHECK(!url.empty(), "model '", name, "' has no known download URL; get it from ", m.source,
                " and pass --url, or copy the file into a models folder");
    const std::string dir = ModelSearchDirs(models_dir).front();
    const std::string dest = (std::filesystem::path(dir) / m.file_names.front()).string();
    SPADE_CHECK(!std::filesystem::exists(dest), dest, " already exists; check it with `spade models verify ", dest,
                "` or delete it to download again");
    if (url.rfind("https://", 0) == 0)
      SPADE_THROW("this build downloads over plain http:// only (no TLS library); for ", url,
                  " use curl, which resumes the same way, then verify:\n  curl -L -C - -o '", dest, ".part' '", url,
                  "' && mv '", dest, ".part' '", dest, "' && spade models verify '", dest, "'");
    HttpUrl::Parse(url);
    ProgressBar bar("download " + m.file_names.front(), 0, "B");
    dl.on_progress = [&bar](std::int64_t done, std::int64_t) {
      static std::int64_t last = 0;
      if (done - last >= (1 << 20)) {
        bar.SetSuffix(std::to_string(done >> 20) + " MiB");
        bar.Advance(done - last);
        last = done;
      }
    };
    const DownloadReport r = DownloadFile(url, dest, dl, [&m](const std::string& part) {
      const ModelVerification v = VerifyModelFile(part, &m);
      SPADE_CHECK(v.ok, part, ": ", v.Summary());
    });
    bar.Finish();
    std::printf("downloaded %s (%lld bytes%s, %d connection%s); verified as %s\n", r.path.c_str(),
                static_cast<long long>(r.bytes),
                r.resumed_from > 0 ? (", resumed from " + std::to_string(r.resumed_from)).c_str() : "", r.attempts,
                r.attempts == 1 ? "" : "s", m.name.c_str());
    return 0;
  }
  PrintList(models_dir);
  return 0;
}

}  // namespace spade
