#include "spade/exe/cli.h"

#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>

#include "spade/io/image_header.h"
#include "spade/nn/inference_options.h"
#include "spade/util/error_message.h"

namespace spade {
namespace {

// "-3", "-0.5", "-1e-3": negative numbers are values, not options.
bool IsNumber(const std::string& text) {
  char* end = nullptr;
  std::strtod(text.c_str(), &end);
  return end != text.c_str() && *end == '\0';
}

int UsageError(const std::string& command, const std::string& problem) {
  std::fprintf(stderr, "spade %s: error: %s (spade %s --help lists the options)\n", command.c_str(), problem.c_str(),
               command.c_str());
  return kExitUsage;
}

}  // namespace

CLI::Validator NonNegativeInt() { return CLI::Range(0, std::numeric_limits<int>::max()); }
CLI::Validator CpuThreadCount() { return CLI::Range(0, kMaxCpuThreads); }
CLI::Validator PositiveInt64() { return CLI::Range(int64_t{1}, std::numeric_limits<int64_t>::max()); }

void AddMaxImagePixelsOption(CLI::App& app, int64_t* max_pixels) {
  *max_pixels = kDefaultMaxImagePixels;
  app.add_option("--max-image-pixels", *max_pixels,
                 "largest image read, width x height in pixels (also depth images, npy maps); larger headers are "
                 "refused before decoding (decompression bombs)")
      ->capture_default_str()
      ->check(PositiveInt64());
}

int ParseCommandLine(CLI::App& app, int argc, char** argv) {
  const std::string command = argc > 0 ? argv[0] : "";
  for (int i = 1; i + 1 < argc; ++i) {
    const std::string arg = argv[i], next = argv[i + 1];
    if (arg.rfind("-", 0) != 0 || arg.find('=') != std::string::npos) continue;
    const CLI::Option* option = app.get_option_no_throw(arg);
    if (option == nullptr || option->get_items_expected_min() == 0) continue;  // a flag
    if (next.size() > 1 && next[0] == '-' && !IsNumber(next) && app.get_option_no_throw(next) != nullptr) {
      return UsageError(command, arg + " needs a value, got the option " + next);
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    return UsageError(command, e.what());
  }
  return -1;
}

}  // namespace spade
