# Network methods run frames through pipeline/DepthEstimator (PRIVATE: eval's headers are torch-free and use
# only nn's torch-free inference_options.h, reachable through the shared include folder); the
# sweep plot is io/line_plot.h's.
spade_add_module(NAME eval DEPS spade_io PRIVATE_DEPS spade_pipeline spade_geometry
                 nlohmann_json::nlohmann_json TEST_DEPS spade_checkpoint)
