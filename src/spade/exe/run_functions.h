// Declarations of every sub-command's entry point (defined in exe/<domain>.cc).
#pragma once

namespace spade {

int RunVersion(int argc, char** argv);

}  // namespace spade
