spade_add_module(NAME nn DEPS spade_checkpoint spade_geometry ${TORCH_LIBRARIES} TEST_DEPS nlohmann_json::nlohmann_json)
