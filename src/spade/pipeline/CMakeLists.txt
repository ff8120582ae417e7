# The public headers (depth_estimator.h, streaming.h, ...) are LibTorch-free: they need the core types and io,
# and only the torch-free option headers of nn and geometry, so the networks link PRIVATE and a consumer of
# spade::pipeline gets no LibTorch include path. public_api_check.cc proves it at build time.
spade_add_module(NAME pipeline DEPS spade_io PRIVATE_DEPS spade_nn spade_geometry spade_checkpoint
                 nlohmann_json::nlohmann_json
                 EXCLUDE public_api_check.cc)
# Compiled with the project's include folders alone (no LibTorch, no OpenCV): fails the build if a public
# pipeline header reaches for ATen again.
add_library(spade_public_api_check OBJECT public_api_check.cc)
target_include_directories(spade_public_api_check PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_BINARY_DIR}/include)
spade_target_warnings(spade_public_api_check)
add_dependencies(spade_pipeline spade_public_api_check)
