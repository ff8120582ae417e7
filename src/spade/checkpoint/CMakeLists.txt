# io: the zip reader under torch.save archives (torch_records.h).
spade_add_module(NAME checkpoint DEPS spade_io ${TORCH_LIBRARIES} PRIVATE_DEPS nlohmann_json::nlohmann_json)
