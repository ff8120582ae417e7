# End-to-end jobs built from every layer: the demo (needs OpenCV: stereo, figures) and model management
# (known models, search folders, verification, resumable HTTP downloads).
set(_app_deps spade_train spade_eval spade_pipeline)
if(TARGET spade_stereo)
  spade_add_module(NAME app DEPS ${_app_deps} spade_stereo)
else()
  spade_add_module(NAME app DEPS ${_app_deps} EXCLUDE demo.cc figure.cc demo_test.cc figure_test.cc)
endif()
