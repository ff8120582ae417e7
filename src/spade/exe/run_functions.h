// Declarations of every sub-command's entry point (defined in exe/<domain>.cc).
#pragma once

namespace spade {

int RunVersion(int argc, char** argv);
int RunEval(int argc, char** argv);
int RunInfer(int argc, char** argv);
int RunRelative(int argc, char** argv);
int RunInspectCheckpoint(int argc, char** argv);
int RunStereo(int argc, char** argv);
int RunSparse(int argc, char** argv);
int RunTrain(int argc, char** argv);
int RunDemo(int argc, char** argv);
int RunModels(int argc, char** argv);
int RunBench(int argc, char** argv);
int RunStream(int argc, char** argv);

}  // namespace spade
