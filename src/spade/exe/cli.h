// Command-line parsing shared by every sub-command: one error format and exit code for usage mistakes.
#pragma once

#include <CLI/CLI.hpp>

#include <cstdint>

namespace spade {

// --max-image-pixels: the largest image (width x height, also for depth images and npy maps) a command reads;
// headers declaring more are refused before decoding (io/image_header.h). Default kDefaultMaxImagePixels.
void AddMaxImagePixelsOption(CLI::App& app, int64_t* max_pixels);

// Range checks with readable messages ("not in range 0 to 2147483647"); CLI11's NonNegativeNumber writes its
// upper bound, the largest double, out in 309 digits.
CLI::Validator NonNegativeInt();   // 0 .. INT_MAX
CLI::Validator PositiveInt64();    // 1 .. INT64_MAX
CLI::Validator CpuThreadCount();   // --threads: 0 .. kMaxCpuThreads (nn/inference_options.h)

// Parses argv (argv[0] = the sub-command's name) into `app`. Returns -1 when the command should go on, else the
// exit code to return: 0 after --help, kExitUsage after a usage mistake, printed as one line
// "spade <command>: error: <problem> (spade <command> --help lists the options)". Beyond CLI11's own checks,
// an option that takes a value may not take the next option as its value ("--color --out d.npy": "--color
// needs a value, got the option --out").
int ParseCommandLine(CLI::App& app, int argc, char** argv);

}  // namespace spade

// In a Run<Name>(argc, argv): parse, or return the exit code.
#define SPADE_PARSE_COMMAND_LINE(app, argc, argv)                                   \
  do {                                                                             \
    if (const int spade_parse_rc = ::spade::ParseCommandLine(app, argc, argv); spade_parse_rc >= 0) \
      return spade_parse_rc;                                                       \
  } while (0)
