spade_add_module(NAME train DEPS spade_eval)
