spade_add_module(NAME eval DEPS spade_pipeline)
if(SPADE_WITH_OPENCV)
  # The sweep plot (sweep_plot.cc) draws with OpenCV, which spade_io links in this configuration.
  target_compile_definitions(spade_eval PRIVATE SPADE_EVAL_WITH_OPENCV=1)
endif()
