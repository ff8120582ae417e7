spade_add_module(NAME eval DEPS spade_pipeline)
