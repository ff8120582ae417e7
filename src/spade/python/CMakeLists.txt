# The `spade` Python module (pybind11): the C++ pipeline from Python, NumPy arrays in and out (docs/python.md).
#
# Built by the normal build as build/src/spade/python/spade.cpython-*.so (+ spade.pyi), so
#   PYTHONPATH=build/src/spade/python /usr/bin/python3 -c "import spade"
# works straight from the build folder; `cmake --install` puts both into <prefix>/${SPADE_PYTHON_INSTALL_DIR}
# (default: <prefix>/python). Needs Python 3 (interpreter + headers) and pybind11's CMake package; without either
# the module is skipped with a STATUS line and the rest of the build is unaffected.
#
# The interpreter: Debian's /usr/bin/python3 (where python3-numpy, python3-pytest and python3-pybind11 live) unless
# the user names one with -DPython3_EXECUTABLE=...; a pyenv / venv python3 earlier on PATH is not picked up by
# accident. The module works only with the interpreter (version) it was built for.
if(NOT Python3_EXECUTABLE AND NOT Python3_ROOT_DIR AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development.Module QUIET)
if(NOT Python3_FOUND)
  message(STATUS "spade Python module: skipped (Python 3 interpreter and headers not found; install python3-dev)")
  return()
endif()
find_package(pybind11 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(STATUS "spade Python module: skipped (pybind11 not found; install pybind11-dev)")
  return()
endif()
message(STATUS "spade Python module: ${Python3_EXECUTABLE} (Python ${Python3_VERSION}), pybind11 ${pybind11_VERSION}")

set(SPADE_PYTHON_INSTALL_DIR "python" CACHE STRING
    "Where `cmake --install` puts the spade Python module, relative to the prefix (or absolute, e.g. a site-packages)")

# NO_EXTRAS: no link-time optimisation (a long link against the static modules for no measurable gain: the work
# is in the library) and no stripping; the symbols stay hidden (pybind11's default visibility).
pybind11_add_module(spade_python NO_EXTRAS module.cc numpy_util.cc estimator.cc functions.cc)
set_target_properties(spade_python PROPERTIES OUTPUT_NAME spade
                      # the installed module finds LibTorch / OpenCV where they were linked from
                      INSTALL_RPATH_USE_LINK_PATH TRUE)
# The public headers only (LibTorch-free); pybind11 and Python headers come from imported targets, hence SYSTEM.
target_link_libraries(spade_python PRIVATE spade_pipeline spade_eval spade_io spade_util)
if(TARGET spade_stereo)  # OpenCV builds only
  target_link_libraries(spade_python PRIVATE spade_stereo)
endif()
target_compile_definitions(spade_python PRIVATE SPADE_PYTHON_VERSION="${PROJECT_VERSION}")
spade_target_warnings(spade_python)
# The type stub beside the module, in the build folder and when installed.
add_custom_command(TARGET spade_python POST_BUILD
                   COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/spade.pyi
                           $<TARGET_FILE_DIR:spade_python>/spade.pyi
                   COMMENT "spade.pyi beside the Python module")
install(TARGETS spade_python LIBRARY DESTINATION ${SPADE_PYTHON_INSTALL_DIR})
install(FILES spade.pyi DESTINATION ${SPADE_PYTHON_INSTALL_DIR})

if(NOT SPADE_BUILD_TESTS)
  return()
endif()
# The C++ side of the parity tests and of the overhead measurement: the same DepthEstimator calls, .npy out.
add_executable(spade_py_reference py_reference.cc)
target_link_libraries(spade_py_reference PRIVATE spade_pipeline spade_io)
spade_target_warnings(spade_py_reference)

execute_process(COMMAND ${Python3_EXECUTABLE} -c "import numpy, pytest"
                RESULT_VARIABLE _spade_py_test_deps OUTPUT_QUIET ERROR_QUIET)
if(NOT _spade_py_test_deps EQUAL 0)
  message(STATUS "spade Python tests: skipped (${Python3_EXECUTABLE} lacks numpy or pytest; install "
                 "python3-numpy python3-pytest)")
  return()
endif()
# One CTest test per tests/test_*.py, run with the interpreter the module was built for. Exit code 77 (Skipped):
# every test of the file skipped because ../shared is absent (tests/conftest.py).
file(GLOB _spade_py_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.py)
foreach(_t ${_spade_py_tests})
  get_filename_component(_n ${_t} NAME_WE)
  string(REGEX REPLACE "^test_" "python_" _n ${_n})
  add_test(NAME ${_n}
           COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider -rs ${_t}
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(${_n} PROPERTIES
    ENVIRONMENT "PYTHONPATH=$<TARGET_FILE_DIR:spade_python>;SPADE_SHARED_DIR=${SPADE_SHARED_DIR};SPADE_PY_REFERENCE=$<TARGET_FILE:spade_py_reference>;PYTHONDONTWRITEBYTECODE=1"
    TIMEOUT 300 SKIP_RETURN_CODE 77)
endforeach()
