#!/usr/bin/env bash
# GPU check, for a machine with an NVIDIA GPU and PyTorch (no OpenCV): builds the project against PyTorch's
# LibTorch with SPADE_WITH_OPENCV=OFF into build-gpu, runs the nn/geometry/pipeline parity tests on CUDA
# (SPADE_TEST_DEVICE=cuda) and `spade bench` at 336x448 for fp32/fp16/bf16, batch 1 and 8, then prints one table.
# Designed to finish within 8 minutes on a 16-core machine; every step has its own time limit.
#
#   scripts/gpu_check.sh                 # results (logs, bench JSON) in build-gpu/gpu_check/ or $OUT if set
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
#   SPADE_GPU_BUILD_TIMEOUT  seconds for the build step (default 270, sized for 16 cores)
set -uo pipefail
cd "$(dirname "$0")/.."
T0=$(date +%s)
BUILD=${SPADE_GPU_BUILD_DIR:-build-gpu}
RESULTS=${OUT:-$BUILD/gpu_check}
RUNS=${SPADE_BENCH_RUNS:-20}
JOBS=$(nproc)
mkdir -p "$RESULTS"
elapsed() { echo "$(( $(date +%s) - T0 )) s"; }
step() { echo; echo "== $* ($(elapsed))"; }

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

step "configure ($BUILD, SPADE_WITH_OPENCV=OFF)"
GEN=()
command -v ninja >/dev/null && GEN=(-G Ninja)
PREFIX="$TORCH_PREFIX${SPADE_GPU_DEPS:+;$SPADE_GPU_DEPS}${DEPS_PREFIX:+;$DEPS_PREFIX}"
timeout 120 cmake -S . -B "$BUILD" "${GEN[@]}" -DCMAKE_BUILD_TYPE=Release -DSPADE_WITH_OPENCV=OFF \
  -DSPADE_BUILD_BENCHMARKS=OFF -DCMAKE_PREFIX_PATH="$PREFIX" -DSPADE_SHARED_DIR="${SPADE_SHARED_DIR:-/nonexistent}" \
  >"$RESULTS/configure.log" 2>&1
rc=$?
tail -3 "$RESULTS/configure.log"
[ $rc -eq 0 ] || { echo "configure failed (rc $rc): see $RESULTS/configure.log"; tail -30 "$RESULTS/configure.log"; exit 3; }
grep -E '^(Torch|nlohmann_json|CLI11|yaml-cpp|GTest)_DIR:' "$BUILD/CMakeCache.txt"

TESTS=(nn_dav2_test nn_spade_model_test nn_refinement_test nn_cpu_kernels_test nn_preprocess_test
       geometry_alignment_test geometry_scale_map_test
       geometry_sparse_raster_test pipeline_streaming_test)
step "build (${TESTS[*]} spade; $JOBS jobs)"
timeout "${SPADE_GPU_BUILD_TIMEOUT:-270}" cmake --build "$BUILD" -j "$JOBS" --target "${TESTS[@]}" spade >"$RESULTS/build.log" 2>&1
rc=$?
tail -2 "$RESULTS/build.log"
[ $rc -eq 0 ] || { echo "build failed (rc $rc)"; grep -E 'error|Error' "$RESULTS/build.log" | head -40; exit 4; }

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

for p in fp32 fp16 bf16; do
  for b in 1 8; do
    timeout 60 "$SPADE" bench "${WEIGHTS[@]}" --device "$DEVICE" --precision "$p" --batch "$b" --runs "$RUNS" --warmup 5 --size 336x448 \
      --json "$RESULTS/bench_${p}_b${b}.json" >"$RESULTS/bench_${p}_b${b}.log" 2>&1 \
      || { echo "bench $p batch $b failed:"; tail -5 "$RESULTS/bench_${p}_b${b}.log"; }
  done
done
python3 - "$RESULTS" <<'EOF'
import json, os, sys
d = sys.argv[1]
cols = ["preprocess", "backbone", "alignment+filter", "refinement", "postprocess", "network total"]
print("median ms per call (batch b: the whole batch); per-frame = total / b; agreement = median |d - d_fp32| / d_fp32")
print(f"{'prec':5} {'b':>2} " + " ".join(f"{c[:10]:>10}" for c in cols) + f" {'ms/frame':>9} {'frames/s':>9} {'agree %':>8}")
for p in ("fp32", "fp16", "bf16"):
    for b in (1, 8):
        f = os.path.join(d, f"bench_{p}_b{b}.json")
        if not os.path.exists(f):
            print(f"{p:5} {b:>2} (no result)"); continue
        r = json.load(open(f))
        st = {s["name"]: s["median_ms"] for s in r["stages"]}
        tot = st.get("network total", 0.0)
        agree = r.get("agreement_vs_fp32", {}).get("median_rel")
        print(f"{p:5} {b:>2} " + " ".join(f"{st.get(c, 0.0):10.2f}" for c in cols) +
              f" {tot / b:9.2f} {r['network_fps']:9.1f} " + (f"{100 * agree:8.3f}" if agree is not None else f"{'-':>8}"))
EOF
step "done"
exit $FAILED
