cmake_minimum_required(VERSION 3.18)
project(spade VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)  # -std=c++17, not gnu++17: the code is standard C++
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SPADE_BUILD_TESTS "Build the unit tests" ON)
option(SPADE_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(SPADE_WITH_OPENCV "Build the OpenCV-based parts (image codecs, stereo); off for LibTorch-only machines" ON)
# Off: OpenCV's core, imgproc, features2d and calib3d only (stereo, colour views), images as binary PGM / PPM
# (io/pnm.h); for a machine that carries those four libraries but not imgcodecs and its ~140 codec libraries.
option(SPADE_WITH_OPENCV_IMGCODECS "With SPADE_WITH_OPENCV: read and write PNG/JPEG/TIFF/EXR with OpenCV" ON)
option(SPADE_WITH_CURL "Build `spade models download` with libcurl (HTTPS downloads); off: no downloader" ON)
option(SPADE_WITH_PYTHON "Build the `spade` Python module (pybind11; built when pybind11 and Python 3 are found)" ON)
option(SPADE_WITH_ROS "Build the spade_ros node (ROS 1 roscpp from Debian; built when roscpp is found)" ON)
option(SPADE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# CI builds with -Werror (CI=true in the environment turns it on); a user's build only warns.
if(DEFINED ENV{CI} AND "$ENV{CI}" STREQUAL "true")
  set(_spade_werror_default ON)
else()
  set(_spade_werror_default OFF)
endif()
option(SPADE_WARNINGS_AS_ERRORS "Treat compiler warnings in the project's own code as errors" ${_spade_werror_default})
set(SPADE_WARNING_FLAGS -Wall -Wextra -Wpedantic -Wshadow)
if(SPADE_WARNINGS_AS_ERRORS)
  list(APPEND SPADE_WARNING_FLAGS -Werror)
endif()
option(SPADE_FUZZ "Build the libFuzzer targets in fuzz/ (clang only; see fuzz/CMakeLists.txt)" OFF)

set(SPADE_SANITIZE_FLAGS -fsanitize=address,undefined)
if(SPADE_SANITIZE)
  add_compile_options(${SPADE_SANITIZE_FLAGS} -fno-omit-frame-pointer)
  add_link_options(${SPADE_SANITIZE_FLAGS})
endif()

find_package(Torch REQUIRED)
# CUDA graph replay of the networks (nn/cuda_graph.h, --cuda-graphs) needs LibTorch's CUDA part.
if(TORCH_CUDA_LIBRARIES OR TARGET torch_cuda)
  set(SPADE_TORCH_HAS_CUDA ON)
else()
  set(SPADE_TORCH_HAS_CUDA OFF)
endif()
option(SPADE_WITH_CUDA_GRAPHS "Build CUDA graph replay of the networks (--cuda-graphs); needs a CUDA LibTorch"
       ${SPADE_TORCH_HAS_CUDA})
if(SPADE_WITH_CUDA_GRAPHS AND NOT SPADE_TORCH_HAS_CUDA)
  # Forced in the cache too, so that the cache (which scripts/gpu_check.sh reads) says what was built.
  message(STATUS "SPADE_WITH_CUDA_GRAPHS: this LibTorch has no CUDA, so no CUDA graphs")
  set(SPADE_WITH_CUDA_GRAPHS OFF CACHE BOOL "Build CUDA graph replay of the networks (--cuda-graphs)" FORCE)
endif()
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(Threads REQUIRED)
# at::parallel_for is a header template: with an OpenMP LibTorch (ATen/Config.h: AT_PARALLEL_OPENMP) the loops
# the project's own code hands it run on one thread unless that code is compiled with OpenMP too.
option(SPADE_WITH_OPENMP "Compile the project's at::parallel_for loops with OpenMP (as LibTorch's own)" ON)
if(SPADE_WITH_OPENMP)
  find_package(OpenMP COMPONENTS CXX)
endif()
if(SPADE_WITH_OPENCV)
  set(SPADE_OPENCV_COMPONENTS core imgproc features2d calib3d)  # the installed package asks for the same
  if(SPADE_WITH_OPENCV_IMGCODECS)
    list(APPEND SPADE_OPENCV_COMPONENTS imgcodecs)
  endif()
  find_package(OpenCV 4 REQUIRED COMPONENTS ${SPADE_OPENCV_COMPONENTS})
  if(SPADE_WITH_OPENCV_IMGCODECS)
    find_package(OpenEXR CONFIG QUIET)
  endif()
endif()
if(SPADE_WITH_CURL)
  find_package(CURL QUIET)  # libcurl4-openssl-dev; without it the library builds, `models download` says why not
endif()
if(SPADE_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()
if(SPADE_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
endif()

# The shared folder (fixtures, data) beside the checkout; tests skip when it is absent.
set(SPADE_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH "Folder with fixtures/ and data/")

# What this build was configured with, as a header (spade/config.h) instead of PUBLIC compile definitions, so
# that an installed library tells its consumers the same.
if(SPADE_WITH_OPENCV)
  set(SPADE_HAVE_OPENCV ON)
  if(SPADE_WITH_OPENCV_IMGCODECS)
    set(SPADE_HAVE_OPENCV_IMGCODECS ON)
  endif()
  if(OpenEXR_FOUND AND SPADE_WITH_OPENCV_IMGCODECS)
    set(SPADE_HAVE_OPENEXR ON)
  endif()
endif()
if(SPADE_WITH_CURL AND CURL_FOUND)
  set(SPADE_HAVE_CURL ON)
endif()
configure_file(cmake/config.h.in ${PROJECT_BINARY_DIR}/include/spade/config.h)

include(cmake/SpadeModule.cmake)
add_subdirectory(src/spade)
if(SPADE_BUILD_TESTS AND NOT SPADE_SKIP_CONFIG_CHECK)
  # The reduced configurations the GPU check builds (SPADE_WITH_OPENCV_IMGCODECS=OFF, SPADE_WITH_OPENCV=OFF),
  # compiled in sub-builds without their LibTorch modules (scripts/check_configs.sh), so they cannot rot unseen.
  # It configures with this build's generator, compiler and LibTorch / OpenCV; `ctest -LE configs` skips it.
  set(_configs_args "-G${CMAKE_GENERATOR}" -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER})
  foreach(_dir Torch_DIR OpenCV_DIR nlohmann_json_DIR CLI11_DIR yaml-cpp_DIR GTest_DIR)
    if(${_dir})
      list(APPEND _configs_args -D${_dir}=${${_dir}})
    endif()
  endforeach()
  add_test(NAME configs COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/check_configs.sh ${CMAKE_BINARY_DIR}/configs
                                ${_configs_args})
  set_tests_properties(configs PROPERTIES TIMEOUT 1800 LABELS configs COST 10000)  # started first: it is long
endif()
if(SPADE_FUZZ)
  add_subdirectory(fuzz)
endif()

# Install: the module libraries, their public headers, the `spade` program (exe/CMakeLists.txt) and a CMake
# package, so that another project can write find_package(spade) and link spade::spade (every module) or one
# module, spade::<module> (spade::pipeline, spade::io, ...). examples/minimal is such a consumer.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
get_property(_spade_modules GLOBAL PROPERTY SPADE_MODULES)
foreach(_t ${_spade_modules})
  string(REGEX REPLACE "^spade_" "" _export_name "${_t}")
  set_target_properties(${_t} PROPERTIES EXPORT_NAME ${_export_name})
endforeach()
add_library(spade_all INTERFACE)
set_target_properties(spade_all PROPERTIES EXPORT_NAME spade)
target_link_libraries(spade_all INTERFACE ${_spade_modules})
add_library(spade::spade ALIAS spade_all)
install(TARGETS ${_spade_modules} spade_all EXPORT spadeTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        INCLUDES DESTINATION include)
# Public headers only: not the command's (exe), the tests' and benchmarks' helpers, or the *_internal.h files
# that .cc files of one module share.
install(DIRECTORY src/spade DESTINATION include
        FILES_MATCHING PATTERN "*.h"
        PATTERN "testing" EXCLUDE
        PATTERN "exe" EXCLUDE
        PATTERN "*_internal.h" EXCLUDE
        PATTERN "test_helpers.h" EXCLUDE
        PATTERN "test_config.h" EXCLUDE
        PATTERN "bench_util.h" EXCLUDE)
install(FILES ${PROJECT_BINARY_DIR}/include/spade/config.h DESTINATION include/spade)
set(SPADE_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/spade)
install(EXPORT spadeTargets NAMESPACE spade:: DESTINATION ${SPADE_CMAKE_DIR})
find_package(ZLIB QUIET)  # io links it when found (io/CMakeLists.txt: .npz inflation); the package must find it too
set(SPADE_PACKAGE_NEEDS_ZLIB ${ZLIB_FOUND})
set(SPADE_PACKAGE_NEEDS_OPENEXR ${SPADE_HAVE_OPENEXR})
# Generated for the install tree only, into a folder find_package does not search: at the build folder's top a
# -DCMAKE_PREFIX_PATH=build found this config without its targets file (only installed) and failed on it.
set(SPADE_PACKAGE_STAGING ${CMAKE_CURRENT_BINARY_DIR}/install-package)
configure_package_config_file(cmake/spadeConfig.cmake.in ${SPADE_PACKAGE_STAGING}/spadeConfig.cmake
                              INSTALL_DESTINATION ${SPADE_CMAKE_DIR})
write_basic_package_version_file(${SPADE_PACKAGE_STAGING}/spadeConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${SPADE_PACKAGE_STAGING}/spadeConfig.cmake ${SPADE_PACKAGE_STAGING}/spadeConfigVersion.cmake
        DESTINATION ${SPADE_CMAKE_DIR})
