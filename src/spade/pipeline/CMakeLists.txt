spade_add_module(NAME pipeline DEPS spade_nn spade_geometry spade_io)
