spade_add_module(NAME util DEPS Threads::Threads)
