#!/usr/bin/env bash
# GPU check, for a machine with an NVIDIA GPU and PyTorch (no OpenCV C++ library): builds the project against
# PyTorch's LibTorch into build-gpu, runs the nn/geometry/pipeline parity tests on CUDA (SPADE_TEST_DEVICE=cuda),
# `spade bench` at 336x448 for fp32/fp16/bf16, batch 1 and 8, and, when .gpu-deps holds the OpenCV subset and the
# stereo pair (scripts/gpu_deps.sh), `spade stream` with stereo on 1, 2 and 4 CPU workers; then the benchmark and
# a stream again with --cuda-graphs (both networks replayed from CUDA graphs, timed against the eager path in the
# same process; if nn/cuda_graph.cc fails to build, the rest is built without it); prints one table each.
# With the OpenCV subset the build uses SPADE_WITH_OPENCV_IMGCODECS=OFF (images as PPM); if that configure or
# build fails, it falls back to SPADE_WITH_OPENCV=OFF (no stream figure). Designed to finish within 9 minutes on
# a 16-core machine; every step has its own time limit.
#
#   scripts/gpu_check.sh                 # results (logs, JSON) in build-gpu/gpu_check/, packed into
#                                        # $OUT/gpu_check_results.tar.gz when $OUT is set
# A GPU machine without nlohmann-json / CLI11 / yaml-cpp / GoogleTest and without ../shared: first run
# scripts/gpu_deps.sh on a Debian machine (it fills .gpu-deps/), then send .gpu-deps along; with the device tool:
#   run  command "bash scripts/gpu_check.sh"  carry [".gpu-deps"]  timeout_s 560
# Environment:
#   SPADE_SHARED_DIR  fixtures folder parent (default ../shared, ./shared, then .gpu-deps/shared); without it the
#                     parity tests skip and the benchmark runs on random weights
#   SPADE_GPU_DEPS    extra CMAKE_PREFIX_PATH entries (';'-separated); .gpu-deps/root/usr is added when present
#   SPADE_BENCH_RUNS  timed runs per configuration (default 20)
#   SPADE_TORCH_PREFIX  LibTorch's CMake prefix (default: the python3 PyTorch's torch.utils.cmake_prefix_path)
#   SPADE_GPU_CHECK_DEVICE  device of the tests and benchmarks (default cuda; cpu: a dry run of this script)
#   SPADE_GPU_BUILD_TIMEOUT  seconds for the build step (default 300, sized for 16 cores)
#   SPADE_STREAM_PAIRS  stereo pairs per streaming run (default 64, after 8 warm-up pairs)
set -uo pipefail
cd "$(dirname "$0")/.."
T0=$(date +%s)
BUILD=${SPADE_GPU_BUILD_DIR:-build-gpu}
RESULTS=$BUILD/gpu_check
# The device tool brings back at most 8 files from $OUT: the logs and JSON travel as one archive.
pack_results() { [ -n "${OUT:-}" ] && tar -czf "$OUT/gpu_check_results.tar.gz" -C "$BUILD" gpu_check; }
trap pack_results EXIT
RUNS=${SPADE_BENCH_RUNS:-20}
JOBS=$(nproc)
mkdir -p "$RESULTS"
elapsed() { echo "$(( $(date +%s) - T0 )) s"; }
# Each step first packs what the earlier ones wrote: a run cut off by the device's time limit still returns them.
step() { pack_results; echo; echo "== $* ($(elapsed))"; }

step "machine"
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader || echo "nvidia-smi failed"
DEVICE=${SPADE_GPU_CHECK_DEVICE:-cuda}
if [ -n "${SPADE_TORCH_PREFIX+set}" ]; then
  TORCH_PREFIX=$SPADE_TORCH_PREFIX
else
  TORCH_PREFIX=$(python3 -c 'import torch;print(torch.utils.cmake_prefix_path)') || { echo "no PyTorch"; exit 2; }
  python3 -c 'import torch;print("PyTorch", torch.__version__, "CUDA", torch.version.cuda, "available", torch.cuda.is_available())'
fi
DEPS_PREFIX=""
[ -d .gpu-deps/root/usr ] && DEPS_PREFIX=$(pwd)/.gpu-deps/root/usr

if [ -z "${SPADE_SHARED_DIR:-}" ]; then
  if [ -d ../shared/fixtures ]; then SPADE_SHARED_DIR=$(cd ../shared && pwd)
  elif [ -d shared/fixtures ]; then SPADE_SHARED_DIR=$(pwd)/shared
  elif [ -d .gpu-deps/shared/fixtures ]; then SPADE_SHARED_DIR=$(pwd)/.gpu-deps/shared
  fi
fi
export SPADE_SHARED_DIR=${SPADE_SHARED_DIR:-}
echo "fixtures: ${SPADE_SHARED_DIR:-none (parity tests will skip)}"

# The OpenCV subset of scripts/gpu_deps.sh: unpacked beside the build; its libraries are loaded through
# LD_LIBRARY_PATH (the binaries' own RUNPATH reaches only the libraries they link directly).
WITH_OPENCV=OFF
CV_CMAKE=()
if [ -f .gpu-deps/opencv.tar.gz ]; then
  CV_ROOT=$(pwd)/$BUILD/opencv
  mkdir -p "$CV_ROOT"
  if tar -xzf .gpu-deps/opencv.tar.gz -C "$CV_ROOT" 2>/dev/null ||
     python3 -c 'import sys, tarfile; tarfile.open(sys.argv[1]).extractall(sys.argv[2])' .gpu-deps/opencv.tar.gz "$CV_ROOT"; then
    WITH_OPENCV=ON
    CV_CMAKE=(-DSPADE_WITH_OPENCV_IMGCODECS=OFF -DOpenCV_DIR="$CV_ROOT/usr/lib/x86_64-linux-gnu/cmake/opencv4")
    export LD_LIBRARY_PATH="$CV_ROOT/usr/lib/x86_64-linux-gnu${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  else
    echo "could not unpack .gpu-deps/opencv.tar.gz: building without OpenCV"
  fi
fi

GEN=()
command -v ninja >/dev/null && GEN=(-G Ninja)
# PyTorch's CMake config finds the CUDA toolkit (find_package(CUDAToolkit)): name the machine's nvcc (PATH, else
# /usr/local/cuda*) so that a second CUDA (pip's wheels) is not picked, and print its version beside torch's.
CUDA_CMAKE=()
if [ "$DEVICE" != cpu ]; then
  if ! command -v nvcc >/dev/null; then
    for d in /usr/local/cuda/bin /usr/local/cuda-*/bin; do [ -x "$d/nvcc" ] && { PATH=$d:$PATH; break; }; done
  fi
  if command -v nvcc >/dev/null; then
    echo "nvcc: $(command -v nvcc): $(nvcc --version | grep -i release)"
    CUDA_CMAKE=(-DCMAKE_CUDA_COMPILER="$(command -v nvcc)")
  else
    echo "no nvcc on PATH or in /usr/local/cuda*/bin: PyTorch's CMake config looks for the toolkit itself"
  fi
fi
PREFIX="$TORCH_PREFIX${SPADE_GPU_DEPS:+;$SPADE_GPU_DEPS}${DEPS_PREFIX:+;$DEPS_PREFIX}"
# CUDA graph replay (nn/cuda_graph.cc, --cuda-graphs): on unless that one file fails to build (then eager only).
GRAPHS=ON
configure() {  # $1: ON/OFF for SPADE_WITH_OPENCV
  local opencv=(-DSPADE_WITH_OPENCV=OFF)
  [ "$1" = ON ] && opencv=(-DSPADE_WITH_OPENCV=ON "${CV_CMAKE[@]}")
  step "configure ($BUILD, SPADE_WITH_OPENCV=$1${CV_CMAKE:+, SPADE_WITH_OPENCV_IMGCODECS=OFF}, SPADE_WITH_CUDA_GRAPHS=$GRAPHS)"
  # Warnings are not errors here (a newer LibTorch's deprecations must not cost the one run); the policy minimum
  # lets CMake 4 (pip's) read package configs that still declare compatibility with CMake < 3.5.
  timeout 120 cmake -S . -B "$BUILD" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release "${opencv[@]}" -DSPADE_WITH_CUDA_GRAPHS=$GRAPHS \
    -DSPADE_BUILD_BENCHMARKS=OFF -DCMAKE_PREFIX_PATH="$PREFIX" -DSPADE_SHARED_DIR="${SPADE_SHARED_DIR:-/nonexistent}" \
    -DSPADE_WARNINGS_AS_ERRORS=OFF -DCMAKE_POLICY_VERSION_MINIMUM=3.5 "${CUDA_CMAKE[@]}" \
    >"$RESULTS/configure.log" 2>&1
  local rc=$?
  tail -3 "$RESULTS/configure.log"
  [ $rc -eq 0 ] || { echo "configure failed (rc $rc): see $RESULTS/configure.log"; tail -30 "$RESULTS/configure.log"; }
  return $rc
}
if [ $WITH_OPENCV = ON ] && ! configure ON; then
  echo "falling back to SPADE_WITH_OPENCV=OFF (no streaming figure)"
  WITH_OPENCV=OFF
  CV_CMAKE=()
fi
if [ $WITH_OPENCV = OFF ]; then configure OFF || exit 3; fi
grep -E '^(Torch|nlohmann_json|CLI11|yaml-cpp|GTest|OpenCV)_DIR:|^SPADE_WITH_CUDA_GRAPHS:' "$BUILD/CMakeCache.txt"

TESTS=(nn_dav2_test nn_spade_model_test nn_refinement_test nn_cpu_kernels_test nn_preprocess_test nn_cuda_graph_test
       geometry_alignment_test geometry_scale_map_test
       geometry_sparse_raster_test pipeline_streaming_test)
build() {
  step "build (${TESTS[*]} spade; $JOBS jobs)"
  timeout "${SPADE_GPU_BUILD_TIMEOUT:-300}" cmake --build "$BUILD" -j "$JOBS" --target "${TESTS[@]}" spade \
    >"$RESULTS/build.log" 2>&1
  local rc=$?
  tail -2 "$RESULTS/build.log"
  [ $rc -eq 0 ] || { echo "build failed (rc $rc)"; grep -E 'error|Error' "$RESULTS/build.log" | head -40; }
  return $rc
}
build
rc=$?
if [ $rc -ne 0 ] && [ $rc -ne 124 ] && [ $GRAPHS = ON ] && grep -qE '^FAILED: .*cuda_graph\.cc\.o|cuda_graph\.cc\.o\] Error|cuda_graph\.cc:[0-9]+:[0-9]+: (fatal )?error' "$RESULTS/build.log"; then
  # Only nn/cuda_graph.cc sees LibTorch's CUDA headers: without it the rest is already built.
  echo "falling back to SPADE_WITH_CUDA_GRAPHS=OFF (nn/cuda_graph.cc did not build; eager only)"
  grep -E 'error' "$RESULTS/build.log" | head -20
  cp "$RESULTS/build.log" "$RESULTS/build_with_graphs.log"
  GRAPHS=OFF
  configure $WITH_OPENCV && build
  rc=$?
fi
if [ $rc -ne 0 ]; then
  # A build that ran out of time would not finish a second, full one (config.h changes) in the time left.
  [ $WITH_OPENCV = ON ] && [ $rc -ne 124 ] || exit 4
  echo "falling back to SPADE_WITH_OPENCV=OFF (no streaming figure)"
  WITH_OPENCV=OFF
  CV_CMAKE=()
  configure OFF || exit 3
  build || exit 4
fi

step "parity tests on $DEVICE"
FAILED=0
for t in "${TESTS[@]}"; do
  bin=$(find "$BUILD/src" -type f -name "$t" | head -1)
  SPADE_TEST_DEVICE=$DEVICE timeout 60 "$bin" >"$RESULTS/$t.log" 2>&1
  rc=$?
  summary=$(grep -E '^\[  (PASSED|FAILED|SKIPPED) ' "$RESULTS/$t.log" | tr '\n' ' ')
  printf '%-28s rc %-3s %s\n' "$t" "$rc" "$summary"
  [ $rc -eq 0 ] || { FAILED=1; grep -E 'Failure|error|Expected|Which is|max \|' "$RESULTS/$t.log" | head -12; }
done
grep -h 'max |error|' "$RESULTS"/nn_*.log | head -20

WEIGHTS=()
KEYS="${SPADE_SHARED_DIR:-/nonexistent}/fixtures/spade_keys.tsv"
[ -f "$KEYS" ] && WEIGHTS=(--hashinit "$KEYS")
step "bench 336x448 ($DEVICE, $RUNS runs after 5 warm-ups, ${WEIGHTS[1]:-random} weights)"
SPADE=$(find "$BUILD/src" -type f -name spade -perm -u+x | head -1)
ldd "$SPADE" | grep -E 'gomp|torch_cuda|libc10' | sed 's/^/  /'

# skimage's Middlebury Motorcycle pair (741x500) as PPM from scripts/gpu_deps.sh, and its rig
# (MotorcycleCalibration, src/spade/stereo/middlebury.h): the stereo stage of the benchmark and the stream input.
STEREO_DIR=.gpu-deps/stereo
MOTORCYCLE_RIG=(--focal 994.978 --baseline 0.193001 --cx 311.193 --cy 254.877 --doffs 31.086)
BENCH_PAIR=()
[ $WITH_OPENCV = ON ] && [ -f $STEREO_DIR/left/motorcycle.ppm ] &&
  BENCH_PAIR=(--left $STEREO_DIR/left/motorcycle.ppm --right $STEREO_DIR/right/motorcycle.ppm "${MOTORCYCLE_RIG[@]}")
for p in fp32 fp16 bf16; do
  for b in 1 8; do
    timeout 60 "$SPADE" bench "${WEIGHTS[@]}" "${BENCH_PAIR[@]}" --device "$DEVICE" --precision "$p" --batch "$b" --runs "$RUNS" --warmup 5 --size 336x448 \
      --json "$RESULTS/bench_${p}_b${b}.json" >"$RESULTS/bench_${p}_b${b}.log" 2>&1 \
      || { echo "bench $p batch $b failed:"; tail -5 "$RESULTS/bench_${p}_b${b}.log"; }
  done
done
python3 scripts/gpu_tables.py bench "$RESULTS"

# CUDA graphs (nn/cuda_graph.h): the same benchmark replaying both networks, against the eager path in the same
# process (bench --cuda-graphs times both and compares their depth).
GRAPHS_BUILT=OFF
grep -q '^SPADE_WITH_CUDA_GRAPHS:BOOL=ON' "$BUILD/CMakeCache.txt" && [ "$DEVICE" != cpu ] && GRAPHS_BUILT=ON
if [ $GRAPHS_BUILT = ON ]; then
  step "bench with --cuda-graphs ($DEVICE)"
  for pb in fp16:1 fp16:8 fp32:1 bf16:1; do
    p=${pb%:*}; b=${pb#*:}
    timeout 90 "$SPADE" bench "${WEIGHTS[@]}" --no-stereo --no-compare --cuda-graphs --device "$DEVICE" --precision "$p" \
      --batch "$b" --runs "$RUNS" --warmup 5 --size 336x448 --json "$RESULTS/bench_${p}_b${b}_graphs.json" \
      >"$RESULTS/bench_${p}_b${b}_graphs.log" 2>&1 \
      || { echo "bench --cuda-graphs $p batch $b failed:"; tail -5 "$RESULTS/bench_${p}_b${b}_graphs.log"; }
  done
  python3 scripts/gpu_tables.py graphs "$RESULTS"
fi

# Streaming with stereo (issue 20, item 2): SIFT stereo points on CPU worker threads, the networks on $DEVICE,
# policy block. Throughput: pairs pushed as fast as they are read (latency then includes the full queue);
# latency: pairs pushed at 15 frames/s, the paper's real-time rate.
if [ $WITH_OPENCV = ON ] && [ -f $STEREO_DIR/left/motorcycle.ppm ]; then
  PAIRS=${SPADE_STREAM_PAIRS:-64}
  WARMUP=8
  IN=$BUILD/stream_in
  rm -rf "$IN"
  mkdir -p "$IN/left" "$IN/right"
  for i in $(seq -w 1 $((PAIRS + WARMUP))); do
    ln -s "$(pwd)/$STEREO_DIR/left/motorcycle.ppm" "$IN/left/frame_$i.ppm"
    ln -s "$(pwd)/$STEREO_DIR/right/motorcycle.ppm" "$IN/right/frame_$i.ppm"
  done
  rm -f "$RESULTS"/stream_*
  step "stream: $PAIRS Motorcycle pairs after $WARMUP warm-up ($DEVICE, ${WEIGHTS[1]:-random} weights, queue 8, block)"
  STREAM_PRECISIONS=(fp16 fp32)
  [ "$DEVICE" = cpu ] && STREAM_PRECISIONS=(bf16 fp32)  # a dry run: no fp16 on CPU
  run_stream() {  # $1 precision, $2 workers, $3 camera frames/s (0 = as fast as possible), $4 "graphs" or ""
    local name=stream_$1_w$2_fps$3${4:+_$4} graphs=()
    [ "${4:-}" = graphs ] && graphs=(--cuda-graphs)
    timeout 120 "$SPADE" stream "${WEIGHTS[@]:---random-weights}" --device "$DEVICE" --precision "$1" "${graphs[@]}" \
      --left-dir "$IN/left" --right-dir "$IN/right" --out-dir "$BUILD/$name" --no-write "${MOTORCYCLE_RIG[@]}" \
      --stereo-threads "$2" --queue 8 --fps "$3" --warmup "$WARMUP" >"$RESULTS/$name.log" 2>&1 \
      || { echo "stream $1, $2 workers, --fps $3 ${graphs[*]} failed:"; tail -5 "$RESULTS/$name.log"; }
    [ -f "$BUILD/$name/stream_summary.json" ] &&
      python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); d.pop("frames",None); json.dump(d,open(sys.argv[2],"w"),indent=1)' \
        "$BUILD/$name/stream_summary.json" "$RESULTS/$name.json"
  }
  for p in "${STREAM_PRECISIONS[@]}"; do
    for w in 1 2 4; do run_stream "$p" "$w" 0; done
  done
  for w in 1 2 4; do run_stream "${STREAM_PRECISIONS[0]}" "$w" 15; done
  if [ $GRAPHS_BUILT = ON ]; then
    run_stream "${STREAM_PRECISIONS[0]}" 4 0 graphs
    run_stream "${STREAM_PRECISIONS[0]}" 4 15 graphs
  fi
  python3 scripts/gpu_tables.py stream "$RESULTS"
else
  echo; echo "== stream: skipped (needs the OpenCV subset and the stereo pair of scripts/gpu_deps.sh in .gpu-deps)"
fi
step "done"
exit $FAILED
