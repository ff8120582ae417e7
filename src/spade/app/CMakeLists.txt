# End-to-end jobs built from every layer: the demo (needs OpenCV: stereo, figures) and model management
# (known models, search folders, verification, resumable HTTPS downloads through libcurl when found).
set(_app_deps spade_train spade_eval spade_checkpoint spade_io)
set(_app_private_deps nlohmann_json::nlohmann_json ${OpenCV_LIBS})
if(SPADE_HAVE_CURL)
  list(APPEND _app_private_deps CURL::libcurl)  # http_download.cc: HTTPS downloads
endif()
if(TARGET spade_stereo)
  spade_add_module(NAME app DEPS ${_app_deps} spade_stereo PRIVATE_DEPS spade_pipeline ${_app_private_deps})
else()
  spade_add_module(NAME app DEPS ${_app_deps} PRIVATE_DEPS spade_pipeline ${_app_private_deps} EXCLUDE demo.cc figure.cc demo_test.cc figure_test.cc)
endif()
# package_test.cc installs this build and builds examples/minimal against the installed package.
if(TARGET app_package_test)
  target_compile_definitions(app_package_test PRIVATE SPADE_CMAKE_COMMAND="${CMAKE_COMMAND}"
    SPADE_BINARY_DIR="${PROJECT_BINARY_DIR}" SPADE_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    SPADE_CMAKE_GENERATOR="${CMAKE_GENERATOR}")
  add_dependencies(app_package_test spade)
  set_tests_properties(app_package_test PROPERTIES TIMEOUT 600)
endif()
# http_download_test.cc drives `spade models download` against a local HTTPS server (testdata/https_server.py,
# python3 + openssl) with a certificate made at test time.
if(TARGET app_http_download_test)
  target_compile_definitions(app_http_download_test PRIVATE SPADE_EXE_PATH="$<TARGET_FILE:spade>"
    SPADE_HTTPS_SERVER_PY="${CMAKE_CURRENT_SOURCE_DIR}/testdata/https_server.py")
  add_dependencies(app_http_download_test spade)
  set_tests_properties(app_http_download_test PROPERTIES TIMEOUT 600)
endif()
