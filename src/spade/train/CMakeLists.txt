# Public headers use tensors (nn); the evaluation, checkpoints and geometry only in .cc files.
spade_add_module(NAME train DEPS spade_nn spade_io PRIVATE_DEPS spade_eval spade_checkpoint spade_geometry
                 nlohmann_json::nlohmann_json yaml-cpp
                 TEST_DEPS spade_pipeline)

# Data-parallel training (distributed.cc) uses LibTorch's c10d; the symbols are in libtorch_cpu.so. Its
# ProcessGroupGloo.hpp compiles only with USE_C10D_GLOO (Debian's Caffe2Targets.cmake already puts it, with
# USE_DISTRIBUTED, on every torch target; repeated here for LibTorch builds that do not) and includes the Gloo
# headers (Debian package libgloo-dev). Without them distributed.cc builds a stub that refuses world sizes > 1.
find_path(SPADE_GLOO_INCLUDE_DIR gloo/config.h)
find_path(SPADE_C10D_INCLUDE_DIR torch/csrc/distributed/c10d/ProcessGroupGloo.hpp HINTS ${TORCH_INCLUDE_DIRS})
if(SPADE_GLOO_INCLUDE_DIR AND SPADE_C10D_INCLUDE_DIR)
  set_source_files_properties(distributed.cc PROPERTIES COMPILE_DEFINITIONS "USE_C10D_GLOO;SPADE_HAVE_C10D_GLOO")
  message(STATUS "spade_train: data-parallel training with c10d/Gloo")
else()
  message(STATUS "spade_train: no Gloo headers (libgloo-dev): data-parallel training disabled")
endif()
if(TARGET train_distributed_test AND SPADE_GLOO_INCLUDE_DIR AND SPADE_C10D_INCLUDE_DIR)
  target_compile_definitions(train_distributed_test PRIVATE SPADE_HAVE_C10D_GLOO)
endif()
