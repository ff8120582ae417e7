spade_add_module(NAME checkpoint DEPS spade_util nlohmann_json::nlohmann_json ${TORCH_LIBRARIES})
