#!/usr/bin/env bash
# Compiles the parts of the project that the reduced configurations change, so that they cannot rot between GPU
# runs (scripts/gpu_check.sh builds with SPADE_WITH_OPENCV_IMGCODECS=OFF, and falls back to SPADE_WITH_OPENCV=OFF):
# the io and stereo modules, the `spade` program's files that depend on the configuration (those that include
# spade/config.h), and the io tests of the formats those builds read, then runs those tests. The LibTorch modules
# are the same in every configuration and are left out (each of their files costs 12-18 s); so are the tests
# that read PNG / TIFF files, which need the codecs. In the no-imgcodecs build, OpenCV's imgcodecs header is
# blanked (its include guard is predefined), so a use of cv::imread / cv::imencode fails to compile here instead
# of on the GPU machine.
#
#   scripts/check_configs.sh BUILD_PARENT [CMAKE_ARGS...]   # the CTest test `configs` (label `configs`) runs
#                                                           # it with the parent build's generator and packages
set -euo pipefail
SRC=$(cd "$(dirname "$0")/.." && pwd)
PARENT=${1:-$SRC/build-configs}
shift $(( $# > 0 ? 1 : 0 ))
EXTRA=("$@")
GEN=()
command -v ninja >/dev/null && GEN=(-G Ninja)
for a in "${EXTRA[@]}"; do case $a in -G*) GEN=() ;; esac; done
EXE_OBJECTS=()
for f in $(grep -l '"spade/config.h"' "$SRC"/src/spade/exe/*.cc); do
  case $f in *_test.cc) continue ;; esac
  EXE_OBJECTS+=("src/spade/exe/CMakeFiles/spade.dir/$(basename "$f").o")
done
check() {  # $1: name, then cmake options
  local name=$1 dir=$PARENT/$1
  shift
  echo "== $name: $*"
  cmake -S "$SRC" -B "$dir" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release -DSPADE_BUILD_BENCHMARKS=OFF \
    -DSPADE_WITH_PYTHON=OFF -DSPADE_WITH_ROS=OFF -DSPADE_SKIP_CONFIG_CHECK=ON "${EXTRA[@]}" "$@" \
    >"$dir.configure.log" 2>&1 || { tail -30 "$dir.configure.log"; return 1; }
  local targets=(spade_io io_pnm_test io_image_pairs_test io_image_header_test)
  if grep -q '^#define SPADE_HAVE_OPENCV 1' "$dir/include/spade/config.h"; then targets+=(spade_stereo); fi
  # Single object files are Ninja targets (the Makefile generator names them differently).
  if grep -q '^CMAKE_GENERATOR:INTERNAL=Ninja' "$dir/CMakeCache.txt"; then targets+=("${EXE_OBJECTS[@]}"); fi
  cmake --build "$dir" -j "${SPADE_JOBS:-1}" --target "${targets[@]}"
  for t in io_pnm_test io_image_pairs_test io_image_header_test; do "$dir/src/spade/io/$t" --gtest_brief=1; done
}
mkdir -p "$PARENT"
check no-imgcodecs -DSPADE_WITH_OPENCV=ON -DSPADE_WITH_OPENCV_IMGCODECS=OFF -DCMAKE_CXX_FLAGS=-DOPENCV_IMGCODECS_HPP
check no-opencv -DSPADE_WITH_OPENCV=OFF
echo "configs: both reduced configurations compile and their io tests pass"
