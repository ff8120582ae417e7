# A program built against the installed SPADE package:
#   cmake -S examples/minimal -B build-minimal -DCMAKE_PREFIX_PATH=<spade install prefix>
#   cmake --build build-minimal && build-minimal/spade_minimal depth_anything_v2_vits.pth
cmake_minimum_required(VERSION 3.18)
project(spade_minimal LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(spade 0.1 REQUIRED)  # also finds Torch, OpenCV, nlohmann_json, yaml-cpp, ...

add_executable(spade_minimal main.cc)
# The public API is LibTorch-free: linking the two modules it uses gives this program no LibTorch (or OpenCV)
# include path; LibTorch is still linked, through the static libraries' private dependencies. (spade::spade
# links every module, the tensor-level ones too.)
target_link_libraries(spade_minimal PRIVATE spade::pipeline spade::io)
