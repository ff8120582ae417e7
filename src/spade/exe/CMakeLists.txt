# The `spade` command: a table of sub-commands; each Run<Name> lives in <domain>.cc and only parses options
# and calls library code.
file(GLOB _exe_srcs CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cc")
list(FILTER _exe_srcs EXCLUDE REGEX "_test\\.cc$")
add_executable(spade ${_exe_srcs})
# One source for the version: project(spade VERSION ...) (the Python module uses the same).
set_source_files_properties(version.cc PROPERTIES COMPILE_DEFINITIONS SPADE_VERSION_STRING="${PROJECT_VERSION}")
target_link_libraries(spade PRIVATE spade_app spade_train spade_eval spade_pipeline spade_nn spade_geometry
                      spade_checkpoint spade_io CLI11::CLI11 nlohmann_json::nlohmann_json ${OpenCV_LIBS})
spade_target_warnings(spade)
if(TARGET spade_stereo)  # OpenCV builds only
  target_link_libraries(spade PRIVATE spade_stereo)
endif()
install(TARGETS spade RUNTIME DESTINATION bin)
if(SPADE_BUILD_TESTS)
  file(GLOB _exe_tests CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc")
  foreach(t ${_exe_tests})
    get_filename_component(_tn "${t}" NAME_WE)
    add_executable(exe_${_tn} ${t})
    target_link_libraries(exe_${_tn} PRIVATE spade_testing spade_checkpoint spade_io nlohmann_json::nlohmann_json
                          ${OpenCV_LIBS})
    spade_target_warnings(exe_${_tn})
    target_compile_definitions(exe_${_tn} PRIVATE SPADE_EXE_PATH="$<TARGET_FILE:spade>")
    add_dependencies(exe_${_tn} spade)
    add_test(NAME exe_${_tn} COMMAND exe_${_tn})
    set_tests_properties(exe_${_tn} PROPERTIES ENVIRONMENT "SPADE_SHARED_DIR=${SPADE_SHARED_DIR}" TIMEOUT 900
                                             SKIP_RETURN_CODE 77)  # 77: skipped, ../shared missing
  endforeach()
  # The hostile-input catalogue builds a genuine PNG decompression bomb with zlib (else a header-only one).
  find_package(ZLIB QUIET)
  if(ZLIB_FOUND)
    target_link_libraries(exe_hostile_input_test PRIVATE ZLIB::ZLIB)
    target_compile_definitions(exe_hostile_input_test PRIVATE SPADE_TEST_HAVE_ZLIB=1)
  endif()
endif()
