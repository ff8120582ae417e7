# libFuzzer targets for the file parsers (clang only; no LibTorch, no OpenCV). Configure a separate build folder:
#   CXX=clang++-14 cmake -S . -B build-fuzz -G Ninja -DSPADE_FUZZ=ON -DSPADE_BUILD_TESTS=OFF \
#       -DSPADE_BUILD_BENCHMARKS=OFF -DSPADE_WITH_OPENCV=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo
#   cmake --build build-fuzz --target spade_fuzz_all
# then fuzz/run.sh TARGET SECONDS. Needs clang and libclang-rt-14-dev (libFuzzer and the sanitizer runtimes).
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SPADE_FUZZ needs clang (libFuzzer): configure with CXX=clang++-14")
endif()

set(_src ${PROJECT_SOURCE_DIR}/src/spade)
# The parsers and what they need, compiled with coverage instrumentation and the sanitizers.
add_library(spade_fuzz_parsers STATIC
  ${_src}/util/check.cc ${_src}/util/string_util.cc ${_src}/util/atomic_file.cc ${_src}/util/logging.cc
  ${_src}/core/depth_map.cc ${_src}/core/image.cc ${_src}/core/intrinsics.cc ${_src}/core/sparse_points.cc
  ${_src}/io/npy.cc ${_src}/io/image_header.cc ${_src}/io/depth_io.cc ${_src}/io/sparse_io.cc ${_src}/io/intrinsics_io.cc
  ${_src}/io/frame_list.cc ${_src}/io/ply.cc
  ${_src}/io/zip_archive.cc ${_src}/checkpoint/pickle.cc ${_src}/checkpoint/torch_records.cc
  ${_src}/checkpoint/safetensors_header.cc
  ${_src}/nn/refinement_options.cc ${_src}/train/train_options.cc)
target_include_directories(spade_fuzz_parsers PUBLIC ${PROJECT_SOURCE_DIR}/src ${PROJECT_BINARY_DIR}/include)
target_link_libraries(spade_fuzz_parsers PUBLIC nlohmann_json::nlohmann_json yaml-cpp Threads::Threads)
set(_san -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
target_compile_options(spade_fuzz_parsers PUBLIC ${_san} -fsanitize=fuzzer-no-link -g)
target_link_options(spade_fuzz_parsers PUBLIC ${_san})

set(_fuzz_targets "")
file(GLOB _fuzzers CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cc")
foreach(f ${_fuzzers})
  get_filename_component(_n "${f}" NAME_WE)
  add_executable(${_n} ${f})
  target_link_libraries(${_n} PRIVATE spade_fuzz_parsers)
  target_link_options(${_n} PRIVATE -fsanitize=fuzzer)
  list(APPEND _fuzz_targets ${_n})
endforeach()
add_custom_target(spade_fuzz_all DEPENDS ${_fuzz_targets})
