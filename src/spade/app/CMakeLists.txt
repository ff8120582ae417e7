# End-to-end jobs built from every layer: the demo (needs OpenCV: stereo, figures) and model management
# (known models, search folders, verification, resumable HTTP downloads).
set(_app_deps spade_train spade_eval spade_checkpoint spade_io)
set(_app_private_deps nlohmann_json::nlohmann_json ${OpenCV_LIBS})
if(TARGET spade_stereo)
  spade_add_module(NAME app DEPS ${_app_deps} spade_stereo PRIVATE_DEPS spade_pipeline ${_app_private_deps})
else()
  spade_add_module(NAME app DEPS ${_app_deps} PRIVATE_DEPS spade_pipeline ${_app_private_deps} EXCLUDE demo.cc figure.cc demo_test.cc)
endif()
# package_test.cc installs this build and builds examples/minimal against the installed package.
if(TARGET app_package_test)
  target_compile_definitions(app_package_test PRIVATE SPADE_CMAKE_COMMAND="${CMAKE_COMMAND}"
    SPADE_BINARY_DIR="${PROJECT_BINARY_DIR}" SPADE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SPADE_CMAKE_GENERATOR="${CMAKE_GENERATOR}")
  add_dependencies(app_package_test spade)
  set_tests_properties(app_package_test PROPERTIES TIMEOUT 600)
endif()
