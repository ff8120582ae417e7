spade_add_module(NAME core DEPS spade_util)
