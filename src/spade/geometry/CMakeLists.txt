spade_add_module(NAME geometry DEPS spade_io ${TORCH_LIBRARIES} TEST_DEPS nlohmann_json::nlohmann_json)
